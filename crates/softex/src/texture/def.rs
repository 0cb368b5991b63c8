//! The texture nodes as scene files declare them: serde types, their defaults, and the JSON
//! schema.
//!
//! Serialization and the schema are derived (an internally tagged enum: `type = "stripes"`).
//! Deserialization is written by hand (see [`read`](super::read)) so that every error keeps the
//! path and position of the offending value.

use std::borrow::Cow;

use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::{Deserialize, Serialize, Serializer};

use super::color::Color;

/// One texture node. Every node is a function of `<f,h,c>` giving both a colour and a scalar
/// (see the module documentation for the conversions).
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
#[schemars(title = "Texture")]
pub enum TextureDef {
    /// A single colour everywhere.
    Solid(SolidDef),
    /// Parallel slices (the paper's Figure 3), cycling through `colors` along an axis.
    Stripes(StripesDef),
    /// A 3D checkerboard of two colours.
    Checks(ChecksDef),
    /// Concentric cylinders about an axis through the origin (wood), optionally turbulent.
    Rings(RingsDef),
    /// Concentric spheres about the origin.
    Onion(OnionDef),
    /// Stripes perturbed by turbulence, with a smooth periodic colour profile.
    Marble(MarbleDef),
    /// Speckles: fractal noise cut into colours at thresholds.
    Granite(GraniteDef),
    /// Worley / Voronoi cells: distances F1, F2, F2 − F1, or a palette colour per cell with
    /// mortar between (concrete with small stones).
    Cells(CellsDef),
    /// A scalar input mapped through colour stops.
    Ramp(RampDef),
    /// Perlin's improved noise (scalar, about -1..1).
    Noise(NoiseDef),
    /// Fractal sum of noise (scalar, about -1..1).
    Fbm(FractalDef),
    /// Fractal sum of |noise| (scalar, 0..1).
    Turbulence(FractalDef),
    /// A constant scalar.
    Constant(ConstantDef),
    /// One texture coordinate (f, h or c, or a direction), scaled (scalar).
    Coordinate(CoordinateDef),
    /// `a` and `b` mixed by a scalar.
    Mix(MixDef),
    /// A stack of textures composited bottom to top, each with an opacity.
    Layers(LayersDef),
    /// A child texture looked up at scaled, rotated and offset coordinates.
    Transform(TransformDef),
}

/// The name of each node type, as written in `type = "..."`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// `solid`
    Solid,
    /// `stripes`
    Stripes,
    /// `checks`
    Checks,
    /// `rings`
    Rings,
    /// `onion`
    Onion,
    /// `marble`
    Marble,
    /// `granite`
    Granite,
    /// `cells`
    Cells,
    /// `ramp`
    Ramp,
    /// `noise`
    Noise,
    /// `fbm`
    Fbm,
    /// `turbulence`
    Turbulence,
    /// `constant`
    Constant,
    /// `coordinate`
    Coordinate,
    /// `mix`
    Mix,
    /// `layers`
    Layers,
    /// `transform`
    Transform,
}

impl Kind {
    /// Every kind, in documentation order.
    pub const ALL: [Kind; 17] = [
        Kind::Solid,
        Kind::Stripes,
        Kind::Checks,
        Kind::Rings,
        Kind::Onion,
        Kind::Marble,
        Kind::Granite,
        Kind::Cells,
        Kind::Ramp,
        Kind::Noise,
        Kind::Fbm,
        Kind::Turbulence,
        Kind::Constant,
        Kind::Coordinate,
        Kind::Mix,
        Kind::Layers,
        Kind::Transform,
    ];

    /// The name written in `type = "..."`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Kind::Solid => "solid",
            Kind::Stripes => "stripes",
            Kind::Checks => "checks",
            Kind::Rings => "rings",
            Kind::Onion => "onion",
            Kind::Marble => "marble",
            Kind::Granite => "granite",
            Kind::Cells => "cells",
            Kind::Ramp => "ramp",
            Kind::Noise => "noise",
            Kind::Fbm => "fbm",
            Kind::Turbulence => "turbulence",
            Kind::Constant => "constant",
            Kind::Coordinate => "coordinate",
            Kind::Mix => "mix",
            Kind::Layers => "layers",
            Kind::Transform => "transform",
        }
    }

    /// The parameters a node of this kind takes (besides `type`).
    #[must_use]
    pub fn params(self) -> &'static [&'static str] {
        match self {
            Kind::Solid => &["color"],
            Kind::Stripes => &["axis", "direction", "period", "colors", "width"],
            Kind::Checks => &["size", "colors", "width"],
            Kind::Rings => &["axis", "direction", "period", "colors", "width", "amount", "scale", "octaves"],
            Kind::Onion => &["period", "colors", "width"],
            Kind::Marble => &["axis", "direction", "period", "colors", "amount", "scale", "octaves"],
            Kind::Granite => &["scale", "octaves", "colors", "thresholds", "width"],
            Kind::Cells => {
                &["scale", "jitter", "output", "colors", "mortar", "mortar_color", "width", "seed"]
            }
            Kind::Ramp => &["input", "stops"],
            Kind::Noise => &["scale"],
            Kind::Fbm | Kind::Turbulence => &["scale", "octaves", "lacunarity", "gain"],
            Kind::Constant => &["value"],
            Kind::Coordinate => &["axis", "direction", "scale"],
            Kind::Mix => &["a", "b", "by"],
            Kind::Layers => &["stack"],
            Kind::Transform => &["texture", "scale", "rotation", "offset"],
        }
    }
}

impl TextureDef {
    /// This node's kind.
    #[must_use]
    pub fn kind(&self) -> Kind {
        match self {
            TextureDef::Solid(_) => Kind::Solid,
            TextureDef::Stripes(_) => Kind::Stripes,
            TextureDef::Checks(_) => Kind::Checks,
            TextureDef::Rings(_) => Kind::Rings,
            TextureDef::Onion(_) => Kind::Onion,
            TextureDef::Marble(_) => Kind::Marble,
            TextureDef::Granite(_) => Kind::Granite,
            TextureDef::Cells(_) => Kind::Cells,
            TextureDef::Ramp(_) => Kind::Ramp,
            TextureDef::Noise(_) => Kind::Noise,
            TextureDef::Fbm(_) => Kind::Fbm,
            TextureDef::Turbulence(_) => Kind::Turbulence,
            TextureDef::Constant(_) => Kind::Constant,
            TextureDef::Coordinate(_) => Kind::Coordinate,
            TextureDef::Mix(_) => Kind::Mix,
            TextureDef::Layers(_) => Kind::Layers,
            TextureDef::Transform(_) => Kind::Transform,
        }
    }
}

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

/// One of the texture coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// `f` (the first coordinate; x for the identity map).
    F,
    /// `h` (the second; y).
    H,
    /// `c` (the third; z).
    C,
}

impl Axis {
    /// The unit vector of the axis in `<f,h,c>` space.
    #[must_use]
    pub fn unit(self) -> [f64; 3] {
        match self {
            Axis::F => [1.0, 0.0, 0.0],
            Axis::H => [0.0, 1.0, 0.0],
            Axis::C => [0.0, 0.0, 1.0],
        }
    }
}

/// A scale: one number for all three coordinates, or `[sf, sh, sc]`; each finite and > 0.
/// Coordinates are *multiplied* by it before lookup, so a larger scale makes features smaller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scale {
    /// The same factor on every coordinate.
    Uniform(f64),
    /// A factor per coordinate.
    PerAxis([f64; 3]),
}

impl Default for Scale {
    fn default() -> Self {
        Scale::Uniform(1.0)
    }
}

impl Scale {
    /// The three factors.
    #[must_use]
    pub fn factors(self) -> [f64; 3] {
        match self {
            Scale::Uniform(s) => [s; 3],
            Scale::PerAxis(s) => s,
        }
    }
}

impl Serialize for Scale {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Scale::Uniform(v) => s.serialize_f64(*v),
            Scale::PerAxis(v) => v.serialize(s),
        }
    }
}

impl JsonSchema for Scale {
    fn schema_name() -> Cow<'static, str> {
        "Scale".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "description": "A factor > 0, or [sf, sh, sc]: coordinates are multiplied by it (larger = smaller features).",
            "anyOf": [
                { "type": "number", "exclusiveMinimum": 0.0 },
                {
                    "type": "array",
                    "items": { "type": "number", "exclusiveMinimum": 0.0 },
                    "minItems": 3,
                    "maxItems": 3
                }
            ],
            "default": 1.0
        })
    }
}

/// A ramp stop `[t, colour]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    /// Input value at which the colour is reached exactly.
    pub t: f64,
    /// The colour there.
    pub color: Color,
}

impl Serialize for Stop {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        (self.t, self.color).serialize(s)
    }
}

impl JsonSchema for Stop {
    fn schema_name() -> Cow<'static, str> {
        "Stop".into()
    }
    fn json_schema(g: &mut SchemaGenerator) -> Schema {
        let color = g.subschema_for::<Color>();
        json_schema!({
            "description": "[t, colour]: the colour reached at input value t.",
            "type": "array",
            "prefixItems": [ { "type": "number" }, color ],
            "minItems": 2,
            "maxItems": 2
        })
    }
}

/// What a `cells` node outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
pub enum CellsOutput {
    /// Distance to the nearest feature point (scalar).
    #[serde(rename = "f1")]
    F1,
    /// Distance to the second nearest (scalar).
    #[serde(rename = "f2")]
    F2,
    /// `F2 − F1`: 0 on cell borders (scalar).
    #[serde(rename = "f2_minus_f1")]
    F2MinusF1,
    /// A colour per cell, drawn from `colors`, with `mortar` between (colour).
    #[default]
    #[serde(rename = "id")]
    Id,
}

fn black_white() -> Vec<Color> {
    vec![Color::BLACK, Color::WHITE]
}
fn one() -> f64 {
    1.0
}
fn half() -> f64 {
    0.5
}
fn four() -> u32 {
    4
}
fn two() -> f64 {
    2.0
}
fn grey_half() -> Color {
    Color::grey(0.5)
}
fn half_ref() -> TextureRef {
    TextureRef::Constant(0.5)
}
fn one_ref() -> TextureRef {
    TextureRef::Constant(1.0)
}
fn hex(s: &str) -> Color {
    Color::from_hex(s).expect("a valid built-in colour")
}
/// Default `marble` colours.
pub(crate) const MARBLE_COLORS: [&str; 4] = ["#f4f1ec", "#ebe6df", "#b8b0a8", "#3f3b45"];
/// Default `granite` colours.
pub(crate) const GRANITE_COLORS: [&str; 3] = ["#c4bdb6", "#77706c", "#2a2828"];
/// Default `cells` palette.
pub(crate) const STONE_COLORS: [&str; 5] = ["#a8988a", "#8a8580", "#c2b49c", "#9c7a64", "#6e6e74"];
/// Default `cells` mortar colour.
pub(crate) const MORTAR_COLOR: &str = "#958f86";
fn marble_colors() -> Vec<Color> {
    MARBLE_COLORS.map(hex).to_vec()
}
fn granite_colors() -> Vec<Color> {
    GRANITE_COLORS.map(hex).to_vec()
}
fn stone_colors() -> Vec<Color> {
    STONE_COLORS.map(hex).to_vec()
}
fn mortar_grey() -> Color {
    hex(MORTAR_COLOR)
}
fn default_coordinate() -> TextureRef {
    TextureRef::inline(TextureDef::Coordinate(CoordinateDef::default()))
}
fn ramp_default_stops() -> Vec<Stop> {
    vec![Stop { t: 0.0, color: Color::BLACK }, Stop { t: 1.0, color: Color::WHITE }]
}
fn is_default_scale(s: &Scale) -> bool {
    *s == Scale::Uniform(1.0)
}

/// `solid`: one colour.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SolidDef {
    /// The colour. Default `[0.5, 0.5, 0.5]`.
    #[serde(default = "grey_half")]
    pub color: Color,
}

impl Default for SolidDef {
    fn default() -> Self {
        SolidDef { color: grey_half() }
    }
}

/// `stripes`: slab `k` of thickness `period` along the axis (`k·period ≤ t < (k+1)·period`, `t`
/// the coordinate along it) has colour `colors[k mod n]`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StripesDef {
    /// `"f"`, `"h"` or `"c"`: the coordinate the stripes vary along. Default `"f"` (when
    /// `direction` is not given either).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Axis")]
    pub axis: Option<Axis>,
    /// Instead of `axis`, any direction `[f, h, c]` (normalised; not both).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "[f64; 3]")]
    pub direction: Option<[f64; 3]>,
    /// Thickness of one stripe (> 0). Default 1.
    #[serde(default = "one")]
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub period: f64,
    /// The colours, cycling. Default black, white.
    #[serde(default = "black_white")]
    #[schemars(length(min = 1))]
    pub colors: Vec<Color>,
    /// Width of the linear blend across each boundary, centred on it (0..=period). Default 0.
    #[serde(default)]
    #[schemars(range(min = 0.0))]
    pub width: f64,
}

impl Default for StripesDef {
    fn default() -> Self {
        StripesDef { axis: None, direction: None, period: 1.0, colors: black_white(), width: 0.0 }
    }
}

/// `checks`: cube `(i, j, k) = floor(<f,h,c> / size)` is `colors[0]` where `i + j + k` is even,
/// `colors[1]` where odd.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ChecksDef {
    /// Edge of one cube (> 0). Default 1.
    #[serde(default = "one")]
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub size: f64,
    /// Exactly two colours. Default black, white.
    #[serde(default = "black_white")]
    #[schemars(length(min = 2, max = 2))]
    pub colors: Vec<Color>,
    /// Width of the blend across each face (0..=size). Default 0.
    #[serde(default)]
    #[schemars(range(min = 0.0))]
    pub width: f64,
}

impl Default for ChecksDef {
    fn default() -> Self {
        ChecksDef { size: 1.0, colors: black_white(), width: 0.0 }
    }
}

/// `rings`: stripes of the distance `r` from the axis line through the origin, plus
/// `amount · turbulence(scale · p)`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RingsDef {
    /// The axis of the rings. Default `"c"` (when `direction` is not given either).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Axis")]
    pub axis: Option<Axis>,
    /// Instead of `axis`, any direction (normalised; not both).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "[f64; 3]")]
    pub direction: Option<[f64; 3]>,
    /// Ring spacing (> 0). Default 1.
    #[serde(default = "one")]
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub period: f64,
    /// The colours, cycling outwards. Default black, white.
    #[serde(default = "black_white")]
    #[schemars(length(min = 1))]
    pub colors: Vec<Color>,
    /// Blend width across each boundary (0..=period). Default 0.
    #[serde(default)]
    #[schemars(range(min = 0.0))]
    pub width: f64,
    /// Turbulent distortion of the radius, in texture units (≥ 0). Default 0.
    #[serde(default)]
    #[schemars(range(min = 0.0))]
    pub amount: f64,
    /// Scale of the turbulence. Default 1.
    #[serde(default, skip_serializing_if = "is_default_scale")]
    pub scale: Scale,
    /// Octaves of the turbulence (1..=16; lacunarity 2, gain 0.5). Default 4.
    #[serde(default = "four")]
    #[schemars(range(min = 1, max = 16))]
    pub octaves: u32,
}

impl Default for RingsDef {
    fn default() -> Self {
        RingsDef {
            axis: None,
            direction: None,
            period: 1.0,
            colors: black_white(),
            width: 0.0,
            amount: 0.0,
            scale: Scale::default(),
            octaves: 4,
        }
    }
}

/// `onion`: shell `k` (`k·period ≤ |p| < (k+1)·period`) has colour `colors[k mod n]`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OnionDef {
    /// Shell thickness (> 0). Default 1.
    #[serde(default = "one")]
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub period: f64,
    /// The colours, cycling outwards. Default black, white.
    #[serde(default = "black_white")]
    #[schemars(length(min = 1))]
    pub colors: Vec<Color>,
    /// Blend width across each boundary (0..=period). Default 0.
    #[serde(default)]
    #[schemars(range(min = 0.0))]
    pub width: f64,
}

impl Default for OnionDef {
    fn default() -> Self {
        OnionDef { period: 1.0, colors: black_white(), width: 0.0 }
    }
}

/// `marble`: `t = d·p + amount · turbulence(scale · p)`, `v = (1 − cos(2π t / period)) / 2`,
/// colour = `colors` spaced evenly over `v` in 0..1, interpolated linearly.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MarbleDef {
    /// The axis of the underlying stripes. Default `"f"` (when `direction` is not given either).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Axis")]
    pub axis: Option<Axis>,
    /// Instead of `axis`, any direction (normalised; not both).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "[f64; 3]")]
    pub direction: Option<[f64; 3]>,
    /// Distance between veins (> 0). Default 1.
    #[serde(default = "one")]
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub period: f64,
    /// Colours from `v = 0` (between veins) to `v = 1` (vein centre). Default
    /// `["#f4f1ec", "#ebe6df", "#b8b0a8", "#3f3b45"]`.
    #[serde(default = "marble_colors")]
    #[schemars(length(min = 1))]
    pub colors: Vec<Color>,
    /// Turbulent displacement of `t`, in texture units (≥ 0). Default 1.
    #[serde(default = "one")]
    #[schemars(range(min = 0.0))]
    pub amount: f64,
    /// Scale of the turbulence. Default 1.
    #[serde(default, skip_serializing_if = "is_default_scale")]
    pub scale: Scale,
    /// Octaves of the turbulence (1..=16; lacunarity 2, gain 0.5). Default 4.
    #[serde(default = "four")]
    #[schemars(range(min = 1, max = 16))]
    pub octaves: u32,
}

impl Default for MarbleDef {
    fn default() -> Self {
        MarbleDef {
            axis: None,
            direction: None,
            period: 1.0,
            colors: marble_colors(),
            amount: 1.0,
            scale: Scale::default(),
            octaves: 4,
        }
    }
}

/// `granite`: `v = fbm(scale · p)` (lacunarity 2, gain 0.5); colour `colors[i]` where `i` is the
/// number of `thresholds` at or below `v`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GraniteDef {
    /// Scale of the noise. Default 1.
    #[serde(default, skip_serializing_if = "is_default_scale")]
    pub scale: Scale,
    /// Octaves of the fbm (1..=16). Default 4.
    #[serde(default = "four")]
    #[schemars(range(min = 1, max = 16))]
    pub octaves: u32,
    /// The colours, from low noise values to high. Default `["#c4bdb6", "#77706c", "#2a2828"]`.
    #[serde(default = "granite_colors")]
    #[schemars(length(min = 1))]
    pub colors: Vec<Color>,
    /// `colors.len() − 1` increasing values in -1..1 where the colour changes. Default: evenly
    /// spaced in -0.25..0.25 (`-0.25 + 0.5·(i+1)/n`, n = number of colours).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Vec<f64>")]
    pub thresholds: Option<Vec<f64>>,
    /// Width of the blend across each threshold, in noise units (≥ 0). Default 0.
    #[serde(default)]
    #[schemars(range(min = 0.0))]
    pub width: f64,
}

impl Default for GraniteDef {
    fn default() -> Self {
        GraniteDef {
            scale: Scale::default(),
            octaves: 4,
            colors: granite_colors(),
            thresholds: None,
            width: 0.0,
        }
    }
}

/// `cells`: Worley noise of `scale · p` (one jittered feature point per unit cell).
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CellsDef {
    /// Cells per texture unit. Default 1.
    #[serde(default, skip_serializing_if = "is_default_scale")]
    pub scale: Scale,
    /// How far feature points stray from cell centres (0..=1; 0 = a cubic lattice). Default 1.
    #[serde(default = "one")]
    #[schemars(range(min = 0.0, max = 1.0))]
    pub jitter: f64,
    /// `"f1"`, `"f2"`, `"f2_minus_f1"` (scalars, in cell units) or `"id"` (a colour per cell).
    /// Default `"id"`.
    #[serde(default)]
    pub output: CellsOutput,
    /// `id`: the palette each cell's colour is drawn from. Default
    /// `["#a8988a", "#8a8580", "#c2b49c", "#9c7a64", "#6e6e74"]`.
    #[serde(default = "stone_colors")]
    #[schemars(length(min = 1))]
    pub colors: Vec<Color>,
    /// `id`: mortar where `F2 − F1 < mortar` (cell units, ≥ 0). Default 0 (no mortar).
    #[serde(default)]
    #[schemars(range(min = 0.0))]
    pub mortar: f64,
    /// `id`: the mortar colour. Default `"#958f86"`.
    #[serde(default = "mortar_grey")]
    pub mortar_color: Color,
    /// `id`: the stone/mortar blend width in `F2 − F1` (cell units, ≥ 0). Default 0.
    #[serde(default)]
    #[schemars(range(min = 0.0))]
    pub width: f64,
    /// Seed of the feature points and colours (0..=4294967295). Default 0.
    #[serde(default)]
    pub seed: u32,
}

impl Default for CellsDef {
    fn default() -> Self {
        CellsDef {
            scale: Scale::default(),
            jitter: 1.0,
            output: CellsOutput::Id,
            colors: stone_colors(),
            mortar: 0.0,
            mortar_color: mortar_grey(),
            width: 0.0,
            seed: 0,
        }
    }
}

/// `ramp`: the scalar of `input` mapped through `stops`, linearly between stops, clamped to the
/// first and last stop's colours outside.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RampDef {
    /// The scalar input. Default `{ type = "coordinate", axis = "f" }`.
    #[serde(default = "default_coordinate")]
    pub input: TextureRef,
    /// `[[t, colour], ...]` with `t` non-decreasing (at least one). Default
    /// `[[0, [0, 0, 0]], [1, [1, 1, 1]]]`.
    #[serde(default = "ramp_default_stops")]
    #[schemars(length(min = 1))]
    pub stops: Vec<Stop>,
}

impl Default for RampDef {
    fn default() -> Self {
        RampDef { input: default_coordinate(), stops: ramp_default_stops() }
    }
}

/// `noise`: `noise(scale · p)`, Perlin's improved noise.
#[derive(Debug, Clone, PartialEq, Default, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NoiseDef {
    /// Frequency: coordinates are multiplied by it. Default 1.
    #[serde(default, skip_serializing_if = "is_default_scale")]
    pub scale: Scale,
}

/// `fbm` / `turbulence`: `Σ gainⁱ·noise(lacunarityⁱ · scale · p) / Σ gainⁱ` (with `|noise|` for
/// turbulence).
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FractalDef {
    /// Frequency of the first octave. Default 1.
    #[serde(default, skip_serializing_if = "is_default_scale")]
    pub scale: Scale,
    /// Number of octaves, 1..=16. Default 4.
    #[serde(default = "four")]
    #[schemars(range(min = 1, max = 16))]
    pub octaves: u32,
    /// Frequency ratio between octaves (> 0). Default 2.
    #[serde(default = "two")]
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub lacunarity: f64,
    /// Amplitude ratio between octaves (> 0). Default 0.5.
    #[serde(default = "half")]
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub gain: f64,
}

impl Default for FractalDef {
    fn default() -> Self {
        FractalDef { scale: Scale::default(), octaves: 4, lacunarity: 2.0, gain: 0.5 }
    }
}

/// `constant`: the same scalar everywhere.
#[derive(Debug, Clone, PartialEq, Default, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ConstantDef {
    /// The value. Default 0.
    #[serde(default)]
    pub value: f64,
}

/// `coordinate`: `d · (scale ⊙ p)`, e.g. `h` itself for `axis = "h"`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CoordinateDef {
    /// `"f"`, `"h"` or `"c"`. Default `"f"` (when `direction` is not given either).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Axis")]
    pub axis: Option<Axis>,
    /// Instead of `axis`, any direction (normalised; not both).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "[f64; 3]")]
    pub direction: Option<[f64; 3]>,
    /// Factor on the coordinates. Default 1.
    #[serde(default, skip_serializing_if = "is_default_scale")]
    pub scale: Scale,
}

/// `mix`: `a·(1 − w) + b·w` with `w = clamp(by, 0, 1)`, for colours and scalars alike.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MixDef {
    /// The texture where `by` is 0. Required.
    pub a: TextureRef,
    /// The texture where `by` is 1. Required.
    pub b: TextureRef,
    /// The weight of `b`: a texture's scalar or a number. Default 0.5.
    #[serde(default = "half_ref")]
    pub by: TextureRef,
}

/// `layers`: start from black (scalar 0); each layer, bottom first, is composited over the
/// result with its opacity: `c ← c·(1 − o) + layer·o`, `o = clamp(opacity, 0, 1)`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LayersDef {
    /// The layers, bottom first (at least one). Required.
    #[schemars(length(min = 1))]
    pub stack: Vec<Layer>,
}

/// One layer of a `layers` node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// The layer's texture. Required.
    pub texture: TextureRef,
    /// Its opacity: a texture's scalar or a number. Default 1.
    #[serde(default = "one_ref")]
    pub opacity: TextureRef,
}

/// `transform`: `texture` looked up at `p' = R·(S·p) + offset`, where `S = scale` and
/// `R = Rz·Ry·Rx` (degrees about f, then h, then c). Scale 2 makes the child's features half as
/// large (a stripe of period 1 repeats every 0.5).
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TransformDef {
    /// The transformed texture. Required.
    pub texture: TextureRef,
    /// Factor on the coordinates (larger = smaller features). Default 1.
    #[serde(default, skip_serializing_if = "is_default_scale")]
    pub scale: Scale,
    /// Degrees about f, then h, then c. Default `[0, 0, 0]`.
    #[serde(default)]
    pub rotation: [f64; 3],
    /// Added after scaling and rotating. Default `[0, 0, 0]`.
    #[serde(default)]
    pub offset: [f64; 3],
}
