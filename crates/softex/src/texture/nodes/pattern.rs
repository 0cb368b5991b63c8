//! Simple patterns: `solid`, `checks`, `constant`, `coordinate` and `ramp`.

use std::borrow::Cow;
use std::fmt;

use crate::math::floor;
use glam::DVec3;
use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use super::{
    black_white, color, colors, direction, filter, finite, grey, invalid, is_default_scale, join, luminance,
    one, positive, same, scale, width, Axis, Bag, Color, Compiler, Eval, Footprint, Lerp, NodeDef, Scale,
    TextureDef, TextureError, TextureId, TextureLibrary, TextureRef,
};
use crate::de::Finite;

// ---- solid ------------------------------------------------------------------------------------

/// `solid`: one colour.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SolidDef {
    /// The colour. Default `[0.5, 0.5, 0.5]`.
    #[serde(default = "grey_half")]
    pub color: Color,
}

fn grey_half() -> Color {
    Color::grey(0.5)
}

impl Default for SolidDef {
    fn default() -> Self {
        SolidDef { color: grey_half() }
    }
}

impl NodeDef for SolidDef {
    const PARAMS: &'static [&'static str] = &["color"];
    type Node = Solid;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        let d = SolidDef::default();
        Ok(SolidDef { color: b.color.unwrap_or(d.color) })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Solid, TextureError> {
        Ok(Solid(color(&self.color, &join(path, "color"))?))
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(SolidDef { color: l.color(self.color, y.color) })
    }
}

/// Compiled `solid`: the colour.
#[derive(Debug, Clone)]
pub(crate) struct Solid(DVec3);

impl Eval for Solid {
    #[inline]
    fn color(&self, _: &TextureLibrary, _: DVec3) -> DVec3 {
        self.0
    }
    #[inline]
    fn scalar(&self, _: &TextureLibrary, _: DVec3) -> f64 {
        luminance(self.0)
    }
    #[inline]
    fn gradient(&self, _: &TextureLibrary, _: DVec3) -> (f64, DVec3) {
        (luminance(self.0), DVec3::ZERO)
    }
    // Constant: exact at any footprint.
    #[inline]
    fn color_filtered(&self, _: &TextureLibrary, _: DVec3, _: &Footprint) -> DVec3 {
        self.0
    }
    #[inline]
    fn scalar_filtered(&self, _: &TextureLibrary, _: DVec3, _: &Footprint) -> f64 {
        luminance(self.0)
    }
    #[inline]
    fn gradient_filtered(&self, lib: &TextureLibrary, p: DVec3, _: &Footprint) -> (f64, DVec3) {
        self.gradient(lib, p)
    }
}

// ---- checks -----------------------------------------------------------------------------------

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

impl NodeDef for ChecksDef {
    const PARAMS: &'static [&'static str] = &["size", "colors", "width"];
    type Node = Checks;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        let d = ChecksDef::default();
        Ok(ChecksDef {
            size: b.size.map_or(d.size, |v| v.0),
            colors: b.colors.unwrap_or(d.colors),
            width: b.width.map_or(d.width, |v| v.0),
        })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Checks, TextureError> {
        let c = colors(&self.colors, &join(path, "colors"), 2)?;
        if c.len() != 2 {
            return Err(invalid(
                &join(path, "colors"),
                format!("`checks` takes exactly two colours, found {}", c.len()),
            ));
        }
        Ok(Checks {
            size: positive(self.size, &join(path, "size"))?,
            colors: [c[0], c[1]],
            width: width(self.width, self.size, "size", &join(path, "width"))?,
        })
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(ChecksDef {
            size: l.num(self.size, y.size),
            colors: l.colors(&self.colors, &y.colors)?,
            width: l.num(self.width, y.width),
        })
    }
}

/// Compiled `checks`.
#[derive(Debug, Clone)]
pub(crate) struct Checks {
    size: f64,
    colors: [DVec3; 2],
    width: f64,
}

impl Eval for Checks {
    #[inline]
    fn color(&self, _: &TextureLibrary, p: DVec3) -> DVec3 {
        let (size, width) = (self.size, self.width);
        let s = square(p.x, size, width) * square(p.y, size, width) * square(p.z, size, width);
        self.colors[0].lerp(self.colors[1], 0.5 - 0.5 * s)
    }
    #[inline]
    fn scalar(&self, lib: &TextureLibrary, p: DVec3) -> f64 {
        luminance(self.color(lib, p))
    }
    /// Each axis's square wave box-filtered over the footprint's extent along that axis (and
    /// the blend `width`), multiplied: exact for a box aligned with the axes.
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        if fp.is_zero() {
            return self.color(lib, p);
        }
        let (size, width) = (self.size, self.width);
        let axis = |x: f64, e: DVec3| {
            let extent = fp.extent_along(e);
            if extent.0 > 0.0 && extent.0.is_finite() && !filter::inside_cell(x, size, extent, width) {
                filter::pixel_average(x, extent, width, |x, w| filter::square_box(x, size, w))
            } else {
                square(x, size, width)
            }
        };
        let s = axis(p.x, DVec3::X) * axis(p.y, DVec3::Y) * axis(p.z, DVec3::Z);
        self.colors[0].lerp(self.colors[1], 0.5 - 0.5 * s)
    }
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        luminance(self.color_filtered(lib, p, fp))
    }
}

/// The square wave `(−1)^floor(x / size)`, ramping linearly through 0 across `width` centred
/// on each step.
fn square(x: f64, size: f64, width: f64) -> f64 {
    let u = x / size;
    let k = floor(u);
    let sign = if (k as i64).rem_euclid(2) == 0 { 1.0 } else { -1.0 };
    if width > 0.0 {
        let r = (u - k) * size;
        let e = r.min(size - r);
        sign * (2.0 * e / width).min(1.0)
    } else {
        sign
    }
}

// ---- constant ---------------------------------------------------------------------------------

/// `constant`: the same scalar everywhere.
#[derive(Debug, Clone, PartialEq, Default, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ConstantDef {
    /// The value. Default 0.
    #[serde(default)]
    pub value: f64,
}

impl NodeDef for ConstantDef {
    const PARAMS: &'static [&'static str] = &["value"];
    type Node = Constant;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        Ok(ConstantDef { value: b.value.map_or(0.0, |v| v.0) })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Constant, TextureError> {
        Ok(Constant(finite(self.value, &join(path, "value"))?))
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(ConstantDef { value: l.num(self.value, y.value) })
    }
}

/// Compiled `constant` (also what a number in a texture slot compiles to).
#[derive(Debug, Clone)]
pub(crate) struct Constant(pub(crate) f64);

impl Eval for Constant {
    #[inline]
    fn color(&self, _: &TextureLibrary, _: DVec3) -> DVec3 {
        grey(self.0)
    }
    #[inline]
    fn scalar(&self, _: &TextureLibrary, _: DVec3) -> f64 {
        self.0
    }
    #[inline]
    fn gradient(&self, _: &TextureLibrary, _: DVec3) -> (f64, DVec3) {
        (self.0, DVec3::ZERO)
    }
    #[inline]
    fn color_filtered(&self, _: &TextureLibrary, _: DVec3, _: &Footprint) -> DVec3 {
        grey(self.0)
    }
    #[inline]
    fn scalar_filtered(&self, _: &TextureLibrary, _: DVec3, _: &Footprint) -> f64 {
        self.0
    }
    #[inline]
    fn gradient_filtered(&self, _: &TextureLibrary, _: DVec3, _: &Footprint) -> (f64, DVec3) {
        (self.0, DVec3::ZERO)
    }
}

// ---- coordinate -------------------------------------------------------------------------------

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

impl NodeDef for CoordinateDef {
    const PARAMS: &'static [&'static str] = &["axis", "direction", "scale"];
    type Node = Coordinate;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        Ok(CoordinateDef {
            axis: b.axis,
            direction: b.direction.map(|d| d.0),
            scale: b.scale.unwrap_or_default(),
        })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Coordinate, TextureError> {
        let dir = direction(self.axis, self.direction, Axis::F, path)?;
        Ok(Coordinate(dir * scale(self.scale, &join(path, "scale"))?))
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(CoordinateDef {
            axis: same(self.axis, y.axis)?,
            direction: l.opt3(self.direction, y.direction)?,
            scale: l.scale(self.scale, y.scale),
        })
    }
}

/// Compiled `coordinate`: `w · p` with `w = direction ⊙ scale`.
#[derive(Debug, Clone)]
pub(crate) struct Coordinate(DVec3);

impl Eval for Coordinate {
    #[inline]
    fn color(&self, lib: &TextureLibrary, p: DVec3) -> DVec3 {
        grey(self.scalar(lib, p))
    }
    #[inline]
    fn scalar(&self, _: &TextureLibrary, p: DVec3) -> f64 {
        self.0.dot(p)
    }
    #[inline]
    fn gradient(&self, _: &TextureLibrary, p: DVec3) -> (f64, DVec3) {
        (self.0.dot(p), self.0)
    }
    // Linear: its average over a symmetric footprint is its value. The grey colour clamps it;
    // the clamp's corner is left unfiltered.
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, _: &Footprint) -> DVec3 {
        self.color(lib, p)
    }
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, _: &Footprint) -> f64 {
        self.scalar(lib, p)
    }
    #[inline]
    fn gradient_filtered(&self, lib: &TextureLibrary, p: DVec3, _: &Footprint) -> (f64, DVec3) {
        self.gradient(lib, p)
    }
}

// ---- ramp -------------------------------------------------------------------------------------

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

fn default_coordinate() -> TextureRef {
    TextureRef::inline(TextureDef::Coordinate(CoordinateDef::default()))
}
fn ramp_default_stops() -> Vec<Stop> {
    vec![Stop { t: 0.0, color: Color::BLACK }, Stop { t: 1.0, color: Color::WHITE }]
}

impl Default for RampDef {
    fn default() -> Self {
        RampDef { input: default_coordinate(), stops: ramp_default_stops() }
    }
}

impl NodeDef for RampDef {
    const PARAMS: &'static [&'static str] = &["input", "stops"];
    type Node = Ramp;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        let d = RampDef::default();
        Ok(RampDef { input: b.input.unwrap_or(d.input), stops: b.stops.unwrap_or(d.stops) })
    }
    fn compile(&self, c: &mut Compiler, path: &str) -> Result<Ramp, TextureError> {
        let sp = join(path, "stops");
        if self.stops.is_empty() {
            return Err(invalid(&sp, "a ramp needs at least one stop [t, colour]"));
        }
        let mut stops = Vec::with_capacity(self.stops.len());
        for (i, s) in self.stops.iter().enumerate() {
            let ip = format!("{sp}[{i}]");
            finite(s.t, &ip)?;
            if i > 0 && s.t < self.stops[i - 1].t {
                return Err(invalid(
                    &ip,
                    format!("stops must be in order of t: {} follows {}", s.t, self.stops[i - 1].t),
                ));
            }
            stops.push((s.t, color(&s.color, &ip)?));
        }
        let input = c.reference(&self.input, &join(path, "input"))?;
        Ok(Ramp { input, stops: stops.into() })
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(RampDef {
            input: l.child(&self.input, &y.input)?,
            stops: (self.stops.len() == y.stops.len()).then(|| {
                self.stops
                    .iter()
                    .zip(&y.stops)
                    .map(|(p, q)| Stop { t: l.num(p.t, q.t), color: l.color(p.color, q.color) })
                    .collect()
            })?,
        })
    }
    fn each_child<F>(&mut self, mut f: F) -> Result<(), TextureError>
    where
        F: FnMut(&mut TextureRef, &str) -> Result<(), TextureError>,
    {
        f(&mut self.input, "input")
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

impl<'de> Deserialize<'de> for Stop {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Stop;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a ramp stop [t, colour]")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Stop, A::Error> {
                let t: Finite = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(0, &self))?;
                let color: Color = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(1, &self))?;
                if seq.next_element::<de::IgnoredAny>()?.is_some() {
                    return Err(de::Error::custom("a ramp stop is [t, colour]: two elements"));
                }
                Ok(Stop { t: t.0, color })
            }
        }
        d.deserialize_seq(V)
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

/// Compiled `ramp`: the input's id and the stops `(t, colour)`.
#[derive(Debug, Clone)]
pub(crate) struct Ramp {
    input: TextureId,
    stops: Box<[(f64, DVec3)]>,
}

impl Eval for Ramp {
    #[inline]
    fn color(&self, lib: &TextureLibrary, p: DVec3) -> DVec3 {
        ramp(&self.stops, lib.scalar(self.input, p))
    }
    #[inline]
    fn scalar(&self, lib: &TextureLibrary, p: DVec3) -> f64 {
        luminance(self.color(lib, p))
    }
    #[inline]
    fn gradient(&self, lib: &TextureLibrary, p: DVec3) -> (f64, DVec3) {
        let (s, g) = lib.scalar_gradient(self.input, p);
        (luminance(ramp(&self.stops, s)), ramp_luminance_slope(&self.stops, s) * g)
    }
    #[inline]
    fn filters_exactly(&self, _: &TextureLibrary, exact: &[bool]) -> bool {
        exact[self.input.index()]
    }
    /// The ramp averaged over the box of the filtered input's spread across the footprint
    /// (its gradient's extent, plus what its faded detail would have added).
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        if fp.is_zero() {
            return self.color(lib, p);
        }
        let (s, g) = lib.scalar_gradient_filtered(self.input, p, fp);
        self.filtered_at(s, g, fp)
    }
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        luminance(self.color_filtered(lib, p, fp))
    }
    #[inline]
    fn gradient_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> (f64, DVec3) {
        if fp.is_zero() {
            return self.gradient(lib, p);
        }
        // The input's filtered value and gradient once, for the colour and the slope alike.
        let (s, g) = lib.scalar_gradient_filtered(self.input, p, fp);
        (luminance(self.filtered_at(s, g, fp)), ramp_luminance_slope(&self.stops, s) * g)
    }
}

impl Ramp {
    /// The ramp averaged over the box of the input's spread across `fp`, for the input's
    /// filtered value `s` and gradient `g`.
    #[inline]
    fn filtered_at(&self, s: f64, g: DVec3, fp: &Footprint) -> DVec3 {
        let w = fp.width_along(g);
        // Below that width the difference of the ramp's integral loses to rounding.
        if w > 1e-7 * (1.0 + s.abs()) && w.is_finite() {
            filter::ramp_box(&self.stops, s, w)
        } else {
            ramp(&self.stops, s)
        }
    }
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
