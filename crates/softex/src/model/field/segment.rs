//! The field along a segment: [`SegmentField`], built by [`Field::restrict_to_segment`].

use glam::DVec3;

use super::{with_key, Field, KeyView};
use crate::model::Kernel;

/// One key's share of a [`SegmentField`]: `q(t) = q0 + t·dq` in the key's normalised frame.
#[derive(Debug, Clone, Copy)]
struct SegmentTerm {
    q0: DVec3,
    dq: DVec3,
    half: f64,
    strength: f64,
    kernel: Kernel,
}

/// The field restricted to a segment `p0 + t·d`, `t ∈ [0, 1]`, built by
/// [`Field::restrict_to_segment`]: cheap repeated evaluation of `F` and `dF/dt` along it (no
/// matrix products), for root finding on lattice edges.
///
/// Values agree with [`Field::value`] at `p0 + t·d` to rounding (about 1e-15 relative).
#[derive(Debug, Clone, Default)]
pub struct SegmentField {
    terms: Vec<SegmentTerm>,
    keys: Vec<u32>,
}

impl SegmentField {
    /// `(F, dF/dt)` at `p0 + t·d`.
    #[inline]
    #[must_use]
    pub fn value_slope(&self, t: f64) -> (f64, f64) {
        let (mut v, mut slope) = (0.0, 0.0);
        for term in &self.terms {
            let q = term.q0 + t * term.dq;
            let qx = q.x - q.x.clamp(-term.half, term.half);
            let u = qx * qx + q.y * q.y + q.z * q.z;
            if u < 1.0 {
                let (k, ku) = term.kernel.value_deriv_sq(u);
                let du = 2.0 * (qx * term.dq.x + q.y * term.dq.y + q.z * term.dq.z);
                v += term.strength * k;
                slope += term.strength * ku * du;
            }
        }
        (v, slope)
    }

    /// The keys kept, ascending: every listed key whose support comes near the segment (closer
    /// than `f32` rounding of a point on it). [`Field::sample_with`] over them is therefore
    /// bitwise [`Field::sample`] at any point of the segment, and at such a point rounded to
    /// `f32`.
    #[must_use]
    pub fn keys(&self) -> &[u32] {
        &self.keys
    }
}

impl Field {
    /// Restrict the field to the segment from `p0` to `p0 + d`, over the listed keys
    /// (ascending; those whose support misses the segment are dropped), into `out`.
    pub fn restrict_to_segment(&self, keys: &[u32], p0: DVec3, d: DVec3, out: &mut SegmentField) {
        out.terms.clear();
        out.keys.clear();
        let p1 = p0 + d;
        // Largest offset of an f32-rounded point of the segment from it, in world units.
        let far = p0.abs().max(p1.abs()).max_element() as f32;
        let slack = if far.is_finite() {
            // Two f32 ulps at the largest coordinate.
            2.0 * f64::from(f32::from_bits(far.to_bits() + 1) - far) + 1e-300
        } else {
            f64::INFINITY
        };
        for &i in keys {
            with_key!(self.keys, i as usize, |k| restrict_key(k, i, p0, d, slack, out));
        }
    }
}

/// One key's share of [`Field::restrict_to_segment`].
#[inline(always)]
fn restrict_key(k: &impl KeyView, i: u32, p0: DVec3, d: DVec3, slack: f64, out: &mut SegmentField) {
    let (m, center, half, scale) = (k.m(), k.center(), k.half(), k.scale());
    let q0 = m * (p0 - center);
    let dq = m * d;
    let near = if half == 0.0 {
        // min over t in [0, 1] of u(t) = A + 2Bt + Ct², against 1 + margin.
        let (a, b, c) = (q0.length_squared(), q0.dot(dq), dq.length_squared());
        let u_min_below = |level: f64| -> bool {
            a < level || a + 2.0 * b + c < level || (b < 0.0 && -b < c && (a - level) * c < b * b)
        };
        u_min_below(1.0) || {
            // Within rounding of the support: allow the f32 rounding of a point.
            let dqs = slack / scale.min_element();
            u_min_below(1.0 + 2.0 * dqs + dqs * dqs + 1e-12)
        }
    } else {
        // Segment keys: the bounding ball against the world segment.
        let c = d.length_squared();
        let t = if c > 0.0 { ((center - p0).dot(d) / c).clamp(0.0, 1.0) } else { 0.0 };
        let outer = half * scale.x + scale.max_element();
        (p0 + t * d - center).length() < outer * (1.0 + 1e-9) + 2.0 * slack
    };
    if near {
        out.terms.push(SegmentTerm { q0, dq, half, strength: k.strength(), kernel: k.kernel() });
        out.keys.push(i);
    }
}
