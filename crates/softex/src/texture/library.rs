//! [`TextureLibrary`]: named texture definitions compiled into a flat array of nodes (see
//! `compile.rs`), and their evaluation (colour, scalar, scalar gradient) through the closed
//! [`Node`] enum: one `match`, no dynamic calls and no allocation per evaluation.

use std::collections::BTreeMap;

use glam::{DVec3, Vec3};

use super::def::node_table;
use super::filter::Footprint;
use super::memo::{self, Query};
use super::nodes::{self, Eval};

/// The handle of a compiled texture node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TextureId(pub(super) u32);

impl TextureId {
    /// The node's index in its library.
    #[must_use]
    pub fn index(self) -> usize {
        self.0 as usize
    }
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
    /// The nodes; a node's children come before it.
    pub(super) nodes: Vec<Node>,
    /// The named ones.
    pub(super) names: BTreeMap<String, TextureId>,
    /// Per node: what compiling learnt about its place in the graph (same index as `nodes`).
    pub(super) meta: Vec<NodeMeta>,
    /// This library's identity in the evaluation memo (`memo.rs`): fresh whenever nodes are
    /// added, so that a cached value is never read back for another library's node.
    pub(super) uid: u64,
}

/// What compiling learnt about a node: how often it is referenced, how deep its tree is and how
/// many node evaluations one evaluation of it costs.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct NodeMeta {
    /// References to it from other nodes' slots (with repeats) and from compiled inline slots.
    /// A node referenced more than once is *shared*: its evaluations go through the memo, so
    /// that a shared sub-tree is evaluated once per point, not once per reference.
    pub(super) refs: u32,
    /// Levels of nodes from it to its deepest leaf (a leaf is 1).
    pub(super) depth: u32,
    /// Node evaluations one evaluation costs, a repeated child counted once (the memo answers
    /// the repeats): `1 + Σ` over its distinct children. Saturates.
    pub(super) cost: u64,
}

impl TextureLibrary {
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
        let i = id.index();
        if self.shared(i) {
            let [r, g, b, _] =
                memo::cached(self.uid, i, Query::Color, p, None, || v3(self.nodes[i].color(self, p)));
            return DVec3::new(r, g, b);
        }
        self.nodes[i].color(self, p)
    }

    /// Scalar value of texture `id` at `fhc`.
    ///
    /// # Panics
    /// If `id` is not from this library.
    #[must_use]
    pub fn scalar(&self, id: TextureId, p: DVec3) -> f64 {
        let i = id.index();
        if self.shared(i) {
            return memo::cached(self.uid, i, Query::Scalar, p, None, || s1(self.nodes[i].scalar(self, p)))
                [0];
        }
        self.nodes[i].scalar(self, p)
    }

    /// Scalar value of texture `id` at `fhc` and its gradient with respect to `fhc`.
    ///
    /// Analytic for `noise`, `fbm`, `turbulence`, `constant`, `coordinate`, and through `mix`,
    /// `layers`, `ramp` and `transform` (chain rule); other nodes use central differences with
    /// step [`GRADIENT_STEP`](super::GRADIENT_STEP). The value is exactly
    /// [`scalar`](Self::scalar)'s.
    ///
    /// # Panics
    /// If `id` is not from this library.
    #[must_use]
    pub fn scalar_gradient(&self, id: TextureId, p: DVec3) -> (f64, DVec3) {
        let i = id.index();
        if self.shared(i) {
            let [v, x, y, z] =
                memo::cached(self.uid, i, Query::Gradient, p, None, || sg(self.nodes[i].gradient(self, p)));
            return (v, DVec3::new(x, y, z));
        }
        self.nodes[i].gradient(self, p)
    }

    /// Linear RGB colour of texture `id` averaged over the footprint `fp` about `fhc`
    /// (antialiased; see [`Footprint`]). Exactly [`color_f64`](Self::color_f64) for
    /// [`Footprint::ZERO`].
    ///
    /// # Panics
    /// If `id` is not from this library.
    #[must_use]
    pub fn color_filtered(&self, id: TextureId, p: DVec3, fp: &Footprint) -> DVec3 {
        let i = id.index();
        if self.shared(i) {
            let [r, g, b, _] = memo::cached(self.uid, i, Query::ColorFiltered, p, Some(fp), || {
                v3(self.nodes[i].color_filtered(self, p, fp))
            });
            return DVec3::new(r, g, b);
        }
        self.nodes[i].color_filtered(self, p, fp)
    }

    /// Scalar of texture `id` averaged over the footprint `fp` about `fhc`. Exactly
    /// [`scalar`](Self::scalar) for [`Footprint::ZERO`].
    ///
    /// # Panics
    /// If `id` is not from this library.
    #[must_use]
    pub fn scalar_filtered(&self, id: TextureId, p: DVec3, fp: &Footprint) -> f64 {
        let i = id.index();
        if self.shared(i) {
            return memo::cached(self.uid, i, Query::ScalarFiltered, p, Some(fp), || {
                s1(self.nodes[i].scalar_filtered(self, p, fp))
            })[0];
        }
        self.nodes[i].scalar_filtered(self, p, fp)
    }

    /// [`scalar_filtered`](Self::scalar_filtered) and its gradient with respect to `fhc`
    /// (analytic where [`scalar_gradient`](Self::scalar_gradient) is, else central
    /// differences): what bumps read from filtered textures.
    ///
    /// # Panics
    /// If `id` is not from this library.
    #[must_use]
    pub fn scalar_gradient_filtered(&self, id: TextureId, p: DVec3, fp: &Footprint) -> (f64, DVec3) {
        let i = id.index();
        if self.shared(i) {
            let [v, x, y, z] = memo::cached(self.uid, i, Query::GradientFiltered, p, Some(fp), || {
                sg(self.nodes[i].gradient_filtered(self, p, fp))
            });
            return (v, DVec3::new(x, y, z));
        }
        self.nodes[i].gradient_filtered(self, p, fp)
    }

    /// Whether texture `id` is the same everywhere (a `solid` or `constant` node): neither
    /// `<f,h,c>` nor a filter footprint changes what it gives, filtered or not.
    #[must_use]
    pub fn is_constant(&self, id: TextureId) -> bool {
        matches!(self.nodes.get(id.index()), Some(Node::Solid(_) | Node::Constant(_)))
    }

    /// Whether the filtered evaluations of texture `id` ([`color_filtered`](Self::color_filtered)
    /// and the rest) are its averages over a footprint, up to the filters' own approximations.
    /// Not for a `mix` or `layers` whose weight varies over children that vary too (the
    /// children's averages mixed by the weight's miss their covariance), nor for a `cells`
    /// colour per cell without mortar (sharp borders between stones), nor for any node above
    /// one of those. Where this is false the rasterizer supersamples the shading inside the
    /// pixel (`docs/textures.md`, "Where filtering is not exact"): the one place that decides.
    ///
    /// # Panics
    /// If `id` is not from this library.
    #[must_use]
    pub fn filters_exactly(&self, id: TextureId) -> bool {
        // One pass up to `id` (children come before their parents): linear in the nodes, however
        // often a sub-tree is shared.
        let mut exact = Vec::with_capacity(id.index() + 1);
        for node in &self.nodes[..=id.index()] {
            let e = node.filters_exactly(self, &exact);
            exact.push(e);
        }
        exact[id.index()]
    }

    /// Whether node `i` is referenced more than once (its evaluations are memoised).
    #[inline]
    fn shared(&self, i: usize) -> bool {
        // `meta` is as long as `nodes` for a compiled library; a node without one is unshared.
        self.meta.get(i).is_some_and(|m| m.refs > 1)
    }
}

// The memo stores four numbers: a colour (and a spare), a scalar, or a scalar and its gradient.
#[inline]
fn v3(c: DVec3) -> [f64; 4] {
    [c.x, c.y, c.z, 0.0]
}
#[inline]
fn s1(s: f64) -> [f64; 4] {
    [s, 0.0, 0.0, 0.0]
}
#[inline]
fn sg((v, g): (f64, DVec3)) -> [f64; 4] {
    [v, g.x, g.y, g.z]
}

/// Generates [`Node`] and its evaluation `match`es from the node table.
macro_rules! compiled {
    ($($(#[$doc:meta])* $variant:ident($name:literal, $def:ident) => $node:ident;)*) => {
        /// A compiled node: one variant per kind, holding its compiled form from `nodes/`.
        /// Children are ids of nodes compiled before it.
        #[derive(Debug, Clone)]
        pub(super) enum Node {
            $(
                #[doc = concat!("`", $name, "`")]
                $variant(nodes::$node),
            )*
        }

        impl Node {
            #[inline]
            fn color(&self, lib: &TextureLibrary, p: DVec3) -> DVec3 {
                match self {
                    $(Node::$variant(n) => n.color(lib, p),)*
                }
            }

            #[inline]
            fn scalar(&self, lib: &TextureLibrary, p: DVec3) -> f64 {
                match self {
                    $(Node::$variant(n) => n.scalar(lib, p),)*
                }
            }

            #[inline]
            fn gradient(&self, lib: &TextureLibrary, p: DVec3) -> (f64, DVec3) {
                match self {
                    $(Node::$variant(n) => n.gradient(lib, p),)*
                }
            }

            fn filters_exactly(&self, lib: &TextureLibrary, exact: &[bool]) -> bool {
                match self {
                    $(Node::$variant(n) => n.filters_exactly(lib, exact),)*
                }
            }

            #[inline]
            fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
                match self {
                    $(Node::$variant(n) => n.color_filtered(lib, p, fp),)*
                }
            }

            #[inline]
            fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
                match self {
                    $(Node::$variant(n) => n.scalar_filtered(lib, p, fp),)*
                }
            }

            #[inline]
            fn gradient_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> (f64, DVec3) {
                match self {
                    $(Node::$variant(n) => n.gradient_filtered(lib, p, fp),)*
                }
            }
        }
    };
}
node_table!(compiled);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filters_exactly_flags_mixes_over_varying_children_and_bare_cells() {
        let defs: BTreeMap<String, super::super::TextureDef> = toml::from_str(
            r##"
            stripes = { type = "stripes", period = 0.2 }
            weight = { type = "fbm" }
            stones = { type = "cells" }
            mortared = { type = "cells", mortar = 0.1 }
            f1 = { type = "cells", output = "f1" }
            fixed_mix = { type = "mix", a = "stripes", b = "stones", by = 0.3 }
            weighted_solids = { type = "mix", a = { type = "solid", color = "#ff0000" }, b = { type = "solid", color = "#0000ff" }, by = "weight" }
            weighted_stripes = { type = "mix", a = "stripes", b = { type = "solid", color = "#0000ff" }, by = "weight" }
            moved_stones = { type = "transform", scale = 2, texture = "stones" }
            ramp_of_stones = { type = "ramp", input = "stones" }
            ramp_of_weight = { type = "ramp", input = "weight" }
            fixed_layers = { type = "layers", stack = [{ texture = "stripes" }, { texture = "mortared", opacity = 0.5 }] }
            weighted_layers = { type = "layers", stack = [{ texture = "stripes" }, { texture = "mortared", opacity = "weight" }] }
            "##,
        )
        .unwrap();
        let lib = TextureLibrary::compile(&defs).unwrap();
        let exact = |name: &str| lib.filters_exactly(lib.id(name).unwrap());
        for name in
            ["stripes", "weight", "mortared", "f1", "weighted_solids", "ramp_of_weight", "fixed_layers"]
        {
            assert!(exact(name), "{name}");
        }
        for name in
            ["stones", "fixed_mix", "weighted_stripes", "moved_stones", "ramp_of_stones", "weighted_layers"]
        {
            assert!(!exact(name), "{name}");
        }
    }

    #[test]
    fn nodes_stay_small() {
        // The node array is walked per pixel; the largest variant (`Bands`) sets the size.
        assert!(std::mem::size_of::<Node>() <= 128, "{}", std::mem::size_of::<Node>());
    }
}
