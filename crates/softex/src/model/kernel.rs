//! Field kernels: the fall-off `K(t)` of one key's contribution with normalised distance `t = d/R`.
//!
//! Every kernel is 1 at the key's centre and 0 for `t >= 1`, so the radius of influence `R` is
//! the support radius for all of them. They are evaluated as functions of `u = t²`, which avoids
//! a square root in the hot loop for the polynomial kernels.
//!
//! Everything a kernel is lives here, and nowhere else writes its formulas: its name in scene
//! files (the serde name, which [`Kernel::name`] repeats), its value and derivative, bounds on
//! its derivatives (the ray tracer's safe steps), and `with_kernel!`, through which the hot
//! loops of the field get a copy per kernel with the formula inlined. To add a kernel: a variant
//! and an entry in [`Kernel::ALL`], an arm in each `match` below (the compiler lists them all),
//! and, if it is a polynomial worth its own copy of the hot loops, an arm in `with_kernel!`.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `ln(1e6)`: the Gaussian's exponent at `t = 1`, where it has fallen to 1e-6 of its peak.
pub const BLINN_EXPONENT: f64 = 13.815_510_557_964_274;

/// The fall-off function of a key. Formulas in terms of `t = d/R`; all vanish for `t >= 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Kernel {
    /// Wyvill, McPheeters and Wyvill (1986): `1 − 22/9 t² + 17/9 t⁴ − 4/9 t⁶`.
    /// `K(1) = K′(1) = 0` and `K(0.5) = 0.5`. The default.
    #[default]
    Wyvill,
    /// Blinn's (1982) Gaussian `exp(−ln(10⁶)·t²)`, truncated to 0 at `t = 1` where it has fallen
    /// to 1e-6 of its peak (a jump of 1e-6 at the support boundary, below any visible effect).
    Blinn,
    /// Nishimura's (1985) piecewise quadratic "metaball": `1 − 3t²` for `t ≤ 1/3`,
    /// `1.5·(1 − t)²` for `1/3 ≤ t ≤ 1`.
    Metaball,
    /// Blender's metaball fall-off `(1 − t²)³`.
    Soft,
    /// POV-Ray's blob fall-off `(1 − t²)²`.
    Povray,
}

impl Kernel {
    /// All kernels, in declaration order.
    pub const ALL: [Kernel; 5] =
        [Kernel::Wyvill, Kernel::Blinn, Kernel::Metaball, Kernel::Soft, Kernel::Povray];

    /// The name used in scene files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Wyvill => "wyvill",
            Kernel::Blinn => "blinn",
            Kernel::Metaball => "metaball",
            Kernel::Soft => "soft",
            Kernel::Povray => "povray",
        }
    }

    /// `K` as a function of `u = t²`. Zero for `u >= 1`.
    #[inline]
    #[must_use]
    pub fn value_sq(self, u: f64) -> f64 {
        if u >= 1.0 {
            return 0.0;
        }
        self.value_sq_unchecked(u)
    }

    /// [`Kernel::value_sq`] for `0 ≤ u < 1` without the test for `u ≥ 1`: the formulas.
    #[inline(always)]
    fn value_sq_unchecked(self, u: f64) -> f64 {
        match self {
            Kernel::Wyvill => wyvill(u),
            Kernel::Blinn => (-BLINN_EXPONENT * u).exp(),
            Kernel::Metaball => {
                if u <= 1.0 / 9.0 {
                    1.0 - 3.0 * u
                } else {
                    let w = 1.0 - u.sqrt();
                    1.5 * w * w
                }
            }
            Kernel::Soft => {
                let w = 1.0 - u;
                w * w * w
            }
            Kernel::Povray => {
                let w = 1.0 - u;
                w * w
            }
        }
    }

    /// `K(u)` for a branch-free loop that keeps it only where `u < 1` (the lattice splats):
    /// there it is [`Kernel::value_sq`]; for `u ≥ 1` it is whatever is cheapest, to be thrown
    /// away: the bare polynomial, or 0 where the test skips an `exp` or a `sqrt`.
    #[inline(always)]
    pub(crate) fn value_sq_masked(self, u: f64) -> f64 {
        match self {
            Kernel::Wyvill | Kernel::Soft | Kernel::Povray => self.value_sq_unchecked(u),
            Kernel::Blinn | Kernel::Metaball => self.value_sq(u),
        }
    }

    /// `(K, dK/du)` as functions of `u = t²`. Both zero for `u >= 1`.
    #[inline]
    #[must_use]
    pub fn value_deriv_sq(self, u: f64) -> (f64, f64) {
        if u >= 1.0 {
            return (0.0, 0.0);
        }
        self.value_deriv_sq_unchecked(u)
    }

    /// [`Kernel::value_deriv_sq`] for `0 ≤ u ≤ 1` without the test for `u ≥ 1` (finite there,
    /// not necessarily zero at `u = 1`): for branch-free sums that weight it by 0 outside.
    #[inline]
    #[must_use]
    pub fn value_deriv_sq_unchecked(self, u: f64) -> (f64, f64) {
        match self {
            Kernel::Wyvill => (wyvill(u), -22.0 / 9.0 + u * (34.0 / 9.0 - u * (12.0 / 9.0))),
            Kernel::Blinn => {
                let k = (-BLINN_EXPONENT * u).exp();
                (k, -BLINN_EXPONENT * k)
            }
            Kernel::Metaball => {
                if u <= 1.0 / 9.0 {
                    (1.0 - 3.0 * u, -3.0)
                } else {
                    let t = u.sqrt();
                    let w = 1.0 - t;
                    // d/du = dK/dt · dt/du = −3(1 − t) · 1/(2t)
                    (1.5 * w * w, -1.5 * w / t)
                }
            }
            Kernel::Soft => {
                let w = 1.0 - u;
                (w * w * w, -3.0 * w * w)
            }
            Kernel::Povray => {
                let w = 1.0 - u;
                (w * w, -2.0 * w)
            }
        }
    }

    /// `K(t)` for normalised distance `t = d/R >= 0`.
    #[must_use]
    pub fn value(self, t: f64) -> f64 {
        self.value_sq(t * t)
    }

    /// `dK/dt` for normalised distance `t >= 0`.
    #[must_use]
    pub fn derivative(self, t: f64) -> f64 {
        // dK/dt = dK/du · 2t (and exactly 0 outside the support, even at t = ∞)
        let du = self.value_deriv_sq(t * t).1;
        if du == 0.0 {
            0.0
        } else {
            du * 2.0 * t
        }
    }

    /// `(max |dK/du|, max |d²K/du²|)` over `u ∈ [lo, hi]` (`0 ≤ lo ≤ hi ≤ 1`), for the ray
    /// tracer's safe steps: both magnitudes are non-increasing in `u` for every kernel (the
    /// metaball's `K″` is 0 below `u = 1/9` and decreasing above).
    #[inline]
    #[must_use]
    pub fn derivative_bounds(self, lo: f64, hi: f64) -> (f64, f64) {
        match self {
            Kernel::Wyvill => {
                (22.0 / 9.0 + lo * (-34.0 / 9.0 + lo * (12.0 / 9.0)), 34.0 / 9.0 - lo * (24.0 / 9.0))
            }
            Kernel::Blinn => {
                let e = (-BLINN_EXPONENT * lo).exp();
                (BLINN_EXPONENT * e, BLINN_EXPONENT * BLINN_EXPONENT * e)
            }
            Kernel::Metaball => {
                const NINTH: f64 = 1.0 / 9.0;
                let k1 = if lo <= NINTH { 3.0 } else { 1.5 * (1.0 / lo.sqrt() - 1.0) };
                let k2 = if hi <= NINTH {
                    0.0
                } else {
                    let v = lo.max(NINTH);
                    0.75 / (v * v.sqrt())
                };
                (k1, k2)
            }
            Kernel::Soft => {
                let w = 1.0 - lo;
                (3.0 * w * w, 6.0 * w)
            }
            Kernel::Povray => (2.0 * (1.0 - lo), 2.0),
        }
    }
}

#[inline(always)]
fn wyvill(u: f64) -> f64 {
    1.0 + u * (-22.0 / 9.0 + u * (17.0 / 9.0 - u * (4.0 / 9.0)))
}

/// Evaluates `$body` with `$f` bound to the closure `|u: f64| K.$method(u)` for the kernel
/// `$kernel` (`$method` one of the `Kernel` methods of `u`, such as `value_sq_masked` or
/// `value_deriv_sq_unchecked`), where `K` is a constant for each polynomial kernel. The
/// compiler then builds one copy of `$body` per such kernel with its formula inlined (and
/// vectorised), not a `match` per point; the others (an `exp`, a `sqrt`: not worth a copy
/// each) share one copy that matches at run time.
macro_rules! with_kernel {
    ($kernel:expr, $method:ident, |$f:ident| $body:expr) => {
        match $kernel {
            $crate::model::Kernel::Wyvill => {
                let $f = |u: f64| $crate::model::Kernel::Wyvill.$method(u);
                $body
            }
            $crate::model::Kernel::Soft => {
                let $f = |u: f64| $crate::model::Kernel::Soft.$method(u);
                $body
            }
            $crate::model::Kernel::Povray => {
                let $f = |u: f64| $crate::model::Kernel::Povray.$method(u);
                $body
            }
            other => {
                let $f = |u: f64| other.$method(u);
                $body
            }
        }
    };
}
pub(crate) use with_kernel;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wyvill_known_values() {
        let k = Kernel::Wyvill;
        assert_eq!(k.value(0.0), 1.0);
        assert!((k.value(0.5) - 0.5).abs() < 1e-15);
        assert_eq!(k.value(1.0), 0.0);
        assert_eq!(k.value(1.5), 0.0);
    }

    #[test]
    fn every_kernel_is_one_at_centre_and_zero_outside_support() {
        for k in Kernel::ALL {
            assert!((k.value(0.0) - 1.0).abs() < 1e-15, "{k:?}");
            for t in [1.0, 1.0 + 1e-12, 1.5, 10.0, f64::INFINITY] {
                assert_eq!(k.value(t), 0.0, "{k:?} at {t}");
                assert_eq!(k.derivative(t), 0.0, "{k:?} at {t}");
            }
        }
    }

    #[test]
    fn kernels_decrease_monotonically() {
        for k in Kernel::ALL {
            let mut prev = k.value(0.0);
            for i in 1..=1000 {
                let v = k.value(i as f64 / 1000.0);
                assert!(v <= prev + 1e-15, "{k:?} increases at {i}");
                prev = v;
            }
        }
    }

    #[test]
    fn c1_continuity_at_the_radius() {
        // Value and slope just inside R tend to 0 (Blinn: to its 1e-6 truncation).
        for k in Kernel::ALL {
            let tol = if k == Kernel::Blinn { 2e-6 } else { 1e-9 };
            let t = 1.0 - 1e-6;
            assert!(k.value(t).abs() < tol, "{k:?} value {}", k.value(t));
            let slope_tol = if k == Kernel::Blinn { 1e-4 } else { 1e-5 };
            assert!(k.derivative(t).abs() < slope_tol, "{k:?} slope {}", k.derivative(t));
        }
    }

    #[test]
    fn derivative_matches_finite_differences() {
        for k in Kernel::ALL {
            for i in 1..200 {
                let t = i as f64 / 200.0;
                let h = 1e-6;
                let fd = (k.value(t + h) - k.value(t - h)) / (2.0 * h);
                let d = k.derivative(t);
                assert!((fd - d).abs() < 1e-5 * (1.0 + d.abs()), "{k:?} t={t} fd={fd} d={d}");
            }
        }
    }

    #[test]
    fn derivative_bounds_hold() {
        for kernel in Kernel::ALL {
            for i in 0..=400 {
                let lo = f64::from(i) / 400.0 * 0.999;
                let (k1, k2) = kernel.derivative_bounds(lo, 1.0);
                for j in 0..=50 {
                    let u = lo + (0.999_999 - lo) * f64::from(j) / 50.0;
                    let (_, d1) = kernel.value_deriv_sq(u);
                    let h = 1e-6;
                    let d2 = (kernel.value_deriv_sq((u + h).min(0.999_999_9)).1
                        - kernel.value_deriv_sq((u - h).max(0.0)).1)
                        / ((u + h).min(0.999_999_9) - (u - h).max(0.0));
                    assert!(d1.abs() <= k1 * (1.0 + 1e-12) + 1e-12, "{kernel:?} K' at {u}: {d1} > {k1}");
                    assert!(d2.abs() <= k2 * (1.0 + 1e-4) + 1e-6, "{kernel:?} K'' at {u}: {d2} > {k2}");
                }
            }
        }
    }

    #[test]
    fn masked_value_is_the_value_inside_the_support() {
        for k in Kernel::ALL {
            for i in 0..1000 {
                let u = f64::from(i) / 1000.0;
                assert_eq!(k.value_sq_masked(u).to_bits(), k.value_sq(u).to_bits(), "{k:?} at {u}");
            }
        }
    }

    #[test]
    fn metaball_is_c1_at_one_third() {
        let k = Kernel::Metaball;
        let a = 1.0 / 3.0;
        assert!((k.value(a - 1e-9) - k.value(a + 1e-9)).abs() < 1e-8);
        assert!((k.derivative(a - 1e-9) - k.derivative(a + 1e-9)).abs() < 1e-6);
        assert!((k.value(a) - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn closed_forms() {
        for i in 0..100 {
            let t: f64 = i as f64 / 100.0;
            let s = 1.0 - t * t;
            assert!((Kernel::Soft.value(t) - s.powi(3)).abs() < 1e-14);
            assert!((Kernel::Povray.value(t) - s.powi(2)).abs() < 1e-14);
            assert!((Kernel::Blinn.value(t) - (-BLINN_EXPONENT * t * t).exp()).abs() < 1e-14);
        }
        assert!((Kernel::Blinn.value(1.0 - 1e-12) - 1e-6).abs() < 1e-9);
    }
}
