//! The texture nodes as scene files declare them: the node table, and from it [`TextureDef`]
//! and [`Kind`]; [`TextureRef`], a node's input.
//!
//! Serialization and the schema are derived (an internally tagged enum: `type = "stripes"`).
//! Deserialization is written by hand (see `read.rs`) so that every error keeps the path and
//! position of the offending value.

use std::borrow::Cow;

use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::{Deserialize, Serialize, Serializer};

use super::check::TextureError;
use super::nodes::{self, NodeDef};

/// The node table: one line per node type, in documentation order (of [`Kind::ALL`], the
/// schema and `docs/textures.md`). A line gives the variant of [`TextureDef`] and [`Kind`], the
/// name written in `type = "..."`, the definition (a [`NodeDef`] in `nodes/`) and its compiled
/// form (an `Eval` in `nodes/`, made with `From` from what the definition compiles to). Its doc
/// comment is the variant's, and the node's description in the schema.
///
/// `node_table!(m)` expands to `m! { the lines }`: `def.rs`, `read.rs`, `compile.rs`,
/// `library.rs` and `lerp.rs` each generate their `match` over the nodes from it.
macro_rules! node_table {
    ($then:ident) => {
        $then! {
            /// A single colour everywhere.
            Solid("solid", SolidDef) => Solid;
            /// Parallel slices (the paper's Figure 3), cycling through `colors` along an axis.
            Stripes("stripes", StripesDef) => Bands;
            /// A 3D checkerboard of two colours.
            Checks("checks", ChecksDef) => Checks;
            /// Concentric cylinders about an axis through the origin (wood), optionally turbulent.
            Rings("rings", RingsDef) => Bands;
            /// Concentric spheres about the origin.
            Onion("onion", OnionDef) => Bands;
            /// Stripes perturbed by turbulence, with a smooth periodic colour profile.
            Marble("marble", MarbleDef) => Marble;
            /// Speckles: fractal noise cut into colours at thresholds.
            Granite("granite", GraniteDef) => Granite;
            /// Worley / Voronoi cells: distances F1, F2, F2 − F1, or a palette colour per cell with
            /// mortar between (concrete with small stones).
            Cells("cells", CellsDef) => Cells;
            /// A scalar input mapped through colour stops.
            Ramp("ramp", RampDef) => Ramp;
            /// Perlin's improved noise (scalar, about -1..1).
            Noise("noise", NoiseDef) => Noise;
            /// Fractal sum of noise (scalar, about -1..1).
            Fbm("fbm", FractalDef) => Fbm;
            /// Fractal sum of |noise| (scalar, 0..1).
            Turbulence("turbulence", FractalDef) => Turbulence;
            /// A constant scalar.
            Constant("constant", ConstantDef) => Constant;
            /// One texture coordinate (f, h or c, or a direction), scaled (scalar).
            Coordinate("coordinate", CoordinateDef) => Coordinate;
            /// `a` and `b` mixed by a scalar.
            Mix("mix", MixDef) => Mix;
            /// A stack of textures composited bottom to top, each with an opacity.
            Layers("layers", LayersDef) => Layers;
            /// A child texture looked up at scaled, rotated and offset coordinates.
            Transform("transform", TransformDef) => Transform;
        }
    };
}
pub(super) use node_table;

/// Generates [`TextureDef`], [`Kind`] and their methods from the node table.
macro_rules! definitions {
    ($($(#[$doc:meta])* $variant:ident($name:literal, $def:ident) => $node:ident;)*) => {
        /// One texture node. Every node is a function of `<f,h,c>` giving both a colour and a scalar
        /// (see the module documentation for the conversions).
        #[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
        #[serde(tag = "type", deny_unknown_fields)]
        #[schemars(title = "Texture")]
        pub enum TextureDef {
            $(
                $(#[$doc])*
                #[serde(rename = $name)]
                $variant(nodes::$def),
            )*
        }

        /// The name of each node type, as written in `type = "..."`.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
        pub enum Kind {
            $(
                #[doc = concat!("`", $name, "`")]
                #[serde(rename = $name)]
                $variant,
            )*
        }

        impl Kind {
            /// Every kind, in documentation order.
            pub const ALL: [Kind; [$(Kind::$variant),*].len()] = [$(Kind::$variant),*];

            /// The name written in `type = "..."`.
            #[must_use]
            pub fn name(self) -> &'static str {
                match self {
                    $(Kind::$variant => $name,)*
                }
            }

            /// The parameters a node of this kind takes (besides `type`).
            #[must_use]
            pub fn params(self) -> &'static [&'static str] {
                match self {
                    $(Kind::$variant => <nodes::$def as NodeDef>::PARAMS,)*
                }
            }
        }

        impl TextureDef {
            /// This node's kind.
            #[must_use]
            pub fn kind(&self) -> Kind {
                match self {
                    $(TextureDef::$variant(_) => Kind::$variant,)*
                }
            }

            /// Calls `f` on every child slot of this node (not recursively), in order, with its
            /// field path relative to the node.
            pub(super) fn each_child<F>(&mut self, f: F) -> Result<(), TextureError>
            where
                F: FnMut(&mut TextureRef, &str) -> Result<(), TextureError>,
            {
                match self {
                    $(TextureDef::$variant(d) => d.each_child(f),)*
                }
            }
        }
    };
}
node_table!(definitions);

/// A texture slot: the name of a texture in the library, an inline node, or a number (a
/// `constant` node: grey of that value as a colour).
#[derive(Debug, Clone, PartialEq)]
pub enum TextureRef {
    /// `"name"`: a texture of the library.
    Name(String),
    /// A number: the constant scalar.
    Constant(f64),
    /// `{ type = "...", ... }`: a node written in place.
    Inline(Box<TextureDef>),
}

impl TextureRef {
    /// A reference to a named texture.
    #[must_use]
    pub fn name(name: impl Into<String>) -> TextureRef {
        TextureRef::Name(name.into())
    }

    /// An inline node.
    #[must_use]
    pub fn inline(def: TextureDef) -> TextureRef {
        TextureRef::Inline(Box::new(def))
    }
}

impl From<TextureDef> for TextureRef {
    fn from(def: TextureDef) -> Self {
        TextureRef::inline(def)
    }
}

impl From<f64> for TextureRef {
    fn from(v: f64) -> Self {
        TextureRef::Constant(v)
    }
}

impl From<&str> for TextureRef {
    fn from(v: &str) -> Self {
        TextureRef::name(v)
    }
}

impl Serialize for TextureRef {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            TextureRef::Name(n) => s.serialize_str(n),
            TextureRef::Constant(v) => s.serialize_f64(*v),
            TextureRef::Inline(d) => d.serialize(s),
        }
    }
}

impl JsonSchema for TextureRef {
    fn schema_name() -> Cow<'static, str> {
        "TextureRef".into()
    }
    fn json_schema(g: &mut SchemaGenerator) -> Schema {
        let node = g.subschema_for::<TextureDef>();
        json_schema!({
            "description": "The name of a texture, an inline texture table, or a number (a constant).",
            "anyOf": [ { "type": "string" }, { "type": "number" }, node ]
        })
    }
}
