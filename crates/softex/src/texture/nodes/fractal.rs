//! Perlin noise and what is built from it: `noise`, `fbm`, `turbulence`, `marble`, `granite`,
//! and the turbulent [`Warp`] of `rings` and `marble`.

use crate::math::floor;
use glam::DVec3;
use schemars::JsonSchema;
use serde::de;
use serde::Serialize;

use super::{
    colors, direction, filter, finite, four, grey, hex, invalid, is_default_scale, join, luminance, noise,
    non_negative, octaves, one, positive, same, scale, Axis, Bag, Color, Compiler, Eval, Footprint, Lerp,
    NodeDef, Octaves, Scale, TextureError, TextureLibrary,
};

// ---- noise ------------------------------------------------------------------------------------

/// `noise`: `noise(scale · p)`, Perlin's improved noise.
#[derive(Debug, Clone, PartialEq, Default, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NoiseDef {
    /// Frequency: coordinates are multiplied by it. Default 1.
    #[serde(default, skip_serializing_if = "is_default_scale")]
    pub scale: Scale,
}

impl NodeDef for NoiseDef {
    const PARAMS: &'static [&'static str] = &["scale"];
    type Node = Noise;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        Ok(NoiseDef { scale: b.scale.unwrap_or_default() })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Noise, TextureError> {
        Ok(Noise { scale: scale(self.scale, &join(path, "scale"))? })
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(NoiseDef { scale: l.scale(self.scale, y.scale) })
    }
}

/// Compiled `noise`.
#[derive(Debug, Clone)]
pub(crate) struct Noise {
    scale: DVec3,
}

impl Eval for Noise {
    #[inline]
    fn color(&self, lib: &TextureLibrary, p: DVec3) -> DVec3 {
        grey(self.scalar(lib, p))
    }
    #[inline]
    fn scalar(&self, _: &TextureLibrary, p: DVec3) -> f64 {
        noise::noise(self.scale * p)
    }
    #[inline]
    fn gradient(&self, _: &TextureLibrary, p: DVec3) -> (f64, DVec3) {
        let (v, g) = noise::noise_gradient(self.scale * p);
        (v, self.scale * g)
    }
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        grey(self.scalar_filtered(lib, p, fp))
    }
    /// Faded to its mean 0 as the footprint averages it out ([`filter::octave_weight`]).
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        let w = filter::octave_weight(fp.sides(self.scale));
        if w == 1.0 {
            self.scalar(lib, p)
        } else if w == 0.0 {
            0.0
        } else {
            w * self.scalar(lib, p)
        }
    }
    /// The gradient at its own, sooner fade ([`filter::octave_gradient_weight`]).
    #[inline]
    fn gradient_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> (f64, DVec3) {
        let sides = fp.sides(self.scale);
        let w = filter::octave_weight(sides);
        if w == 1.0 {
            return self.gradient(lib, p);
        }
        if w == 0.0 {
            return (0.0, DVec3::ZERO);
        }
        let (v, g) = self.gradient(lib, p);
        (w * v, filter::octave_gradient_weight(sides) * g)
    }
}

// ---- fbm, turbulence --------------------------------------------------------------------------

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

fn two() -> f64 {
    2.0
}
fn half() -> f64 {
    0.5
}

impl Default for FractalDef {
    fn default() -> Self {
        FractalDef { scale: Scale::default(), octaves: 4, lacunarity: 2.0, gain: 0.5 }
    }
}

impl NodeDef for FractalDef {
    const PARAMS: &'static [&'static str] = &["scale", "octaves", "lacunarity", "gain"];
    type Node = Fbm;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        let d = FractalDef::default();
        Ok(FractalDef {
            scale: b.scale.unwrap_or(d.scale),
            octaves: b.octaves.map_or(d.octaves, |o| o.0),
            lacunarity: b.lacunarity.map_or(d.lacunarity, |v| v.0),
            gain: b.gain.map_or(d.gain, |v| v.0),
        })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Fbm, TextureError> {
        let octaves = Octaves {
            octaves: octaves(self.octaves, &join(path, "octaves"))?,
            lacunarity: positive(self.lacunarity, &join(path, "lacunarity"))?,
            gain: positive(self.gain, &join(path, "gain"))?,
        };
        // The top octave's weight and frequency stay in the numeric range too (docs/limits.md):
        // beyond it the octave sum overflows and every colour is NaN.
        let top = (octaves.octaves - 1) as i32;
        for (field, v) in [("gain", octaves.gain), ("lacunarity", octaves.lacunarity)] {
            if !v.powi(top).is_finite() || v.powi(top) > crate::de::MAX_MAGNITUDE {
                return Err(invalid(
                    &join(path, field),
                    format!(
                        "{field}^(octaves − 1) = {v:e}^{top} is outside softex's numeric range \
                         (at most 1e30; see docs/limits.md): use a smaller {field} or fewer octaves"
                    ),
                ));
            }
        }
        Ok(Fbm { scale: scale(self.scale, &join(path, "scale"))?, octaves })
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(FractalDef {
            scale: l.scale(self.scale, y.scale),
            octaves: same(self.octaves, y.octaves)?,
            lacunarity: l.num(self.lacunarity, y.lacunarity),
            gain: l.num(self.gain, y.gain),
        })
    }
}

/// Compiled `fbm`.
#[derive(Debug, Clone)]
pub(crate) struct Fbm {
    scale: DVec3,
    octaves: Octaves,
}

impl Eval for Fbm {
    #[inline]
    fn color(&self, lib: &TextureLibrary, p: DVec3) -> DVec3 {
        grey(self.scalar(lib, p))
    }
    #[inline]
    fn scalar(&self, _: &TextureLibrary, p: DVec3) -> f64 {
        noise::fbm(self.scale * p, self.octaves)
    }
    #[inline]
    fn gradient(&self, _: &TextureLibrary, p: DVec3) -> (f64, DVec3) {
        let (v, g) = noise::fractal_gradient(self.scale * p, self.octaves, false);
        (v, self.scale * g)
    }
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        grey(self.scalar_filtered(lib, p, fp))
    }
    /// Octaves faded to their mean as the footprint averages them out ([`filter::fractal`]).
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        if fp.is_zero() {
            return self.scalar(lib, p);
        }
        filter::fractal(self.scale * p, self.octaves, false, fp.sides(self.scale)).0
    }
    #[inline]
    fn gradient_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> (f64, DVec3) {
        if fp.is_zero() {
            return self.gradient(lib, p);
        }
        let (v, g, _) = filter::fractal(self.scale * p, self.octaves, false, fp.sides(self.scale));
        (v, self.scale * g)
    }
}

/// Compiled `turbulence`: the parameters of `fbm`, summing `|noise|`.
#[derive(Debug, Clone)]
pub(crate) struct Turbulence(Fbm);

impl From<Fbm> for Turbulence {
    fn from(f: Fbm) -> Self {
        Turbulence(f)
    }
}

impl Eval for Turbulence {
    #[inline]
    fn color(&self, lib: &TextureLibrary, p: DVec3) -> DVec3 {
        grey(self.scalar(lib, p))
    }
    #[inline]
    fn scalar(&self, _: &TextureLibrary, p: DVec3) -> f64 {
        noise::turbulence(self.0.scale * p, self.0.octaves)
    }
    #[inline]
    fn gradient(&self, _: &TextureLibrary, p: DVec3) -> (f64, DVec3) {
        let (v, g) = noise::fractal_gradient(self.0.scale * p, self.0.octaves, true);
        (v, self.0.scale * g)
    }
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        grey(self.scalar_filtered(lib, p, fp))
    }
    /// Octaves faded to the mean of `|noise|` as the footprint averages them out ([`filter::fractal`]).
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        if fp.is_zero() {
            return self.scalar(lib, p);
        }
        filter::fractal(self.0.scale * p, self.0.octaves, true, fp.sides(self.0.scale)).0
    }
    #[inline]
    fn gradient_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> (f64, DVec3) {
        if fp.is_zero() {
            return self.gradient(lib, p);
        }
        let (v, g, _) = filter::fractal(self.0.scale * p, self.0.octaves, true, fp.sides(self.0.scale));
        (v, self.0.scale * g)
    }
}

// ---- the warp of rings and marble -------------------------------------------------------------

/// The warp of `rings` and `marble`: `amount · turbulence(scale ⊙ p)`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Warp {
    amount: f64,
    scale: DVec3,
    octaves: Octaves,
}

impl Warp {
    /// No warp.
    pub(super) fn none() -> Warp {
        Warp { amount: 0.0, scale: DVec3::ONE, octaves: Octaves::default() }
    }

    /// The checked warp of a node's `amount`, `scale` and `octaves` (lacunarity 2, gain 0.5).
    pub(super) fn new(amount: f64, s: Scale, o: u32, path: &str) -> Result<Warp, TextureError> {
        Ok(Warp {
            amount: non_negative(amount, &join(path, "amount"))?,
            scale: scale(s, &join(path, "scale"))?,
            octaves: Octaves { octaves: octaves(o, &join(path, "octaves"))?, ..Octaves::default() },
        })
    }

    #[inline]
    pub(super) fn at(&self, p: DVec3) -> f64 {
        if self.amount == 0.0 {
            0.0
        } else {
            self.amount * noise::turbulence(self.scale * p, self.octaves)
        }
    }

    /// The displacement seen through the footprint `fp` (octaves faded as the footprint
    /// averages them out) and its gradient.
    #[inline]
    pub(super) fn filtered(&self, p: DVec3, fp: &Footprint) -> (f64, DVec3) {
        if self.amount == 0.0 {
            return (0.0, DVec3::ZERO);
        }
        let (v, g, _) = filter::fractal(self.scale * p, self.octaves, true, fp.sides(self.scale));
        (self.amount * v, self.amount * self.scale * g)
    }
}

// ---- marble -----------------------------------------------------------------------------------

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

/// Default `marble` colours.
const MARBLE_COLORS: [&str; 4] = ["#f4f1ec", "#ebe6df", "#b8b0a8", "#3f3b45"];
fn marble_colors() -> Vec<Color> {
    MARBLE_COLORS.map(hex).to_vec()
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

impl NodeDef for MarbleDef {
    const PARAMS: &'static [&'static str] =
        &["axis", "direction", "period", "colors", "amount", "scale", "octaves"];
    type Node = Marble;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        let d = MarbleDef::default();
        Ok(MarbleDef {
            axis: b.axis,
            direction: b.direction.map(|d| d.0),
            period: b.period.map_or(d.period, |v| v.0),
            colors: b.colors.unwrap_or(d.colors),
            amount: b.amount.map_or(d.amount, |v| v.0),
            scale: b.scale.unwrap_or(d.scale),
            octaves: b.octaves.map_or(d.octaves, |o| o.0),
        })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Marble, TextureError> {
        Ok(Marble {
            dir: direction(self.axis, self.direction, Axis::F, path)?,
            period: positive(self.period, &join(path, "period"))?,
            colors: with_profile_mean(colors(&self.colors, &join(path, "colors"), 1)?),
            warp: Warp::new(self.amount, self.scale, self.octaves, path)?,
        })
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(MarbleDef {
            axis: same(self.axis, y.axis)?,
            direction: l.opt3(self.direction, y.direction)?,
            period: l.num(self.period, y.period),
            colors: l.colors(&self.colors, &y.colors)?,
            amount: l.num(self.amount, y.amount),
            scale: l.scale(self.scale, y.scale),
            octaves: same(self.octaves, y.octaves)?,
        })
    }
}

/// Compiled `marble`.
#[derive(Debug, Clone)]
pub(crate) struct Marble {
    dir: DVec3,
    period: f64,
    colors: Box<[DVec3]>,
    warp: Warp,
}

impl Eval for Marble {
    #[inline]
    fn color(&self, _: &TextureLibrary, p: DVec3) -> DVec3 {
        let t = self.dir.dot(p) + self.warp.at(p);
        let v = 0.5 - 0.5 * (std::f64::consts::TAU * t / self.period).cos();
        palette(self.palette(), v)
    }
    #[inline]
    fn scalar(&self, lib: &TextureLibrary, p: DVec3) -> f64 {
        luminance(self.color(lib, p))
    }
    /// The cosine profile box-filtered along `t` (a factor `sinc(w / period)` on its wave), and
    /// the palette of the filtered profile blended towards the palette's mean over the wave by
    /// as much as the wave is attenuated.
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        if fp.is_zero() {
            return self.color(lib, p);
        }
        let (wt, wg) = self.warp.filtered(p, fp);
        let t = self.dir.dot(p) + wt;
        // The pixel's trapezoid attenuates the wave by the product of its two boxes' sincs;
        // past the first zero the wave is treated as gone.
        let (ea, eb) = fp.extent_along(self.dir + wg);
        let sinc = |w: f64| {
            let x = std::f64::consts::PI * w / self.period;
            if x < 1e-9 {
                1.0
            } else if x >= std::f64::consts::PI {
                0.0
            } else {
                x.sin() / x
            }
        };
        let a = sinc(ea) * sinc(eb);
        let v = 0.5 - 0.5 * a * (std::f64::consts::TAU * t / self.period).cos();
        let mean = self.colors[self.colors.len() - 1];
        mean.lerp(palette(self.palette(), v), a)
    }
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        luminance(self.color_filtered(lib, p, fp))
    }
}

impl Marble {
    /// The palette (its `colors` without the mean stored after them).
    #[inline]
    fn palette(&self) -> &[DVec3] {
        &self.colors[..self.colors.len() - 1]
    }
}

/// `colors` with, appended, the mean of their palette over one wave of the cosine profile (what
/// a filtered `marble` fades to; kept with the colours to keep the node small).
fn with_profile_mean(colors: Box<[DVec3]>) -> Box<[DVec3]> {
    const N: usize = 1024;
    let mean = (0..N)
        .map(|i| palette(&colors, 0.5 - 0.5 * (std::f64::consts::TAU * (i as f64 + 0.5) / N as f64).cos()))
        .sum::<DVec3>()
        / N as f64;
    colors.iter().copied().chain([mean]).collect()
}

/// `colors` spread evenly over `v` in 0..1, interpolated linearly.
fn palette(colors: &[DVec3], v: f64) -> DVec3 {
    if colors.len() == 1 {
        return colors[0];
    }
    let x = v.clamp(0.0, 1.0) * (colors.len() - 1) as f64;
    let i = (floor(x) as usize).min(colors.len() - 2);
    colors[i].lerp(colors[i + 1], x - i as f64)
}

// ---- granite ----------------------------------------------------------------------------------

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

/// Default `granite` colours.
const GRANITE_COLORS: [&str; 3] = ["#c4bdb6", "#77706c", "#2a2828"];
fn granite_colors() -> Vec<Color> {
    GRANITE_COLORS.map(hex).to_vec()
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

impl NodeDef for GraniteDef {
    const PARAMS: &'static [&'static str] = &["scale", "octaves", "colors", "thresholds", "width"];
    type Node = Granite;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        let d = GraniteDef::default();
        Ok(GraniteDef {
            scale: b.scale.unwrap_or(d.scale),
            octaves: b.octaves.map_or(d.octaves, |o| o.0),
            colors: b.colors.unwrap_or(d.colors),
            thresholds: b.thresholds.map(|t| t.into_iter().map(|v| v.0).collect()),
            width: b.width.map_or(d.width, |v| v.0),
        })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Granite, TextureError> {
        let c = colors(&self.colors, &join(path, "colors"), 1)?;
        let n = c.len();
        let thresholds: Vec<f64> = match &self.thresholds {
            None => (0..n - 1).map(|i| -0.25 + 0.5 * (i + 1) as f64 / n as f64).collect(),
            Some(t) => {
                let tp = join(path, "thresholds");
                if t.len() != n - 1 {
                    return Err(invalid(
                        &tp,
                        format!("{} colours need {} thresholds (one fewer), found {}", n, n - 1, t.len()),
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
        Ok(Granite {
            scale: scale(self.scale, &join(path, "scale"))?,
            octaves: Octaves {
                octaves: octaves(self.octaves, &join(path, "octaves"))?,
                ..Octaves::default()
            },
            colors: c,
            thresholds: thresholds.into(),
            width: non_negative(self.width, &join(path, "width"))?,
        })
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(GraniteDef {
            scale: l.scale(self.scale, y.scale),
            octaves: same(self.octaves, y.octaves)?,
            colors: l.colors(&self.colors, &y.colors)?,
            thresholds: match (&self.thresholds, &y.thresholds) {
                (None, None) => None,
                (Some(p), Some(q)) if p.len() == q.len() => {
                    Some(p.iter().zip(q).map(|(p, q)| l.num(*p, *q)).collect())
                }
                _ => return None,
            },
            width: l.num(self.width, y.width),
        })
    }
}

/// Compiled `granite`.
#[derive(Debug, Clone)]
pub(crate) struct Granite {
    scale: DVec3,
    octaves: Octaves,
    colors: Box<[DVec3]>,
    thresholds: Box<[f64]>,
    width: f64,
}

impl Eval for Granite {
    #[inline]
    fn color(&self, _: &TextureLibrary, p: DVec3) -> DVec3 {
        let v = noise::fbm(self.scale * p, self.octaves);
        let mut c = self.colors[0];
        for (th, next) in self.thresholds.iter().zip(&self.colors[1..]) {
            let w = if self.width > 0.0 {
                ((v - th) / self.width + 0.5).clamp(0.0, 1.0)
            } else if v >= *th {
                1.0
            } else {
                0.0
            };
            c = c.lerp(*next, w);
        }
        c
    }
    #[inline]
    fn scalar(&self, lib: &TextureLibrary, p: DVec3) -> f64 {
        luminance(self.color(lib, p))
    }
    /// The filtered fbm's thresholds as ramps across its spread over the footprint: its
    /// gradient's extent and the faded octaves' deviation (a box of that variance), combined
    /// with the blend `width`.
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        if fp.is_zero() {
            return self.color(lib, p);
        }
        let (v, g, lost) = filter::fractal(self.scale * p, self.octaves, false, fp.sides(self.scale));
        let spread = filter::hypot(fp.width_along(self.scale * g), lost * 12f64.sqrt());
        let w = filter::combined(self.width, spread);
        let mut c = self.colors[0];
        for (th, next) in self.thresholds.iter().zip(&self.colors[1..]) {
            c = c.lerp(*next, filter::box_step(v - th, w));
        }
        c
    }
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        luminance(self.color_filtered(lib, p, fp))
    }
}
