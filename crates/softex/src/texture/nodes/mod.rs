//! The texture nodes, one block each: its definition (serde + schema), defaults, reading from
//! the [`Bag`], compiling, evaluation and in-betweening. The table in `def.rs` lists them.
//!
//! This module is also the kit the blocks share: the two traits every block implements
//! ([`NodeDef`] for the definition, [`Eval`] for the compiled form), the serde default helpers,
//! and the few items of the sibling modules a block needs, imported here so that a block
//! imports only from its parent.
//!
//! To add a node, write its block in one of these files (or a new one, with its `mod` and
//! `pub use` lines here) — the `*Def` struct with its serde and schema attributes, `Default`,
//! `impl NodeDef` (`PARAMS`, `from_bag`, `compile`, `lerp`, and `each_child` if it has
//! children), the compiled struct and `impl Eval` with its filtered evaluation next to the
//! plain one (or reuse one, as `stripes`, `rings` and
//! `onion` share [`Bands`]) — and add its line to the table in `def.rs`. A parameter name no
//! node has used yet also needs its line in the `params!` table (`params.rs`). Then document
//! it in `docs/textures.md`, and add it to the round-trip list in `tests/texture.rs` and a
//! golden image in `tests/golden.rs`.

mod bands;
mod cells;
mod compose;
mod fractal;
mod pattern;

use glam::DVec3;
use serde::de;

// Each block's public `*Def` (and parameter types) and crate-visible compiled form, re-exported
// by name with the glob, so that a new node needs no line here.
pub use bands::*;
pub use cells::*;
pub use compose::*;
pub use fractal::*;
pub use pattern::*;

// The kit: what the blocks use from the sibling modules.
use super::check::{
    color, colors, direction, finite, invalid, join, non_negative, octaves, positive, scale, triple, unit,
    width, TextureError,
};
use super::color::{grey, luminance, Color};
use super::compile::Compiler;
use super::def::{TextureDef, TextureRef};
use super::filter::{self, Footprint};
use super::lerp::{same, Lerp};
use super::library::{TextureId, TextureLibrary};
use super::noise::{self, Octaves};
use super::params::{Axis, Bag, Scale};

/// Step of the central differences used for the gradient of nodes without an analytic one, in
/// the coordinates that node sees (after any enclosing `transform`).
pub const GRADIENT_STEP: f64 = 1e-4;

/// A node type as scene files declare it (a `*Def`): its parameters, how it is read from the
/// [`Bag`], compiled and in-betweened.
pub(super) trait NodeDef: Sized {
    /// The parameters it takes besides `type`, in the order error messages list them.
    const PARAMS: &'static [&'static str];
    /// What it compiles to (the table's compiled form is this, or made from it with `From`).
    type Node;
    /// The definition from the parameters read, defaults filled in. The [`Bag`] holds only
    /// parameters of [`PARAMS`](Self::PARAMS), `axis` and `direction` not both.
    fn from_bag<E: de::Error>(bag: Bag) -> Result<Self, E>;
    /// Checks the parameters (errors at `path`'s fields) and compiles the children.
    fn compile(&self, c: &mut Compiler, path: &str) -> Result<Self::Node, TextureError>;
    /// The parameters in between `self` (at 0) and `other` (at 1); `None` if the two differ in
    /// shape (see [`lerp_defs`](super::lerp_defs)).
    fn lerp(&self, other: &Self, l: Lerp) -> Option<Self>;
    /// Calls `f` on every child slot, in order, with its field path relative to the node
    /// (`"a"`, `"stack[0].texture"`). Nodes without children keep this default.
    fn each_child<F>(&mut self, f: F) -> Result<(), TextureError>
    where
        F: FnMut(&mut TextureRef, &str) -> Result<(), TextureError>,
    {
        let _ = f;
        Ok(())
    }
}

/// A compiled node: its colour, scalar and scalar gradient at `p`, children looked up in `lib`.
/// Colour nodes' scalar is their colour's luminance; scalar nodes' colour is the grey
/// `clamp(s, 0, 1)`.
pub(super) trait Eval {
    /// Linear RGB colour at `p`.
    fn color(&self, lib: &TextureLibrary, p: DVec3) -> DVec3;
    /// Scalar at `p`.
    fn scalar(&self, lib: &TextureLibrary, p: DVec3) -> f64;
    /// Scalar and gradient at `p`; by default central differences of
    /// [`scalar`](Self::scalar) with step [`GRADIENT_STEP`].
    #[inline]
    fn gradient(&self, lib: &TextureLibrary, p: DVec3) -> (f64, DVec3) {
        let h = GRADIENT_STEP;
        let d = |e: DVec3| (self.scalar(lib, p + e) - self.scalar(lib, p - e)) / (2.0 * h);
        (self.scalar(lib, p), DVec3::new(d(DVec3::X * h), d(DVec3::Y * h), d(DVec3::Z * h)))
    }
    /// Linear RGB colour averaged over the footprint `fp` about `p` (see `filter.rs`); exactly
    /// [`color`](Self::color) for [`Footprint::ZERO`].
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3;
    /// Scalar averaged over the footprint `fp` about `p`; exactly [`scalar`](Self::scalar) for
    /// [`Footprint::ZERO`].
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64;
    /// Whether the filtered forms are the node's average over a footprint (to the filter's
    /// own approximations: box for a pixel's weighting, faded octaves), given whether each
    /// child's are (`exact`, indexed by [`TextureId::index`]; children come before the node).
    /// False where the value can jump or correlate inside the footprint in a way the filtered
    /// form does not see: there the renderers supersample the shading (`docs/textures.md`,
    /// "Where filtering is not exact"). By default true: a leaf with a closed form.
    #[inline]
    fn filters_exactly(&self, lib: &TextureLibrary, exact: &[bool]) -> bool {
        let _ = (lib, exact);
        true
    }
    /// [`scalar_filtered`](Self::scalar_filtered) and its gradient (bumps from filtered
    /// textures); by default central differences with step [`GRADIENT_STEP`].
    #[inline]
    fn gradient_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> (f64, DVec3) {
        let h = GRADIENT_STEP;
        let s = |q: DVec3| self.scalar_filtered(lib, q, fp);
        let d = |e: DVec3| (s(p + e) - s(p - e)) / (2.0 * h);
        (s(p), DVec3::new(d(DVec3::X * h), d(DVec3::Y * h), d(DVec3::Z * h)))
    }
}

// serde defaults shared by several blocks (`#[serde(default = "...")]` names them).
fn black_white() -> Vec<Color> {
    vec![Color::BLACK, Color::WHITE]
}
fn one() -> f64 {
    1.0
}
fn four() -> u32 {
    4
}
fn hex(s: &str) -> Color {
    Color::from_hex(s).expect("a valid built-in colour")
}
fn is_default_scale(s: &Scale) -> bool {
    *s == Scale::Uniform(1.0)
}
