//! Texture in-betweening: interpolating the parameters of two nodes of the same shape, and
//! inlining named references so that two trees can be compared node by node.

use std::collections::BTreeMap;

use super::color::Color;
use super::def::*;
use super::library::{TextureError, TextureErrorKind};

/// Interpolate the parameters of `a` (at `t = 0`) and `b` (at `t = 1`): numbers, colours,
/// directions, scales and rotations linearly, children recursively. `t` is not clamped
/// (extrapolated parameters may then fail validation).
///
/// `None` when the two are not of the same shape: different node types; a parameter given in
/// one (`axis`, `direction`, `thresholds`) but not the other, or `axis` vs `direction`;
/// different `axis`, cell `output`, `octaves` or `seed` (discrete choices); lists (colours,
/// stops, layers, thresholds) of different lengths; a child that is a name in one and not the
/// same name in the other (inline names first with [`inline_names`] to compare what they refer
/// to); or a non-finite `t`. A uniform scale and a per-axis scale interpolate per axis.
#[must_use]
pub fn lerp_defs(a: &TextureDef, b: &TextureDef, t: f64) -> Option<TextureDef> {
    if !t.is_finite() {
        return None;
    }
    let l = L(t);
    Some(match (a, b) {
        (TextureDef::Solid(x), TextureDef::Solid(y)) => {
            TextureDef::Solid(SolidDef { color: l.color(x.color, y.color) })
        }
        (TextureDef::Stripes(x), TextureDef::Stripes(y)) => TextureDef::Stripes(StripesDef {
            axis: same(x.axis, y.axis)?,
            direction: l.opt3(x.direction, y.direction)?,
            period: l.num(x.period, y.period),
            colors: l.colors(&x.colors, &y.colors)?,
            width: l.num(x.width, y.width),
        }),
        (TextureDef::Checks(x), TextureDef::Checks(y)) => TextureDef::Checks(ChecksDef {
            size: l.num(x.size, y.size),
            colors: l.colors(&x.colors, &y.colors)?,
            width: l.num(x.width, y.width),
        }),
        (TextureDef::Rings(x), TextureDef::Rings(y)) => TextureDef::Rings(RingsDef {
            axis: same(x.axis, y.axis)?,
            direction: l.opt3(x.direction, y.direction)?,
            period: l.num(x.period, y.period),
            colors: l.colors(&x.colors, &y.colors)?,
            width: l.num(x.width, y.width),
            amount: l.num(x.amount, y.amount),
            scale: l.scale(x.scale, y.scale),
            octaves: same(x.octaves, y.octaves)?,
        }),
        (TextureDef::Onion(x), TextureDef::Onion(y)) => TextureDef::Onion(OnionDef {
            period: l.num(x.period, y.period),
            colors: l.colors(&x.colors, &y.colors)?,
            width: l.num(x.width, y.width),
        }),
        (TextureDef::Marble(x), TextureDef::Marble(y)) => TextureDef::Marble(MarbleDef {
            axis: same(x.axis, y.axis)?,
            direction: l.opt3(x.direction, y.direction)?,
            period: l.num(x.period, y.period),
            colors: l.colors(&x.colors, &y.colors)?,
            amount: l.num(x.amount, y.amount),
            scale: l.scale(x.scale, y.scale),
            octaves: same(x.octaves, y.octaves)?,
        }),
        (TextureDef::Granite(x), TextureDef::Granite(y)) => TextureDef::Granite(GraniteDef {
            scale: l.scale(x.scale, y.scale),
            octaves: same(x.octaves, y.octaves)?,
            colors: l.colors(&x.colors, &y.colors)?,
            thresholds: match (&x.thresholds, &y.thresholds) {
                (None, None) => None,
                (Some(p), Some(q)) if p.len() == q.len() => {
                    Some(p.iter().zip(q).map(|(p, q)| l.num(*p, *q)).collect())
                }
                _ => return None,
            },
            width: l.num(x.width, y.width),
        }),
        (TextureDef::Cells(x), TextureDef::Cells(y)) => TextureDef::Cells(CellsDef {
            scale: l.scale(x.scale, y.scale),
            jitter: l.num(x.jitter, y.jitter),
            output: same(x.output, y.output)?,
            colors: l.colors(&x.colors, &y.colors)?,
            mortar: l.num(x.mortar, y.mortar),
            mortar_color: l.color(x.mortar_color, y.mortar_color),
            width: l.num(x.width, y.width),
            seed: same(x.seed, y.seed)?,
        }),
        (TextureDef::Ramp(x), TextureDef::Ramp(y)) => TextureDef::Ramp(RampDef {
            input: l.child(&x.input, &y.input)?,
            stops: (x.stops.len() == y.stops.len()).then(|| {
                x.stops
                    .iter()
                    .zip(&y.stops)
                    .map(|(p, q)| Stop { t: l.num(p.t, q.t), color: l.color(p.color, q.color) })
                    .collect()
            })?,
        }),
        (TextureDef::Noise(x), TextureDef::Noise(y)) => {
            TextureDef::Noise(NoiseDef { scale: l.scale(x.scale, y.scale) })
        }
        (TextureDef::Fbm(x), TextureDef::Fbm(y)) => TextureDef::Fbm(l.fractal(x, y)?),
        (TextureDef::Turbulence(x), TextureDef::Turbulence(y)) => TextureDef::Turbulence(l.fractal(x, y)?),
        (TextureDef::Constant(x), TextureDef::Constant(y)) => {
            TextureDef::Constant(ConstantDef { value: l.num(x.value, y.value) })
        }
        (TextureDef::Coordinate(x), TextureDef::Coordinate(y)) => TextureDef::Coordinate(CoordinateDef {
            axis: same(x.axis, y.axis)?,
            direction: l.opt3(x.direction, y.direction)?,
            scale: l.scale(x.scale, y.scale),
        }),
        (TextureDef::Mix(x), TextureDef::Mix(y)) => TextureDef::Mix(MixDef {
            a: l.child(&x.a, &y.a)?,
            b: l.child(&x.b, &y.b)?,
            by: l.child(&x.by, &y.by)?,
        }),
        (TextureDef::Layers(x), TextureDef::Layers(y)) => {
            if x.stack.len() != y.stack.len() {
                return None;
            }
            let mut stack = Vec::with_capacity(x.stack.len());
            for (p, q) in x.stack.iter().zip(&y.stack) {
                stack.push(Layer {
                    texture: l.child(&p.texture, &q.texture)?,
                    opacity: l.child(&p.opacity, &q.opacity)?,
                });
            }
            TextureDef::Layers(LayersDef { stack })
        }
        (TextureDef::Transform(x), TextureDef::Transform(y)) => TextureDef::Transform(TransformDef {
            texture: l.child(&x.texture, &y.texture)?,
            scale: l.scale(x.scale, y.scale),
            rotation: l.v3(x.rotation, y.rotation),
            offset: l.v3(x.offset, y.offset),
        }),
        _ => return None,
    })
}

/// Replace every name in `def` (recursively) by an inline copy of its definition in `defs`,
/// so that [`lerp_defs`] can interpolate what the names refer to. Errors (unknown names,
/// cycles) carry the path of the reference relative to `path`.
pub fn inline_names(
    def: &TextureDef,
    defs: &BTreeMap<String, TextureDef>,
    path: &str,
) -> Result<TextureDef, TextureError> {
    let mut stack = Vec::new();
    inline_def(def, defs, path, &mut stack)
}

fn inline_def(
    def: &TextureDef,
    defs: &BTreeMap<String, TextureDef>,
    path: &str,
    stack: &mut Vec<String>,
) -> Result<TextureDef, TextureError> {
    let field = |f: &str| if path.is_empty() { f.to_string() } else { format!("{path}.{f}") };
    let r = |x: &TextureRef, p: String, stack: &mut Vec<String>| inline_ref(x, defs, &p, stack);
    let mut out = def.clone();
    match &mut out {
        TextureDef::Ramp(d) => d.input = r(&d.input, field("input"), stack)?,
        TextureDef::Mix(d) => {
            d.a = r(&d.a, field("a"), stack)?;
            d.b = r(&d.b, field("b"), stack)?;
            d.by = r(&d.by, field("by"), stack)?;
        }
        TextureDef::Layers(d) => {
            for (i, layer) in d.stack.iter_mut().enumerate() {
                layer.texture = r(&layer.texture, format!("{}[{i}].texture", field("stack")), stack)?;
                layer.opacity = r(&layer.opacity, format!("{}[{i}].opacity", field("stack")), stack)?;
            }
        }
        TextureDef::Transform(d) => d.texture = r(&d.texture, field("texture"), stack)?,
        _ => {}
    }
    Ok(out)
}

fn inline_ref(
    r: &TextureRef,
    defs: &BTreeMap<String, TextureDef>,
    path: &str,
    stack: &mut Vec<String>,
) -> Result<TextureRef, TextureError> {
    match r {
        TextureRef::Constant(_) => Ok(r.clone()),
        TextureRef::Inline(d) => Ok(TextureRef::inline(inline_def(d, defs, path, stack)?)),
        TextureRef::Name(n) => {
            if let Some(i) = stack.iter().position(|s| s == n) {
                let mut names = stack[i..].to_vec();
                names.push(n.clone());
                let chain: Vec<String> = names.iter().map(|s| format!("`{s}`")).collect();
                return Err(TextureError {
                    path: path.to_string(),
                    message: format!("reference cycle: {}", chain.join(" → ")),
                    kind: TextureErrorKind::Cycle { names },
                });
            }
            let Some(def) = defs.get(n) else {
                return Err(TextureError {
                    path: path.to_string(),
                    message: format!("unknown texture `{n}`"),
                    kind: TextureErrorKind::UnknownName { name: n.clone(), suggestion: None },
                });
            };
            stack.push(n.clone());
            // Paths inside the named definition are relative to that definition.
            let d = inline_def(def, defs, n, stack)?;
            stack.pop();
            Ok(TextureRef::inline(d))
        }
    }
}

fn same<T: PartialEq>(a: T, b: T) -> Option<T> {
    (a == b).then_some(a)
}

/// Linear interpolation at `t`.
#[derive(Clone, Copy)]
struct L(f64);

impl L {
    fn num(self, a: f64, b: f64) -> f64 {
        a + self.0 * (b - a)
    }
    fn v3(self, a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [self.num(a[0], b[0]), self.num(a[1], b[1]), self.num(a[2], b[2])]
    }
    fn opt3(self, a: Option<[f64; 3]>, b: Option<[f64; 3]>) -> Option<Option<[f64; 3]>> {
        match (a, b) {
            (None, None) => Some(None),
            (Some(a), Some(b)) => Some(Some(self.v3(a, b))),
            _ => None,
        }
    }
    fn color(self, a: Color, b: Color) -> Color {
        Color(self.v3(a.0, b.0))
    }
    fn colors(self, a: &[Color], b: &[Color]) -> Option<Vec<Color>> {
        (a.len() == b.len()).then(|| a.iter().zip(b).map(|(a, b)| self.color(*a, *b)).collect())
    }
    fn scale(self, a: Scale, b: Scale) -> Scale {
        match (a, b) {
            (Scale::Uniform(a), Scale::Uniform(b)) => Scale::Uniform(self.num(a, b)),
            _ => Scale::PerAxis(self.v3(a.factors(), b.factors())),
        }
    }
    fn fractal(self, a: &FractalDef, b: &FractalDef) -> Option<FractalDef> {
        Some(FractalDef {
            scale: self.scale(a.scale, b.scale),
            octaves: same(a.octaves, b.octaves)?,
            lacunarity: self.num(a.lacunarity, b.lacunarity),
            gain: self.num(a.gain, b.gain),
        })
    }
    fn child(self, a: &TextureRef, b: &TextureRef) -> Option<TextureRef> {
        match (a, b) {
            (TextureRef::Name(x), TextureRef::Name(y)) => same(x, y).map(|n| TextureRef::Name(n.clone())),
            (TextureRef::Constant(x), TextureRef::Constant(y)) => {
                Some(TextureRef::Constant(self.num(*x, *y)))
            }
            (TextureRef::Inline(x), TextureRef::Inline(y)) => lerp_defs(x, y, self.0).map(TextureRef::inline),
            _ => None,
        }
    }
}
