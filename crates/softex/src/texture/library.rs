//! [`TextureLibrary`]: named texture definitions compiled into a flat node array, and their
//! evaluation (colour, scalar, scalar gradient).

use std::collections::BTreeMap;
use std::fmt;

use glam::{DMat3, DVec3, Vec3};

use super::color::{grey, luminance, Color};
use super::def::*;
use super::noise::{self, Octaves};

/// Step of the central differences used for the gradient of nodes without an analytic one, in
/// the coordinates that node sees (after any enclosing `transform`).
pub const GRADIENT_STEP: f64 = 1e-4;

/// The handle of a compiled texture node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TextureId(u32);

impl TextureId {
    /// The node's index in its library.
    #[must_use]
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A texture that could not be compiled: where, and what is allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct TextureError {
    /// Dotted path of the offending field, relative to the `textures` table, e.g. `stone.by`,
    /// `coat.stack[1].opacity`, `slices.colors[2]` (for
    /// [`TextureLibrary::compile_inline`], relative to the path it was given).
    pub path: String,
    /// What is wrong and what is allowed.
    pub message: String,
    /// The class of error.
    pub kind: TextureErrorKind,
}

/// The classes of [`TextureError`].
#[derive(Debug, Clone, PartialEq)]
pub enum TextureErrorKind {
    /// A reference to a name that is not defined.
    UnknownName {
        /// The name referred to.
        name: String,
        /// The nearest defined name, when one is close enough to be a likely typo.
        suggestion: Option<String>,
    },
    /// Names referring to each other in a loop.
    Cycle {
        /// The names around the loop, the first repeated at the end: `[a, b, a]`.
        names: Vec<String>,
    },
    /// A parameter out of range, or parameters inconsistent with each other.
    Invalid,
}

impl fmt::Display for TextureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.path.is_empty() {
            f.write_str(&self.message)
        } else {
            write!(f, "in `{}`: {}", self.path, self.message)
        }
    }
}

impl std::error::Error for TextureError {}

fn invalid(path: &str, message: impl Into<String>) -> TextureError {
    TextureError { path: path.to_string(), message: message.into(), kind: TextureErrorKind::Invalid }
}

fn join(path: &str, field: &str) -> String {
    if path.is_empty() {
        field.to_string()
    } else {
        format!("{path}.{field}")
    }
}

/// The warp of `rings` and `marble`: `amount · turbulence(scale ⊙ p)`.
#[derive(Debug, Clone, Copy)]
struct Warp {
    amount: f64,
    scale: DVec3,
    octaves: Octaves,
}

impl Warp {
    fn at(&self, p: DVec3) -> f64 {
        if self.amount == 0.0 {
            0.0
        } else {
            self.amount * noise::turbulence(self.scale * p, self.octaves)
        }
    }
}

/// The coordinate that `stripes`, `rings` and `onion` cut into bands.
#[derive(Debug, Clone, Copy)]
enum BandShape {
    /// `d · p`.
    Slab(DVec3),
    /// `|p − (p·d) d|`, the distance from the line through the origin along `d`.
    Cylinder(DVec3),
    /// `|p|`.
    Sphere,
}

/// A compiled node. Children are ids of nodes compiled before it.
#[derive(Debug, Clone)]
enum Node {
    Solid(DVec3),
    Bands {
        shape: BandShape,
        period: f64,
        colors: Box<[DVec3]>,
        width: f64,
        warp: Warp,
    },
    Checks {
        size: f64,
        colors: [DVec3; 2],
        width: f64,
    },
    Marble {
        dir: DVec3,
        period: f64,
        colors: Box<[DVec3]>,
        warp: Warp,
    },
    Granite {
        scale: DVec3,
        octaves: Octaves,
        colors: Box<[DVec3]>,
        thresholds: Box<[f64]>,
        width: f64,
    },
    Cells(Box<CellsNode>),
    Ramp {
        input: TextureId,
        stops: Box<[(f64, DVec3)]>,
    },
    Noise {
        scale: DVec3,
    },
    Fractal {
        scale: DVec3,
        octaves: Octaves,
        abs: bool,
    },
    Constant(f64),
    /// `w · p` with `w = direction ⊙ scale`.
    Coordinate(DVec3),
    Mix {
        a: TextureId,
        b: TextureId,
        by: TextureId,
    },
    Layers(Box<[(TextureId, TextureId)]>),
    /// The child at `m · p + offset`.
    Transform {
        child: TextureId,
        m: DMat3,
        offset: DVec3,
    },
}

#[derive(Debug, Clone)]
struct CellsNode {
    scale: DVec3,
    jitter: f64,
    output: CellsOutput,
    colors: Box<[DVec3]>,
    mortar: f64,
    mortar_color: DVec3,
    width: f64,
    seed: u32,
}

/// Compiled textures: the named definitions of a scene resolved into one flat array of nodes,
/// ready to evaluate (no name lookups and no allocation per evaluation).
///
/// Every node gives both a colour and a scalar. Colour nodes (`solid`, `stripes`, `checks`,
/// `rings`, `onion`, `marble`, `granite`, `cells` with `output = "id"`, `ramp`) have the
/// luminance of their colour as scalar; scalar nodes (`noise`, `fbm`, `turbulence`, `constant`,
/// `coordinate`, `cells` with a distance output) have the grey `clamp(s, 0, 1)` as colour;
/// `mix`, `layers` and `transform` combine their children's colours and scalars alike.
#[derive(Debug, Clone, Default)]
pub struct TextureLibrary {
    nodes: Vec<Node>,
    names: BTreeMap<String, TextureId>,
}

impl TextureLibrary {
    /// Compile the named definitions (a scene's `textures` table). Every definition is checked,
    /// used or not; the first error found (in name order) is returned.
    pub fn compile(defs: &BTreeMap<String, TextureDef>) -> Result<TextureLibrary, TextureError> {
        let mut lib = TextureLibrary::default();
        let mut c = Compiler { defs, lib: &mut lib, stack: Vec::new() };
        for name in defs.keys() {
            c.named(name)?;
        }
        Ok(lib)
    }

    /// The id of a named texture.
    #[must_use]
    pub fn id(&self, name: &str) -> Option<TextureId> {
        self.names.get(name).copied()
    }

    /// The named textures, in name order.
    pub fn names(&self) -> impl Iterator<Item = (&str, TextureId)> {
        self.names.iter().map(|(n, id)| (n.as_str(), *id))
    }

    /// Number of compiled nodes (named, inline and constants).
    #[must_use]
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when no node is compiled.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Compile a texture slot given outside the `textures` table (e.g. a surface's colour):
    /// names refer to this library's textures; inline nodes and numbers become new nodes.
    /// Errors' paths start with `path` (e.g. `surface.color`).
    pub fn compile_inline(&mut self, r: &TextureRef, path: &str) -> Result<TextureId, TextureError> {
        let empty = BTreeMap::new();
        let before = self.nodes.len();
        let mut c = Compiler { defs: &empty, lib: self, stack: Vec::new() };
        let out = c.reference(r, path);
        if out.is_err() {
            self.nodes.truncate(before);
        }
        out
    }

    /// Linear RGB colour of texture `id` at `fhc`.
    ///
    /// # Panics
    /// If `id` is not from this library.
    #[must_use]
    pub fn color(&self, id: TextureId, fhc: DVec3) -> Vec3 {
        self.color_f64(id, fhc).as_vec3()
    }

    /// [`color`](Self::color) in `f64`.
    #[must_use]
    pub fn color_f64(&self, id: TextureId, p: DVec3) -> DVec3 {
        match &self.nodes[id.index()] {
            Node::Solid(c) => *c,
            Node::Bands { shape, period, colors, width, warp } => {
                let t = match shape {
                    BandShape::Slab(d) => d.dot(p),
                    BandShape::Cylinder(d) => (p - p.dot(*d) * *d).length(),
                    BandShape::Sphere => p.length(),
                } + warp.at(p);
                bands(t, *period, colors, *width)
            }
            Node::Checks { size, colors, width } => {
                let s = square(p.x, *size, *width) * square(p.y, *size, *width) * square(p.z, *size, *width);
                colors[0].lerp(colors[1], 0.5 - 0.5 * s)
            }
            Node::Marble { dir, period, colors, warp } => {
                let t = dir.dot(p) + warp.at(p);
                let v = 0.5 - 0.5 * (std::f64::consts::TAU * t / period).cos();
                palette(colors, v)
            }
            Node::Granite { scale, octaves, colors, thresholds, width } => {
                let v = noise::fbm(*scale * p, *octaves);
                let mut c = colors[0];
                for (th, next) in thresholds.iter().zip(&colors[1..]) {
                    let w = if *width > 0.0 {
                        ((v - th) / width + 0.5).clamp(0.0, 1.0)
                    } else if v >= *th {
                        1.0
                    } else {
                        0.0
                    };
                    c = c.lerp(*next, w);
                }
                c
            }
            Node::Cells(n) => {
                let w = noise::worley(n.scale * p, n.jitter, n.seed);
                match n.output {
                    CellsOutput::Id => {
                        let k = ((u64::from(w.id) * n.colors.len() as u64) >> 32) as usize;
                        let stone = n.colors[k];
                        let e = w.f2 - w.f1;
                        let m = if n.width > 0.0 {
                            1.0 - ((e - n.mortar) / n.width).clamp(0.0, 1.0)
                        } else if e < n.mortar {
                            1.0
                        } else {
                            0.0
                        };
                        stone.lerp(n.mortar_color, m)
                    }
                    _ => grey(cells_scalar(n.output, w)),
                }
            }
            Node::Ramp { input, stops } => ramp(stops, self.scalar(*input, p)),
            Node::Noise { .. } | Node::Fractal { .. } | Node::Constant(_) | Node::Coordinate(_) => {
                grey(self.scalar(id, p))
            }
            Node::Mix { a, b, by } => {
                let w = self.scalar(*by, p).clamp(0.0, 1.0);
                let ca = self.color_f64(*a, p);
                ca + w * (self.color_f64(*b, p) - ca)
            }
            Node::Layers(layers) => {
                let mut c = DVec3::ZERO;
                for (tex, opacity) in layers.iter() {
                    let o = self.scalar(*opacity, p).clamp(0.0, 1.0);
                    c += o * (self.color_f64(*tex, p) - c);
                }
                c
            }
            Node::Transform { child, m, offset } => self.color_f64(*child, *m * p + *offset),
        }
    }

    /// Scalar value of texture `id` at `fhc`.
    ///
    /// # Panics
    /// If `id` is not from this library.
    #[must_use]
    pub fn scalar(&self, id: TextureId, p: DVec3) -> f64 {
        match &self.nodes[id.index()] {
            Node::Solid(c) => luminance(*c),
            Node::Cells(n) if n.output != CellsOutput::Id => {
                cells_scalar(n.output, noise::worley(n.scale * p, n.jitter, n.seed))
            }
            Node::Bands { .. }
            | Node::Checks { .. }
            | Node::Marble { .. }
            | Node::Granite { .. }
            | Node::Cells(_)
            | Node::Ramp { .. } => luminance(self.color_f64(id, p)),
            Node::Noise { scale } => noise::noise(*scale * p),
            Node::Fractal { scale, octaves, abs: false } => noise::fbm(*scale * p, *octaves),
            Node::Fractal { scale, octaves, abs: true } => noise::turbulence(*scale * p, *octaves),
            Node::Constant(v) => *v,
            Node::Coordinate(w) => w.dot(p),
            Node::Mix { a, b, by } => {
                let w = self.scalar(*by, p).clamp(0.0, 1.0);
                let sa = self.scalar(*a, p);
                sa + w * (self.scalar(*b, p) - sa)
            }
            Node::Layers(layers) => {
                let mut s = 0.0;
                for (tex, opacity) in layers.iter() {
                    let o = self.scalar(*opacity, p).clamp(0.0, 1.0);
                    s += o * (self.scalar(*tex, p) - s);
                }
                s
            }
            Node::Transform { child, m, offset } => self.scalar(*child, *m * p + *offset),
        }
    }

    /// Scalar value of texture `id` at `fhc` and its gradient with respect to `fhc`.
    ///
    /// Analytic for `noise`, `fbm`, `turbulence`, `constant`, `coordinate`, and through `mix`,
    /// `layers`, `ramp` and `transform` (chain rule); other nodes use central differences with
    /// step [`GRADIENT_STEP`]. The value is exactly [`scalar`](Self::scalar)'s.
    ///
    /// # Panics
    /// If `id` is not from this library.
    #[must_use]
    pub fn scalar_gradient(&self, id: TextureId, p: DVec3) -> (f64, DVec3) {
        match &self.nodes[id.index()] {
            Node::Solid(c) => (luminance(*c), DVec3::ZERO),
            Node::Noise { scale } => {
                let (v, g) = noise::noise_gradient(*scale * p);
                (v, *scale * g)
            }
            Node::Fractal { scale, octaves, abs } => {
                let (v, g) = noise::fractal_gradient(*scale * p, *octaves, *abs);
                (v, *scale * g)
            }
            Node::Constant(v) => (*v, DVec3::ZERO),
            Node::Coordinate(w) => (w.dot(p), *w),
            Node::Mix { a, b, by } => {
                let (sw, gw) = self.scalar_gradient(*by, p);
                let w = sw.clamp(0.0, 1.0);
                let gw = if sw > 0.0 && sw < 1.0 { gw } else { DVec3::ZERO };
                let (sa, ga) = self.scalar_gradient(*a, p);
                let (sb, gb) = self.scalar_gradient(*b, p);
                (sa + w * (sb - sa), ga + w * (gb - ga) + (sb - sa) * gw)
            }
            Node::Layers(layers) => {
                let (mut s, mut g) = (0.0, DVec3::ZERO);
                for (tex, opacity) in layers.iter() {
                    let (so, go) = self.scalar_gradient(*opacity, p);
                    let o = so.clamp(0.0, 1.0);
                    let go = if so > 0.0 && so < 1.0 { go } else { DVec3::ZERO };
                    let (st, gt) = self.scalar_gradient(*tex, p);
                    g += o * (gt - g) + (st - s) * go;
                    s += o * (st - s);
                }
                (s, g)
            }
            Node::Ramp { input, stops } => {
                let (s, g) = self.scalar_gradient(*input, p);
                (luminance(ramp(stops, s)), ramp_luminance_slope(stops, s) * g)
            }
            Node::Transform { child, m, offset } => {
                let (v, g) = self.scalar_gradient(*child, *m * p + *offset);
                (v, m.transpose() * g)
            }
            _ => {
                let h = GRADIENT_STEP;
                let d = |e: DVec3| (self.scalar(id, p + e) - self.scalar(id, p - e)) / (2.0 * h);
                (self.scalar(id, p), DVec3::new(d(DVec3::X * h), d(DVec3::Y * h), d(DVec3::Z * h)))
            }
        }
    }
}

fn cells_scalar(output: CellsOutput, w: noise::Worley) -> f64 {
    match output {
        CellsOutput::F1 => w.f1,
        CellsOutput::F2 => w.f2,
        CellsOutput::F2MinusF1 | CellsOutput::Id => w.f2 - w.f1,
    }
}

/// Colour of band coordinate `t`: band `k = floor(t / period)` has `colors[k mod n]`; within
/// `width / 2` of a boundary the two bands' colours blend linearly (half and half on it).
fn bands(t: f64, period: f64, colors: &[DVec3], width: f64) -> DVec3 {
    let u = t / period;
    let k = u.floor();
    let x = (u - k) * period;
    let n = colors.len() as i64;
    let pick = |k: f64| colors[(k as i64).rem_euclid(n) as usize];
    let c = pick(k);
    if width > 0.0 {
        let half = 0.5 * width;
        if x < half {
            return c.lerp(pick(k - 1.0), 0.5 - x / width);
        }
        if period - x < half {
            return c.lerp(pick(k + 1.0), 0.5 - (period - x) / width);
        }
    }
    c
}

/// The square wave `(−1)^floor(x / size)`, ramping linearly through 0 across `width` centred
/// on each step.
fn square(x: f64, size: f64, width: f64) -> f64 {
    let u = x / size;
    let k = u.floor();
    let sign = if (k as i64).rem_euclid(2) == 0 { 1.0 } else { -1.0 };
    if width > 0.0 {
        let r = (u - k) * size;
        let e = r.min(size - r);
        sign * (2.0 * e / width).min(1.0)
    } else {
        sign
    }
}

/// `colors` spread evenly over `v` in 0..1, interpolated linearly.
fn palette(colors: &[DVec3], v: f64) -> DVec3 {
    if colors.len() == 1 {
        return colors[0];
    }
    let x = v.clamp(0.0, 1.0) * (colors.len() - 1) as f64;
    let i = (x.floor() as usize).min(colors.len() - 2);
    colors[i].lerp(colors[i + 1], x - i as f64)
}

/// The ramp's colour at `s`: linear between stops, clamped outside.
fn ramp(stops: &[(f64, DVec3)], s: f64) -> DVec3 {
    let first = stops[0];
    if s.is_nan() || s <= first.0 {
        return first.1;
    }
    for w in stops.windows(2) {
        let ((t0, c0), (t1, c1)) = (w[0], w[1]);
        if s < t1 {
            return if t1 > t0 { c0.lerp(c1, (s - t0) / (t1 - t0)) } else { c1 };
        }
    }
    stops[stops.len() - 1].1
}

/// `d luminance(ramp(s)) / ds`.
fn ramp_luminance_slope(stops: &[(f64, DVec3)], s: f64) -> f64 {
    for w in stops.windows(2) {
        let ((t0, c0), (t1, c1)) = (w[0], w[1]);
        if s > t0 && s < t1 {
            return (luminance(c1) - luminance(c0)) / (t1 - t0);
        }
    }
    0.0
}

/// Compiles definitions into a library's nodes.
struct Compiler<'a> {
    defs: &'a BTreeMap<String, TextureDef>,
    lib: &'a mut TextureLibrary,
    /// Names being compiled, outermost first.
    stack: Vec<String>,
}

impl Compiler<'_> {
    fn push(&mut self, node: Node) -> TextureId {
        let id = TextureId(u32::try_from(self.lib.nodes.len()).expect("fewer than 2³² texture nodes"));
        self.lib.nodes.push(node);
        id
    }

    fn named(&mut self, name: &str) -> Result<TextureId, TextureError> {
        if let Some(id) = self.lib.id(name) {
            return Ok(id);
        }
        let defs = self.defs;
        let def = &defs[name];
        self.stack.push(name.to_string());
        let id = self.node(def, name)?;
        self.stack.pop();
        self.lib.names.insert(name.to_string(), id);
        Ok(id)
    }

    fn reference(&mut self, r: &TextureRef, path: &str) -> Result<TextureId, TextureError> {
        match r {
            TextureRef::Name(n) => {
                if let Some(id) = self.lib.id(n) {
                    return Ok(id);
                }
                if let Some(i) = self.stack.iter().position(|s| s == n) {
                    let mut names = self.stack[i..].to_vec();
                    names.push(n.clone());
                    let chain: Vec<String> = names.iter().map(|s| format!("`{s}`")).collect();
                    return Err(TextureError {
                        path: path.to_string(),
                        message: format!(
                            "reference cycle: {}; a texture cannot contain itself",
                            chain.join(" → ")
                        ),
                        kind: TextureErrorKind::Cycle { names },
                    });
                }
                if self.defs.contains_key(n) {
                    return self.named(n);
                }
                let known: std::collections::BTreeSet<&str> = self
                    .defs
                    .keys()
                    .map(String::as_str)
                    .chain(self.lib.names.keys().map(String::as_str))
                    .collect();
                let suggestion = crate::math::suggest::nearest(n, known.iter().copied()).map(str::to_string);
                let mut message = format!("unknown texture `{n}`");
                if let Some(s) = &suggestion {
                    message += &format!("; did you mean `{s}`?");
                } else if Color::from_hex(n).is_some() {
                    message += &format!(
                        "; a string here names a texture: for a colour write `{{ type = \"solid\", color = \"{n}\" }}`"
                    );
                }
                if known.is_empty() {
                    message += " (no textures are defined)";
                } else {
                    let mut list: Vec<String> = known.iter().take(20).map(|k| format!("`{k}`")).collect();
                    if known.len() > 20 {
                        list.push("...".into());
                    }
                    message += &format!(" (defined: {})", list.join(", "));
                }
                Err(TextureError {
                    path: path.to_string(),
                    message,
                    kind: TextureErrorKind::UnknownName { name: n.clone(), suggestion },
                })
            }
            TextureRef::Constant(v) => {
                finite(*v, path)?;
                Ok(self.push(Node::Constant(*v)))
            }
            TextureRef::Inline(def) => self.node(def, path),
        }
    }

    fn node(&mut self, def: &TextureDef, path: &str) -> Result<TextureId, TextureError> {
        let node = match def {
            TextureDef::Solid(d) => Node::Solid(color(&d.color, &join(path, "color"))?),
            TextureDef::Stripes(d) => Node::Bands {
                shape: BandShape::Slab(direction(d.axis, d.direction, Axis::F, path)?),
                period: positive(d.period, &join(path, "period"))?,
                colors: colors(&d.colors, &join(path, "colors"), 1)?,
                width: width(d.width, d.period, "period", &join(path, "width"))?,
                warp: Warp { amount: 0.0, scale: DVec3::ONE, octaves: Octaves::default() },
            },
            TextureDef::Checks(d) => {
                let c = colors(&d.colors, &join(path, "colors"), 2)?;
                if c.len() != 2 {
                    return Err(invalid(
                        &join(path, "colors"),
                        format!("`checks` takes exactly two colours, found {}", c.len()),
                    ));
                }
                Node::Checks {
                    size: positive(d.size, &join(path, "size"))?,
                    colors: [c[0], c[1]],
                    width: width(d.width, d.size, "size", &join(path, "width"))?,
                }
            }
            TextureDef::Rings(d) => Node::Bands {
                shape: BandShape::Cylinder(direction(d.axis, d.direction, Axis::C, path)?),
                period: positive(d.period, &join(path, "period"))?,
                colors: colors(&d.colors, &join(path, "colors"), 1)?,
                width: width(d.width, d.period, "period", &join(path, "width"))?,
                warp: warp(d.amount, d.scale, d.octaves, path)?,
            },
            TextureDef::Onion(d) => Node::Bands {
                shape: BandShape::Sphere,
                period: positive(d.period, &join(path, "period"))?,
                colors: colors(&d.colors, &join(path, "colors"), 1)?,
                width: width(d.width, d.period, "period", &join(path, "width"))?,
                warp: Warp { amount: 0.0, scale: DVec3::ONE, octaves: Octaves::default() },
            },
            TextureDef::Marble(d) => Node::Marble {
                dir: direction(d.axis, d.direction, Axis::F, path)?,
                period: positive(d.period, &join(path, "period"))?,
                colors: colors(&d.colors, &join(path, "colors"), 1)?,
                warp: warp(d.amount, d.scale, d.octaves, path)?,
            },
            TextureDef::Granite(d) => {
                let c = colors(&d.colors, &join(path, "colors"), 1)?;
                let n = c.len();
                let thresholds: Vec<f64> = match &d.thresholds {
                    None => (0..n - 1).map(|i| -0.25 + 0.5 * (i + 1) as f64 / n as f64).collect(),
                    Some(t) => {
                        let tp = join(path, "thresholds");
                        if t.len() != n - 1 {
                            return Err(invalid(
                                &tp,
                                format!(
                                    "{} colours need {} thresholds (one fewer), found {}",
                                    n,
                                    n - 1,
                                    t.len()
                                ),
                            ));
                        }
                        for (i, v) in t.iter().enumerate() {
                            finite(*v, &format!("{tp}[{i}]"))?;
                            if i > 0 && *v <= t[i - 1] {
                                return Err(invalid(
                                    &format!("{tp}[{i}]"),
                                    format!("thresholds must increase: {v} follows {}", t[i - 1]),
                                ));
                            }
                        }
                        t.clone()
                    }
                };
                Node::Granite {
                    scale: scale(d.scale, &join(path, "scale"))?,
                    octaves: Octaves {
                        octaves: octaves(d.octaves, &join(path, "octaves"))?,
                        ..Octaves::default()
                    },
                    colors: c,
                    thresholds: thresholds.into(),
                    width: non_negative(d.width, &join(path, "width"))?,
                }
            }
            TextureDef::Cells(d) => {
                let jp = join(path, "jitter");
                let jitter = finite(d.jitter, &jp)?;
                if !(0.0..=1.0).contains(&jitter) {
                    return Err(invalid(&jp, format!("must be a number in 0..1, found {jitter}")));
                }
                Node::Cells(Box::new(CellsNode {
                    scale: scale(d.scale, &join(path, "scale"))?,
                    jitter,
                    output: d.output,
                    colors: colors(&d.colors, &join(path, "colors"), 1)?,
                    mortar: non_negative(d.mortar, &join(path, "mortar"))?,
                    mortar_color: color(&d.mortar_color, &join(path, "mortar_color"))?,
                    width: non_negative(d.width, &join(path, "width"))?,
                    seed: d.seed,
                }))
            }
            TextureDef::Ramp(d) => {
                let sp = join(path, "stops");
                if d.stops.is_empty() {
                    return Err(invalid(&sp, "a ramp needs at least one stop [t, colour]"));
                }
                let mut stops = Vec::with_capacity(d.stops.len());
                for (i, s) in d.stops.iter().enumerate() {
                    let ip = format!("{sp}[{i}]");
                    finite(s.t, &ip)?;
                    if i > 0 && s.t < d.stops[i - 1].t {
                        return Err(invalid(
                            &ip,
                            format!("stops must be in order of t: {} follows {}", s.t, d.stops[i - 1].t),
                        ));
                    }
                    stops.push((s.t, color(&s.color, &ip)?));
                }
                let input = self.reference(&d.input, &join(path, "input"))?;
                Node::Ramp { input, stops: stops.into() }
            }
            TextureDef::Noise(d) => Node::Noise { scale: scale(d.scale, &join(path, "scale"))? },
            TextureDef::Fbm(d) | TextureDef::Turbulence(d) => Node::Fractal {
                scale: scale(d.scale, &join(path, "scale"))?,
                octaves: Octaves {
                    octaves: octaves(d.octaves, &join(path, "octaves"))?,
                    lacunarity: positive(d.lacunarity, &join(path, "lacunarity"))?,
                    gain: positive(d.gain, &join(path, "gain"))?,
                },
                abs: matches!(def, TextureDef::Turbulence(_)),
            },
            TextureDef::Constant(d) => Node::Constant(finite(d.value, &join(path, "value"))?),
            TextureDef::Coordinate(d) => {
                let dir = direction(d.axis, d.direction, Axis::F, path)?;
                Node::Coordinate(dir * scale(d.scale, &join(path, "scale"))?)
            }
            TextureDef::Mix(d) => {
                let a = self.reference(&d.a, &join(path, "a"))?;
                let b = self.reference(&d.b, &join(path, "b"))?;
                let by = self.reference(&d.by, &join(path, "by"))?;
                Node::Mix { a, b, by }
            }
            TextureDef::Layers(d) => {
                let sp = join(path, "stack");
                if d.stack.is_empty() {
                    return Err(invalid(&sp, "`layers` needs at least one layer `{ texture = ... }`"));
                }
                let mut layers = Vec::with_capacity(d.stack.len());
                for (i, l) in d.stack.iter().enumerate() {
                    let lp = format!("{sp}[{i}]");
                    let t = self.reference(&l.texture, &join(&lp, "texture"))?;
                    let o = self.reference(&l.opacity, &join(&lp, "opacity"))?;
                    layers.push((t, o));
                }
                Node::Layers(layers.into())
            }
            TextureDef::Transform(d) => {
                let s = scale(d.scale, &join(path, "scale"))?;
                let r = triple(d.rotation, &join(path, "rotation"))? * (std::f64::consts::PI / 180.0);
                let offset = triple(d.offset, &join(path, "offset"))?;
                let m = DMat3::from_rotation_z(r.z)
                    * DMat3::from_rotation_y(r.y)
                    * DMat3::from_rotation_x(r.x)
                    * DMat3::from_diagonal(s);
                let child = self.reference(&d.texture, &join(path, "texture"))?;
                Node::Transform { child, m, offset }
            }
        };
        Ok(self.push(node))
    }
}

fn finite(v: f64, path: &str) -> Result<f64, TextureError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(path, format!("must be a finite number, found {v}")))
    }
}

fn positive(v: f64, path: &str) -> Result<f64, TextureError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(path, format!("must be a number > 0, found {v}")))
    }
}

fn non_negative(v: f64, path: &str) -> Result<f64, TextureError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(path, format!("must be a number >= 0, found {v}")))
    }
}

fn width(v: f64, limit: f64, limit_name: &str, path: &str) -> Result<f64, TextureError> {
    let v = non_negative(v, path)?;
    if v > limit {
        return Err(invalid(path, format!("must be at most `{limit_name}` ({limit}), found {v}")));
    }
    Ok(v)
}

fn octaves(v: u32, path: &str) -> Result<u32, TextureError> {
    if (1..=16).contains(&v) {
        Ok(v)
    } else {
        Err(invalid(path, format!("must be an integer in 1..=16, found {v}")))
    }
}

fn triple(v: [f64; 3], path: &str) -> Result<DVec3, TextureError> {
    for (i, c) in v.iter().enumerate() {
        finite(*c, &format!("{path}[{i}]"))?;
    }
    Ok(DVec3::from_array(v))
}

fn scale(s: Scale, path: &str) -> Result<DVec3, TextureError> {
    match s {
        Scale::Uniform(v) => positive(v, path).map(DVec3::splat),
        Scale::PerAxis(v) => {
            for (i, c) in v.iter().enumerate() {
                positive(*c, &format!("{path}[{i}]"))?;
            }
            Ok(DVec3::from_array(v))
        }
    }
}

fn direction(
    axis: Option<Axis>,
    dir: Option<[f64; 3]>,
    default: Axis,
    path: &str,
) -> Result<DVec3, TextureError> {
    match (axis, dir) {
        (Some(_), Some(_)) => Err(invalid(&join(path, "direction"), "give `axis` or `direction`, not both")),
        (Some(a), None) => Ok(DVec3::from_array(a.unit())),
        (None, None) => Ok(DVec3::from_array(default.unit())),
        (None, Some(d)) => {
            let dp = join(path, "direction");
            let d = triple(d, &dp)?;
            let len = d.length();
            if !(len > 0.0 && len.is_finite()) {
                return Err(invalid(&dp, "a direction must be a non-zero vector [f, h, c]"));
            }
            Ok(d / len)
        }
    }
}

fn warp(amount: f64, s: Scale, o: u32, path: &str) -> Result<Warp, TextureError> {
    Ok(Warp {
        amount: non_negative(amount, &join(path, "amount"))?,
        scale: scale(s, &join(path, "scale"))?,
        octaves: Octaves { octaves: octaves(o, &join(path, "octaves"))?, ..Octaves::default() },
    })
}

fn color(c: &Color, path: &str) -> Result<DVec3, TextureError> {
    for (i, v) in c.0.iter().enumerate() {
        if !(v.is_finite() && (0.0..=1.0).contains(v)) {
            return Err(invalid(
                path,
                format!(
                    "the {} channel is {v}; linear colour channels must be in 0..1",
                    ["red", "green", "blue"][i]
                ),
            ));
        }
    }
    Ok(c.to_dvec3())
}

fn colors(list: &[Color], path: &str, min: usize) -> Result<Box<[DVec3]>, TextureError> {
    if list.len() < min {
        return Err(invalid(
            path,
            format!("needs at least {min} colour{}, found {}", if min == 1 { "" } else { "s" }, list.len()),
        ));
    }
    list.iter().enumerate().map(|(i, c)| color(c, &format!("{path}[{i}]"))).collect()
}
