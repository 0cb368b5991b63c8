//! Bands of one coordinate: `stripes` (slabs), `rings` (cylinders) and `onion` (spheres), all
//! compiled to [`Bands`].

use crate::math::floor;
use glam::DVec3;
use schemars::JsonSchema;
use serde::de;
use serde::Serialize;

use super::fractal::Warp;
use super::{
    black_white, colors, direction, filter, four, is_default_scale, join, luminance, one, positive, same,
    width, Axis, Bag, Color, Compiler, Eval, Footprint, Lerp, NodeDef, Scale, TextureError, TextureLibrary,
};

// ---- stripes ----------------------------------------------------------------------------------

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

impl NodeDef for StripesDef {
    const PARAMS: &'static [&'static str] = &["axis", "direction", "period", "colors", "width"];
    type Node = Bands;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        let d = StripesDef::default();
        Ok(StripesDef {
            axis: b.axis,
            direction: b.direction.map(|d| d.0),
            period: b.period.map_or(d.period, |v| v.0),
            colors: b.colors.unwrap_or(d.colors),
            width: b.width.map_or(d.width, |v| v.0),
        })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Bands, TextureError> {
        Ok(Bands {
            shape: BandShape::Slab(direction(self.axis, self.direction, Axis::F, path)?),
            period: positive(self.period, &join(path, "period"))?,
            colors: colors(&self.colors, &join(path, "colors"), 1)?,
            width: width(self.width, self.period, "period", &join(path, "width"))?,
            warp: Warp::none(),
        })
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(StripesDef {
            axis: same(self.axis, y.axis)?,
            direction: l.opt3(self.direction, y.direction)?,
            period: l.num(self.period, y.period),
            colors: l.colors(&self.colors, &y.colors)?,
            width: l.num(self.width, y.width),
        })
    }
}

// ---- rings ------------------------------------------------------------------------------------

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

impl NodeDef for RingsDef {
    const PARAMS: &'static [&'static str] =
        &["axis", "direction", "period", "colors", "width", "amount", "scale", "octaves"];
    type Node = Bands;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        let d = RingsDef::default();
        Ok(RingsDef {
            axis: b.axis,
            direction: b.direction.map(|d| d.0),
            period: b.period.map_or(d.period, |v| v.0),
            colors: b.colors.unwrap_or(d.colors),
            width: b.width.map_or(d.width, |v| v.0),
            amount: b.amount.map_or(d.amount, |v| v.0),
            scale: b.scale.unwrap_or(d.scale),
            octaves: b.octaves.map_or(d.octaves, |o| o.0),
        })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Bands, TextureError> {
        Ok(Bands {
            shape: BandShape::Cylinder(direction(self.axis, self.direction, Axis::C, path)?),
            period: positive(self.period, &join(path, "period"))?,
            colors: colors(&self.colors, &join(path, "colors"), 1)?,
            width: width(self.width, self.period, "period", &join(path, "width"))?,
            warp: Warp::new(self.amount, self.scale, self.octaves, path)?,
        })
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(RingsDef {
            axis: same(self.axis, y.axis)?,
            direction: l.opt3(self.direction, y.direction)?,
            period: l.num(self.period, y.period),
            colors: l.colors(&self.colors, &y.colors)?,
            width: l.num(self.width, y.width),
            amount: l.num(self.amount, y.amount),
            scale: l.scale(self.scale, y.scale),
            octaves: same(self.octaves, y.octaves)?,
        })
    }
}

// ---- onion ------------------------------------------------------------------------------------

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

impl NodeDef for OnionDef {
    const PARAMS: &'static [&'static str] = &["period", "colors", "width"];
    type Node = Bands;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        let d = OnionDef::default();
        Ok(OnionDef {
            period: b.period.map_or(d.period, |v| v.0),
            colors: b.colors.unwrap_or(d.colors),
            width: b.width.map_or(d.width, |v| v.0),
        })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Bands, TextureError> {
        Ok(Bands {
            shape: BandShape::Sphere,
            period: positive(self.period, &join(path, "period"))?,
            colors: colors(&self.colors, &join(path, "colors"), 1)?,
            width: width(self.width, self.period, "period", &join(path, "width"))?,
            warp: Warp::none(),
        })
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(OnionDef {
            period: l.num(self.period, y.period),
            colors: l.colors(&self.colors, &y.colors)?,
            width: l.num(self.width, y.width),
        })
    }
}

// ---- the compiled bands -----------------------------------------------------------------------

/// Compiled `stripes`, `rings` or `onion`: a coordinate cut into bands of colour.
#[derive(Debug, Clone)]
pub(crate) struct Bands {
    shape: BandShape,
    period: f64,
    colors: Box<[DVec3]>,
    width: f64,
    warp: Warp,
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

impl Eval for Bands {
    #[inline]
    fn color(&self, _: &TextureLibrary, p: DVec3) -> DVec3 {
        let t = match self.shape {
            BandShape::Slab(d) => d.dot(p),
            BandShape::Cylinder(d) => (p - p.dot(d) * d).length(),
            BandShape::Sphere => p.length(),
        } + self.warp.at(p);
        bands(t, self.period, &self.colors, self.width)
    }
    #[inline]
    fn scalar(&self, lib: &TextureLibrary, p: DVec3) -> f64 {
        luminance(self.color(lib, p))
    }
    /// The bands box-filtered along their coordinate `t`: the box is the footprint's extent
    /// along `∇t` (the shape's, plus the filtered warp's), combined with the blend `width`.
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        if fp.is_zero() {
            return self.color(lib, p);
        }
        let (t, g) = match self.shape {
            BandShape::Slab(d) => (d.dot(p), d),
            BandShape::Cylinder(d) => {
                let q = p - p.dot(d) * d;
                (q.length(), q.normalize_or_zero())
            }
            BandShape::Sphere => (p.length(), p.normalize_or_zero()),
        };
        let (wt, wg) = self.warp.filtered(p, fp);
        let (t, extent) = (t + wt, fp.extent_along(g + wg));
        if extent.0 > 0.0
            && extent.0.is_finite()
            && self.colors.len() > 1
            && !filter::inside_cell(t, self.period, extent, self.width)
        {
            let bands = filter::BandsBox::new(self.period, &self.colors);
            filter::pixel_average(t, extent, self.width, |t, w| bands.at(t, w))
        } else {
            // A point footprint, or one inside a single band: the band's own colour.
            bands(t, self.period, &self.colors, self.width)
        }
    }
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        luminance(self.color_filtered(lib, p, fp))
    }
}

/// Colour of band coordinate `t`: band `k = floor(t / period)` has `colors[k mod n]`; within
/// `width / 2` of a boundary the two bands' colours blend linearly (half and half on it).
fn bands(t: f64, period: f64, colors: &[DVec3], width: f64) -> DVec3 {
    let u = t / period;
    let k = floor(u);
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
