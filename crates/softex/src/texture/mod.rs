//! Solid textures of the abstract texture coordinate `<f,h,c>`.
//!
//! A scene declares textures as a table of named nodes ([`TextureDef`], TOML or JSON, tagged
//! by `type`); a node's inputs ([`TextureRef`]) are names of other textures, inline nodes or
//! numbers. [`TextureLibrary::compile`] resolves names, rejects unknown names (suggesting the
//! nearest), reference cycles and out-of-range parameters (each error with the field's path),
//! and produces a flat node array evaluated without lookups or allocation:
//!
//! ```
//! use std::collections::BTreeMap;
//! use softex::texture::{TextureDef, TextureLibrary};
//! use glam::DVec3;
//!
//! let defs: BTreeMap<String, TextureDef> = toml::from_str(r##"
//!     [slices]
//!     type = "stripes"
//!     axis = "h"
//!     period = 0.4
//!     colors = ["#d9482b", "#f2e3c6", "#3a6ea5"]
//! "##).unwrap();
//! let lib = TextureLibrary::compile(&defs).unwrap();
//! let id = lib.id("slices").unwrap();
//! let c = lib.color(id, DVec3::new(0.0, 0.5, 0.0)); // h = 0.5 is in the second slice
//! assert!((c.x - 0.888).abs() < 1e-3);
//! ```
//!
//! Every node evaluates to both a linear RGB colour ([`TextureLibrary::color`]) and a scalar
//! ([`TextureLibrary::scalar`]): colour nodes' scalar is their luminance
//! ([`color::luminance`]); scalar nodes' colour is the grey `clamp(s, 0, 1)`
//! ([`color::grey`]); so any node can feed any slot. [`bump`] turns scalar textures into
//! perturbed normals (Blinn 1978, and the paper's two angles α, β), and [`lerp_defs`]
//! interpolates the parameters of two nodes for texture in-betweening.
//!
//! `docs/textures.md` documents every node, its parameters and defaults, and the exact noise
//! algorithms.

pub mod bump;
mod check;
pub mod color;
mod compile;
mod def;
pub mod filter;
mod lerp;
mod library;
mod memo;
mod nodes;
pub mod noise;
mod params;
mod read;

pub use check::{TextureError, TextureErrorKind};
pub use color::Color;
pub use compile::{MAX_TEXTURE_COST, MAX_TEXTURE_DEPTH};
pub use def::{Kind, TextureDef, TextureRef};
pub use filter::Footprint;
pub use lerp::{inline_names, lerp_defs};
pub use library::{TextureId, TextureLibrary};
/// Every node's definition (`*Def`) and its parameter types ([`Stop`], [`Layer`],
/// [`CellsOutput`]), and [`GRADIENT_STEP`].
pub use nodes::*;
pub use params::{Axis, Scale};
