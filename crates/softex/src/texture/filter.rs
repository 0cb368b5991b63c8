//! Filtered (antialiased) texture evaluation: the [`Footprint`] of a pixel in `<f,h,c>`, and
//! the closed forms the nodes' filtered evaluations share.
//!
//! A renderer that knows the screen-space extent of `<f,h,c>` at a point (the images `du`, `dv`
//! of one pixel step along the screen's x and y axes) asks for the texture's value averaged over
//! that extent instead of its value at the centre. Each node band-limits itself:
//!
//! - a band or check edge (a periodic step) is averaged over a box of the footprint's width
//!   along the coordinate it steps in, exactly: the difference of the step's integral (a
//!   piecewise-linear function) at the two ends of the box, over the box's width;
//! - a noise octave fades to its mean at the rate a box filter of the footprint removes its
//!   variation ([`octave_weight`]: the measured regression of improved noise's box average on
//!   its value at the box's centre, a fitted curve of the footprint's sides in lattice cells);
//! - a threshold of a smooth scalar (ramps, granite, the mortar of cells) becomes a linear ramp
//!   across the scalar's spread over the footprint;
//! - composites pass the footprint down, transformed.
//!
//! A footprint of zero gives back the unfiltered value bit for bit.

use crate::math::floor;
use glam::{DMat3, DVec3};

use super::noise::{self, Octaves};

/// The extent of one pixel in `<f,h,c>`: `du` and `dv` are the texture-space displacements of a
/// one-pixel step along the screen's x and y axes at the shaded point (the pixel's
/// parallelogram). [`Footprint::ZERO`] is a point: no filtering.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Footprint {
    /// `∂<f,h,c>/∂x` times one pixel.
    pub du: DVec3,
    /// `∂<f,h,c>/∂y` times one pixel.
    pub dv: DVec3,
}

impl Footprint {
    /// No extent: filtered evaluations give the unfiltered values.
    pub const ZERO: Footprint = Footprint { du: DVec3::ZERO, dv: DVec3::ZERO };

    /// The footprint of a pixel whose world-space extent is `(dx, dy)` (one pixel step along
    /// the screen's axes, on the surface) where `∂<f,h,c>/∂P` is `jacobian`.
    #[must_use]
    pub fn from_world(jacobian: DMat3, dx: DVec3, dy: DVec3) -> Footprint {
        Footprint { du: jacobian * dx, dv: jacobian * dy }
    }

    /// True for a point footprint.
    #[must_use]
    pub fn is_zero(&self) -> bool {
        self.du == DVec3::ZERO && self.dv == DVec3::ZERO
    }

    /// The width of the box filter along a coordinate `t` with gradient `g` (`∂t/∂<f,h,c>`):
    /// `√((g·du)² + (g·dv)²)`, the box whose variance matches that of `t` over the pixel.
    #[must_use]
    pub fn width_along(&self, g: DVec3) -> f64 {
        hypot(g.dot(self.du), g.dot(self.dv))
    }

    /// The pixel's extent along a coordinate `t` with gradient `g`: `(|g·du|, |g·dv|)`, larger
    /// first. A pixel-box average of a function of `t` is its average over the convolution of
    /// two boxes of these widths (a trapezoid): see [`pixel_average`].
    #[must_use]
    pub fn extent_along(&self, g: DVec3) -> (f64, f64) {
        let (a, b) = (g.dot(self.du).abs(), g.dot(self.dv).abs());
        if a >= b {
            (a, b)
        } else {
            (b, a)
        }
    }

    /// The larger side of the footprint in the lattice of a node that looks up `scale ⊙ p`: what
    /// cells' Nyquist test reads.
    #[must_use]
    pub fn size(&self, scale: DVec3) -> f64 {
        (scale * self.du).length().max((scale * self.dv).length())
    }

    /// The footprint's parallelogram in the lattice of a node that looks up `scale ⊙ p`, as the
    /// rectangle of the same area on its longer side: `(longer side, area / longer side)`.
    /// What [`octave_weight`] reads.
    #[must_use]
    pub fn sides(&self, scale: DVec3) -> (f64, f64) {
        let (u, v) = (scale * self.du, scale * self.dv);
        let a = u.length().max(v.length());
        if a == 0.0 {
            return (0.0, 0.0);
        }
        (a, u.cross(v).length() / a)
    }

    /// The footprint seen by a child looked up at `m · p + offset`.
    #[must_use]
    pub fn transformed(&self, m: DMat3) -> Footprint {
        Footprint { du: m * self.du, dv: m * self.dv }
    }

    /// The footprint scaled by `k` (a sub-pixel sample's share of the pixel).
    #[must_use]
    pub fn scaled(&self, k: f64) -> Footprint {
        Footprint { du: self.du * k, dv: self.dv * k }
    }
}

/// The weight of a detail of unit size seen through a footprint of `size` lattice units: 1 up to
/// 1/4 (two pixels or more per half period), 0 from 1/2 (the Nyquist limit), smooth between.
/// What cells fade by (their borders are steps and kinks, not a smooth octave).
#[inline]
#[must_use]
pub fn detail_weight(size: f64) -> f64 {
    let x = ((size - 0.25) * 4.0).clamp(0.0, 1.0);
    1.0 - x * x * (3.0 - 2.0 * x)
}

/// The fitted regression of improved noise averaged over a segment of `w` lattice units on its
/// value at the segment's centre: `(1 + 0.676 w² + 0.389 w⁴)^−0.365`, within 0.005 of the
/// measurement (`measure_box_filtered_noise`) for `w` in 0..3, 1 at `w = 0` and about `0.8 / w`
/// beyond (the integral of noise's autocorrelation along a line).
#[inline]
#[must_use]
pub fn segment_weight(w: f64) -> f64 {
    segment_fit(w, 0.676, 0.389)
}

/// [`segment_weight`] of noise's gradient (a component along a fixed axis, the segment in any
/// direction): `(1 + 0.934 w² + 0.817 w⁴)^−0.365`, within 0.009 of the measurement. The
/// gradient has more of its variation at high frequencies than the value: it averages out
/// sooner, and a bump map that kept it at the value's weight sparkles.
#[inline]
#[must_use]
pub fn segment_gradient_weight(w: f64) -> f64 {
    segment_fit(w, 0.934, 0.817)
}

/// `(1 + a w² + b w⁴)^−0.365`, exactly 1 at 0.
#[inline]
fn segment_fit(w: f64, a: f64, b: f64) -> f64 {
    if w == 0.0 {
        return 1.0;
    }
    let w2 = w * w;
    (1.0 + w2 * (a + b * w2)).powf(-0.365)
}

/// The weight below which a faded octave is dropped (its noise not evaluated): the weights are
/// taken down by it and rescaled, so that 1 stays 1 and the fade stays continuous.
const OCTAVE_CUTOFF: f64 = 1.0 / 64.0;

/// The weight of a noise octave seen through a footprint whose [`Footprint::sides`] are `(a, b)`
/// lattice cells: the box average of the octave over the footprint is best estimated (least
/// squares, from its value at the centre) by `mean + weight · (value − mean)`, and the weight is
/// that regression, measured: the product of [`segment_weight`] along the two sides (within 0.04
/// of the measured regression for squares and 2 : 1 rectangles up to 3 cells), taken down to 0 at
/// 1/64 (`OCTAVE_CUTOFF`). Exactly 1 at `(0, 0)`.
#[inline]
#[must_use]
pub fn octave_weight((a, b): (f64, f64)) -> f64 {
    cut(segment_weight(a) * segment_weight(b))
}

/// [`octave_weight`] of the octave's gradient: the box average of the gradient over the
/// footprint regressed on the gradient at the centre ([`segment_gradient_weight`] along both
/// sides, within 0.04 of the measurement for squares up to 3 cells). What bump maps and the
/// footprint's extent along a warped coordinate read. It is 0 wherever [`octave_weight`] is.
#[inline]
#[must_use]
pub fn octave_gradient_weight((a, b): (f64, f64)) -> f64 {
    cut(segment_gradient_weight(a) * segment_gradient_weight(b))
}

/// A product of segment weights taken down to 0 at [`OCTAVE_CUTOFF`], 1 kept exactly.
#[inline]
fn cut(v: f64) -> f64 {
    if v == 1.0 {
        return 1.0;
    }
    ((v - OCTAVE_CUTOFF) / (1.0 - OCTAVE_CUTOFF)).max(0.0)
}

/// The mean of `|noise|` (improved noise) over space, what a faded turbulence octave becomes.
/// Measured over 10⁶ points (see the test); noise's own mean is 0.
pub const NOISE_ABS_MEAN: f64 = 0.2205;

/// The standard deviation of improved noise over space (for the spread of faded octaves).
pub const NOISE_SD: f64 = 0.2704;

/// [`noise::fbm`] (`abs = false`) or [`noise::turbulence`] (`abs = true`) seen through a footprint
/// whose [`Footprint::sides`] are `sides` lattice units (at the first octave): each octave weighted
/// by [`octave_weight`] of its own footprint and faded to its mean, with the gradient (each
/// octave's analytic gradient weighted by [`octave_gradient_weight`]: the footprint's average
/// gradient, which fades sooner than the value) and the standard deviation of what the faded
/// octaves do not carry (`√Σ (1 − w²) ampᵢ²`, times [`NOISE_SD`], normalised). The same
/// normalisation as the unfiltered sum, so that it is the unfiltered value (bit for bit) at
/// `sides = (0, 0)`.
#[must_use]
pub fn fractal(p: DVec3, o: Octaves, abs: bool, sides: (f64, f64)) -> (f64, DVec3, f64) {
    if sides == (0.0, 0.0) {
        let (v, g) = noise::fractal_gradient(p, o, abs);
        return (v, g, 0.0);
    }
    let mean = if abs { NOISE_ABS_MEAN } else { 0.0 };
    let (mut sum, mut norm, mut amp, mut freq) = (0.0, 0.0, 1.0, 1.0);
    let (mut g, mut lost) = (DVec3::ZERO, 0.0);
    for _ in 0..o.octaves {
        let f = (sides.0 * freq, sides.1 * freq);
        let w = octave_weight(f);
        if w > 0.0 {
            let (mut n, mut dn) = noise::noise_gradient(p * freq);
            if abs && n < 0.0 {
                n = -n;
                dn = -dn;
            }
            sum += amp * (mean + w * (n - mean));
            g += (octave_gradient_weight(f) * amp * freq) * dn;
        } else {
            sum += amp * mean;
        }
        // The octave's variance the faded value does not carry (`1 − w²` of it): about the
        // variance inside the footprint the measurement finds (`σ² (1 − r²)`, r the averages'
        // standard deviation ratio), as the threshold nodes' spread wants.
        lost += (1.0 - w * w) * amp * amp;
        norm += amp;
        amp *= o.gain;
        freq *= o.lacunarity;
    }
    (sum / norm, g / norm, lost.sqrt() / norm * NOISE_SD)
}

/// The unit step at 0 (`0` below, `1` from 0 on), box-filtered over `width` (a linear ramp from
/// `−width/2` to `width/2`); the unfiltered step for `width = 0`.
#[inline]
#[must_use]
pub fn box_step(x: f64, width: f64) -> f64 {
    if width > 0.0 {
        (x / width + 0.5).clamp(0.0, 1.0)
    } else if x >= 0.0 {
        1.0
    } else {
        0.0
    }
}

/// The combined width of a blend `width` the node asks for and the filter's `footprint` width:
/// the box of their summed variances (the blend itself is a box-filtered step).
#[inline]
#[must_use]
pub fn combined(width: f64, footprint: f64) -> f64 {
    if footprint == 0.0 {
        width
    } else {
        hypot(width, footprint)
    }
}

/// `a.hypot(b)`, bit for bit, without the libm call where one side is zero (a blend width of
/// 0, the default; no faded octaves): `hypot(x, ±0) = |x|` exactly (the test checks it).
#[inline]
#[must_use]
pub(crate) fn hypot(a: f64, b: f64) -> f64 {
    if b == 0.0 {
        a.abs()
    } else if a == 0.0 {
        b.abs()
    } else {
        a.hypot(b)
    }
}

/// The average of `f` over the pixel's trapezoid along `t` (boxes of widths `a ≥ b`
/// convolved, the wider one combined with a `blend` box): `boxed(t', w)` is `f` averaged over
/// `t' ± w/2`, and the narrower box is integrated by the midpoint rule on four points (exact
/// when `b = 0`).
#[inline]
pub fn pixel_average<T>(t: f64, (a, b): (f64, f64), blend: f64, boxed: impl Fn(f64, f64) -> T) -> T
where
    T: std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
{
    let w = combined(blend, a);
    if b <= 1e-3 * w {
        return boxed(t, w);
    }
    let o = 0.25 * b;
    (boxed(t - 1.5 * o, w) + boxed(t - 0.5 * o, w) + boxed(t + 0.5 * o, w) + boxed(t + 1.5 * o, w)) * 0.25
}

/// True when the support of [`pixel_average`]'s trapezoid about `t` (extent `(a, b)`, the wider
/// side combined with a `blend` box) lies inside one cell `[k·period, (k + 1)·period)`. A
/// periodic step with its edges at the cells' ends (bands, a check's square wave), blended over
/// at most `blend` across each edge, is constant there: its average is its value at `t`, and
/// the filtered evaluation can skip the integrals (most fragments are clear of every edge).
#[inline]
#[must_use]
pub fn inside_cell(t: f64, period: f64, (a, b): (f64, f64), blend: f64) -> bool {
    let r = 0.5 * (combined(blend, a) + b);
    let x = t - floor(t / period) * period;
    x > r && period - x > r
}

/// Colour of the bands `colors` of thickness `period` (band `k` is `colors[k mod n]`) averaged
/// over the box `t ± w/2`: the difference of the bands' integral over `w`. The mean colour once
/// the box spans many cycles.
#[must_use]
pub fn bands_box(t: f64, period: f64, colors: &[DVec3], w: f64) -> DVec3 {
    BandsBox::new(period, colors).at(t, w)
}

/// [`bands_box`] over the same bands at several boxes (the four of a [`pixel_average`]): the
/// cycle and the mean colour computed once, the same bits.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BandsBox<'a> {
    period: f64,
    colors: &'a [DVec3],
    cycle: f64,
    mean: DVec3,
}

impl<'a> BandsBox<'a> {
    /// The bands `colors` (at least one) of thickness `period`.
    #[inline]
    pub(crate) fn new(period: f64, colors: &'a [DVec3]) -> BandsBox<'a> {
        let n = colors.len();
        BandsBox { period, colors, cycle: period * n as f64, mean: colors.iter().sum::<DVec3>() / n as f64 }
    }

    /// The bands averaged over the box `t ± w/2` ([`bands_box`]).
    #[inline]
    pub(crate) fn at(&self, t: f64, w: f64) -> DVec3 {
        if w >= 64.0 * self.cycle || !t.is_finite() {
            return self.mean;
        }
        let a = t - 0.5 * w;
        // Both ends relative to the cycle containing `a`, so the integral stays small.
        let s = floor(a / self.cycle) * self.cycle;
        (self.integral(a + w - s) - self.integral(a - s)) / w
    }

    /// The bands' integral from 0 to `x`.
    #[inline(always)]
    fn integral(&self, x: f64) -> DVec3 {
        let (n, period, colors) = (self.colors.len(), self.period, self.colors);
        let m = floor(x / self.cycle);
        let r = x - m * self.cycle;
        let k = (floor(r / period) as usize).min(n - 1);
        let full: DVec3 = colors[..k].iter().sum();
        m * period * n as f64 * self.mean + period * full + (r - k as f64 * period) * colors[k]
    }
}

/// The square wave `(−1)^floor(x / size)` averaged over the box `x ± w/2` (its integral is a
/// triangle wave).
#[must_use]
pub fn square_box(x: f64, size: f64, w: f64) -> f64 {
    if w >= 64.0 * size || !x.is_finite() {
        return 0.0;
    }
    let tri = |x: f64| -> f64 {
        let r = x.rem_euclid(2.0 * size);
        if r < size {
            r
        } else {
            2.0 * size - r
        }
    };
    (tri(x + 0.5 * w) - tri(x - 0.5 * w)) / w
}

/// The piecewise-linear ramp `stops` (clamped outside) averaged over `s ± w/2`.
#[must_use]
pub fn ramp_box(stops: &[(f64, DVec3)], s: f64, w: f64) -> DVec3 {
    // ∫ from stops[0].t to x of the ramp.
    let integral = |x: f64| -> DVec3 {
        let (t0, c0) = stops[0];
        if x <= t0 {
            return (x - t0) * c0;
        }
        let mut acc = DVec3::ZERO;
        for win in stops.windows(2) {
            let ((ta, ca), (tb, cb)) = (win[0], win[1]);
            if x < tb {
                let u = if tb > ta { (x - ta) / (tb - ta) } else { 0.0 };
                return acc + (x - ta) * (ca + 0.5 * u * (cb - ca));
            }
            acc += (tb - ta) * 0.5 * (ca + cb);
        }
        let (tl, cl) = stops[stops.len() - 1];
        acc + (x - tl) * cl
    };
    (integral(s + 0.5 * w) - integral(s - 0.5 * w)) / w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_moments_match_the_constants() {
        // A fixed lattice of 10⁶ points off the integer grid.
        let (mut abs, mut sq, mut n) = (0.0, 0.0, 0.0);
        for i in 0..100 {
            for j in 0..100 {
                for k in 0..100 {
                    let p =
                        DVec3::new(i as f64 * 0.377 + 0.1, j as f64 * 0.413 + 0.2, k as f64 * 0.291 + 0.3);
                    let v = noise::noise(p);
                    abs += v.abs();
                    sq += v * v;
                    n += 1.0;
                }
            }
        }
        let (abs, sd) = (abs / n, (sq / n).sqrt());
        assert!((abs - NOISE_ABS_MEAN).abs() < 0.005, "{abs}");
        assert!((sd - NOISE_SD).abs() < 0.005, "{sd}");
    }

    #[test]
    fn hypot_is_std_hypot_bit_for_bit() {
        // Random magnitudes over the whole exponent range, with either side zero (of either
        // sign) and the special values.
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            f64::from_bits(x)
        };
        let special = [0.0, -0.0, 1.0, -1.0, f64::MIN_POSITIVE, 5e-324, f64::MAX, f64::INFINITY, f64::NAN];
        let mut pairs: Vec<(f64, f64)> = special.iter().flat_map(|&a| special.map(|b| (a, b))).collect();
        for _ in 0..100_000 {
            let v = next();
            pairs.extend([(v, 0.0), (0.0, v), (v, -0.0), (-0.0, v), (v, next())]);
        }
        for (a, b) in pairs {
            let (ours, std) = (hypot(a, b), a.hypot(b));
            assert!(ours.to_bits() == std.to_bits() || (ours.is_nan() && std.is_nan()), "{a:e} {b:e}");
        }
    }

    #[test]
    fn bands_box_averages_numerically() {
        let colors = [DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0), DVec3::new(0.0, 0.0, 1.0)];
        for &(t, w) in &[(0.37, 0.1), (-2.31, 0.77), (5.0, 0.3), (12.34, 3.1)] {
            let m = 20_000;
            let mut sum = DVec3::ZERO;
            for i in 0..m {
                let x = t - 0.5 * w + w * (i as f64 + 0.5) / m as f64;
                let k = (x / 0.4).floor() as i64;
                sum += colors[k.rem_euclid(3) as usize];
            }
            let num = sum / m as f64;
            assert!((bands_box(t, 0.4, &colors, w) - num).length() < 1e-3, "{t} {w}");
        }
    }

    #[test]
    fn square_and_ramp_boxes_average_numerically() {
        let stops = [(-0.5, DVec3::ZERO), (0.2, DVec3::new(1.0, 0.5, 0.0)), (0.6, DVec3::ONE)];
        let ramp = |s: f64| -> DVec3 {
            if s <= -0.5 {
                return DVec3::ZERO;
            }
            if s < 0.2 {
                return DVec3::new(1.0, 0.5, 0.0) * ((s + 0.5) / 0.7);
            }
            if s < 0.6 {
                return DVec3::new(1.0, 0.5, 0.0).lerp(DVec3::ONE, (s - 0.2) / 0.4);
            }
            DVec3::ONE
        };
        for &(x, w) in &[(0.13, 0.05), (-0.9, 0.6), (0.55, 2.0)] {
            let m = 20_000;
            let (mut sq, mut rp) = (0.0, DVec3::ZERO);
            for i in 0..m {
                let y = x - 0.5 * w + w * (i as f64 + 0.5) / m as f64;
                sq += if (y / 0.3).floor() as i64 % 2 == 0 { 1.0 } else { -1.0 };
                rp += ramp(y);
            }
            assert!((square_box(x, 0.3, w) - sq / m as f64).abs() < 1e-3, "{x} {w}");
            assert!((ramp_box(&stops, x, w) - rp / m as f64).length() < 1e-3, "{x} {w}");
        }
    }
}

/// Where [`segment_weight`]'s constants come from: the box filter's effect on improved noise,
/// measured at random points and plane orientations.
#[cfg(test)]
mod measure {
    use super::*;

    /// `n` random points, each with an orthonormal pair of directions (a random plane).
    fn frames(n: usize) -> Vec<(DVec3, DVec3, DVec3)> {
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let p = DVec3::new(rnd(), rnd(), rnd()) * 200.0;
                let a = loop {
                    let d = DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
                    if d.length() > 0.1 && d.length() < 0.5 {
                        break d.normalize();
                    }
                };
                let b = a.any_orthonormal_vector();
                let th = rnd() * std::f64::consts::TAU;
                let u = b * th.cos() + a.cross(b) * th.sin();
                (p, u, a.cross(u))
            })
            .collect()
    }

    /// Of `f` averaged over the rectangle `wu × wv` (midpoint rule) about each frame's point:
    /// the standard deviation of the average over that of `f`, and the regression of the
    /// average on `f` at the centre (`cov / var`).
    fn box_statistics(
        f: impl Fn(DVec3) -> f64,
        frames: &[(DVec3, DVec3, DVec3)],
        wu: f64,
        wv: f64,
    ) -> (f64, f64) {
        let m = |w: f64| if w == 0.0 { 1 } else { (12.0 * w).ceil().max(8.0) as usize };
        let (mu, mv) = (m(wu), m(wv));
        let (mut sa, mut saa, mut sn, mut snn, mut san) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(p, u, v) in frames {
            let mut s = 0.0;
            for i in 0..mu {
                for j in 0..mv {
                    let (x, y) = ((i as f64 + 0.5) / mu as f64 - 0.5, (j as f64 + 0.5) / mv as f64 - 0.5);
                    s += f(p + u * (wu * x) + v * (wv * y));
                }
            }
            let (a, n0) = (s / (mu * mv) as f64, f(p));
            (sa, saa, sn, snn, san) = (sa + a, saa + a * a, sn + n0, snn + n0 * n0, san + a * n0);
        }
        let k = frames.len() as f64;
        let (ma, mn) = (sa / k, sn / k);
        let (va, vn) = (saa / k - ma * ma, snn / k - mn * mn);
        ((va / vn).sqrt(), (san / k - ma * mn) / vn)
    }

    #[test]
    fn the_octave_weight_matches_the_measured_regression() {
        let frames = frames(600);
        for &(wu, wv, tol) in &[
            (0.25, 0.0, 0.02),
            (0.5, 0.0, 0.02),
            (1.0, 0.0, 0.03),
            (2.0, 0.0, 0.04),
            (1.0, 0.5, 0.04),
            (1.0, 1.0, 0.05),
            (2.0, 2.0, 0.06),
        ] {
            let (_, c) = box_statistics(noise::noise, &frames, wu, wv);
            let w = octave_weight((wu, wv));
            assert!((w - c).abs() < tol, "{wu}×{wv}: weight {w:.4}, measured {c:.4}");
        }
        let gx = |p: DVec3| noise::noise_gradient(p).1.x;
        for &(wu, wv, tol) in &[(0.5, 0.0, 0.02), (1.0, 0.0, 0.03), (2.0, 0.0, 0.04), (1.0, 1.0, 0.05)] {
            let (_, c) = box_statistics(gx, &frames, wu, wv);
            let w = octave_gradient_weight((wu, wv));
            assert!((w - c).abs() < tol, "gradient {wu}×{wv}: weight {w:.4}, measured {c:.4}");
        }
        assert_eq!(octave_weight((0.0, 0.0)), 1.0);
        assert_eq!(octave_gradient_weight((0.0, 0.0)), 1.0);
        assert_eq!(octave_weight((1e3, 0.0)), 0.0);
    }

    /// Prints the statistics `segment_weight` was fitted to (`cargo test -p softex --release --lib
    /// measure_box -- --ignored --nocapture`): noise along a segment, over a square and a 2 : 1
    /// rectangle, and `|noise|` and cells' `F1` along a segment, beside the weights in use.
    #[test]
    #[ignore]
    fn measure_box_filtered_noise() {
        let frames = frames(3000);
        let abs = |p: DVec3| noise::noise(p).abs();
        let f1 = |p: DVec3| noise::worley(p, 1.0, 0).f1;
        let gx = |p: DVec3| noise::noise_gradient(p).1.x;
        println!("w | noise segment: sd ratio, regression, segment_weight | square | 2:1 | |noise| | F1 | detail_weight");
        for k in 0..=24 {
            let w = k as f64 * 0.125;
            let (r1, c1) = box_statistics(noise::noise, &frames, w, 0.0);
            let (r2, c2) = box_statistics(noise::noise, &frames, w, w);
            let (r3, c3) = box_statistics(noise::noise, &frames, w, 0.5 * w);
            let (r4, c4) = box_statistics(abs, &frames, w, 0.0);
            let (r5, c5) = box_statistics(f1, &frames, w, 0.0);
            let (_, g1) = box_statistics(gx, &frames, w, 0.0);
            let (_, g2) = box_statistics(gx, &frames, w, w);
            println!(
                "gradient {w:.3} | {g1:.4} {:.4} | {g2:.4} {:.4}",
                segment_gradient_weight(w),
                octave_gradient_weight((w, w))
            );
            println!(
                "{w:.3} | {r1:.4} {c1:.4} {:.4} | {r2:.4} {c2:.4} {:.4} | {r3:.4} {c3:.4} {:.4} | {r4:.4} {c4:.4} | {r5:.4} {c5:.4} | {:.4}",
                segment_weight(w),
                octave_weight((w, w)),
                octave_weight((w, 0.5 * w)),
                detail_weight(w)
            );
        }
    }
}
