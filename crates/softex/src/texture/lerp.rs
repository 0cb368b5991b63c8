//! Texture in-betweening: interpolating the parameters of two nodes of the same shape (each
//! node's `lerp`, with [`Lerp`]), and inlining named references so that two trees can be
//! compared node by node.

use std::collections::BTreeMap;

use super::check::{invalid, join, TextureError, TextureErrorKind};
use super::color::Color;
use super::compile::{MAX_TEXTURE_COST, MAX_TEXTURE_DEPTH};
use super::def::{node_table, TextureDef, TextureRef};
use super::nodes::NodeDef;
use super::params::Scale;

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
    lerp_nodes(a, b, Lerp(t))
}

/// Generates `lerp_nodes`, the `match` of two nodes of the same kind to their `lerp`.
macro_rules! lerp_nodes {
    ($($(#[$doc:meta])* $variant:ident($name:literal, $def:ident) => $node:ident;)*) => {
        fn lerp_nodes(a: &TextureDef, b: &TextureDef, l: Lerp) -> Option<TextureDef> {
            match (a, b) {
                $((TextureDef::$variant(x), TextureDef::$variant(y)) => {
                    x.lerp(y, l).map(TextureDef::$variant)
                })*
                _ => None,
            }
        }
    };
}
node_table!(lerp_nodes);

/// Replace every name in `def` (recursively) by an inline copy of its definition in `defs`,
/// so that [`lerp_defs`] can interpolate what the names refer to. Errors (unknown names,
/// cycles, a tree deeper than [`MAX_TEXTURE_DEPTH`] or, once inlined, larger than
/// [`MAX_TEXTURE_COST`] nodes) carry the path of the reference relative to `path`.
pub fn inline_names(
    def: &TextureDef,
    defs: &BTreeMap<String, TextureDef>,
    path: &str,
) -> Result<TextureDef, TextureError> {
    let mut stack = Vec::new();
    inline_def(def, defs, path, &mut stack, &mut 0)
}

fn inline_def(
    def: &TextureDef,
    defs: &BTreeMap<String, TextureDef>,
    path: &str,
    stack: &mut Vec<String>,
    made: &mut u64,
) -> Result<TextureDef, TextureError> {
    // A shared sub-tree is copied once per reference: bound the copies (and the recursion).
    *made += 1;
    if *made > MAX_TEXTURE_COST {
        return Err(invalid(
            path,
            format!(
                "in-betweening copies every use of a named texture: this one makes more than \
                 {MAX_TEXTURE_COST} nodes"
            ),
        ));
    }
    if stack.len() >= MAX_TEXTURE_DEPTH as usize {
        return Err(invalid(
            path,
            format!("textures are nested more than {MAX_TEXTURE_DEPTH} levels deep; at most {MAX_TEXTURE_DEPTH} are allowed"),
        ));
    }
    let mut out = def.clone();
    out.each_child(|child, field| {
        *child = inline_ref(child, defs, &join(path, field), stack, made)?;
        Ok(())
    })?;
    Ok(out)
}

fn inline_ref(
    r: &TextureRef,
    defs: &BTreeMap<String, TextureDef>,
    path: &str,
    stack: &mut Vec<String>,
    made: &mut u64,
) -> Result<TextureRef, TextureError> {
    match r {
        TextureRef::Constant(_) => Ok(r.clone()),
        TextureRef::Inline(d) => Ok(TextureRef::inline(inline_def(d, defs, path, stack, made)?)),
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
            let d = inline_def(def, defs, n, stack, made)?;
            stack.pop();
            Ok(TextureRef::inline(d))
        }
    }
}

/// `a` if it equals `b`: a discrete choice both ends share.
pub(super) fn same<T: PartialEq>(a: T, b: T) -> Option<T> {
    (a == b).then_some(a)
}

/// Linear interpolation at `t`, of the parameter types nodes share.
#[derive(Clone, Copy)]
pub(super) struct Lerp(f64);

impl Lerp {
    /// A number.
    pub(super) fn num(self, a: f64, b: f64) -> f64 {
        a + self.0 * (b - a)
    }
    /// A triple, component by component.
    pub(super) fn v3(self, a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [self.num(a[0], b[0]), self.num(a[1], b[1]), self.num(a[2], b[2])]
    }
    /// An optional triple (a direction): `None` if given at one end only.
    pub(super) fn opt3(self, a: Option<[f64; 3]>, b: Option<[f64; 3]>) -> Option<Option<[f64; 3]>> {
        match (a, b) {
            (None, None) => Some(None),
            (Some(a), Some(b)) => Some(Some(self.v3(a, b))),
            _ => None,
        }
    }
    /// A colour, channel by channel.
    pub(super) fn color(self, a: Color, b: Color) -> Color {
        Color(self.v3(a.0, b.0))
    }
    /// Two colour lists of the same length, pairwise.
    pub(super) fn colors(self, a: &[Color], b: &[Color]) -> Option<Vec<Color>> {
        (a.len() == b.len()).then(|| a.iter().zip(b).map(|(a, b)| self.color(*a, *b)).collect())
    }
    /// A scale: uniform if both are, else per axis.
    pub(super) fn scale(self, a: Scale, b: Scale) -> Scale {
        match (a, b) {
            (Scale::Uniform(a), Scale::Uniform(b)) => Scale::Uniform(self.num(a, b)),
            _ => Scale::PerAxis(self.v3(a.factors(), b.factors())),
        }
    }
    /// A child slot: the same name, two numbers, or two inline nodes in between.
    pub(super) fn child(self, a: &TextureRef, b: &TextureRef) -> Option<TextureRef> {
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
