//! Batched point queries: [`Field::sample_with`] and [`Field::value_slope_with`] at several
//! points over one key list, [`LANES`] points at a time.
//!
//! Each point is one lane: a key's constants are loaded once per batch, and the per-point
//! arithmetic is written lane by lane over fixed-size arrays, which the compiler turns into SIMD
//! (two `f64` lanes with the baseline x86-64 target, four where the CPU has AVX2, chosen at run
//! time). Every lane sums its keys in list order with exactly the operations of the one-point
//! queries, so the results are bitwise theirs: batching changes the speed, never a value. No
//! fused multiply-add is enabled, for the same reason.

// Lane loops index several arrays in step, which is what the vectoriser wants.
#![allow(clippy::needless_range_loop)]

use glam::DVec3;

use super::{with_key, FhcRef, Field, KeyView, Sample};
use crate::model::with_kernel;
use crate::texspace::TextureSpaceMode;

/// Points evaluated together (lanes of one batch).
pub const LANES: usize = 8;

/// The points of one batch, by coordinate.
#[derive(Clone, Copy)]
struct Points {
    x: [f64; LANES],
    y: [f64; LANES],
    z: [f64; LANES],
}

impl Points {
    /// The first `LANES` of `points` (the last one repeated into unused lanes).
    #[inline(always)]
    fn load(points: &[DVec3]) -> Points {
        let last = points.len() - 1;
        let p = |l: usize| points[l.min(last)];
        Points {
            x: std::array::from_fn(|l| p(l).x),
            y: std::array::from_fn(|l| p(l).y),
            z: std::array::from_fn(|l| p(l).z),
        }
    }
}

/// Running sums of [`Field::sample_with`], one lane per point.
#[derive(Default)]
struct SampleSums {
    sum: [f64; LANES],
    gx: [f64; LANES],
    gy: [f64; LANES],
    gz: [f64; LANES],
    weight: [f64; LANES],
    fx: [f64; LANES],
    fy: [f64; LANES],
    fz: [f64; LANES],
    /// Contributors so far, counted in `f64` (exact far beyond any key count) to keep every
    /// lane operation one SIMD instruction.
    contributors: [f64; LANES],
    sx: [f64; LANES],
    sy: [f64; LANES],
    sz: [f64; LANES],
}

/// `q = m·(P − centre)` of key `k` in every lane, as [`KeyView::locate`] computes it, with
/// the segment clamp; returns `(u, qc)` by lanes and the offsets `P − centre`.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn locate<const ALIGNED: bool>(
    k: &impl KeyView,
    p: &Points,
) -> ([f64; LANES], [[f64; LANES]; 3], [[f64; LANES]; 3]) {
    let c = k.center();
    let (dg, m, half) = (k.diag(), &k.m(), k.half());
    let mut u = [0.0; LANES];
    let mut qc = [[0.0; LANES]; 3];
    let mut d = [[0.0; LANES]; 3];
    for l in 0..LANES {
        let (dx, dy, dz) = (p.x[l] - c.x, p.y[l] - c.y, p.z[l] - c.z);
        let (qx, qy, qz) = if ALIGNED {
            (dg.x * dx, dg.y * dy, dg.z * dz)
        } else {
            // glam's `DMat3 * DVec3`: x_axis·dx + y_axis·dy + z_axis·dz, left to right.
            (
                m.x_axis.x * dx + m.y_axis.x * dy + m.z_axis.x * dz,
                m.x_axis.y * dx + m.y_axis.y * dy + m.z_axis.y * dz,
                m.x_axis.z * dx + m.y_axis.z * dy + m.z_axis.z * dz,
            )
        };
        let clamped = if qx < -half {
            -half
        } else if qx > half {
            half
        } else {
            qx
        };
        let qcx = qx - clamped;
        u[l] = qcx * qcx + qy * qy + qz * qz;
        qc[0][l] = qcx;
        qc[1][l] = qy;
        qc[2][l] = qz;
        d[0][l] = dx;
        d[1][l] = dy;
        d[2][l] = dz;
    }
    (u, qc, d)
}

/// Does the key reach any lane (`u < 1`)? A key that reaches none would only add zeros, and
/// adding a zero never changes a running sum (which starts at +0 and so is never −0), so it is
/// skipped: the results stay bitwise the one-point queries'.
#[inline(always)]
fn reaches(u: &[f64; LANES]) -> bool {
    u.iter().fold(false, |any, &u| any | (u < 1.0))
}

impl SampleSums {
    /// Add key `k` to every lane, as one iteration of [`Field::sample_with`]'s loop.
    #[inline(always)]
    fn add<const ALIGNED: bool>(
        &mut self,
        k: &impl KeyView,
        p: &Points,
        keys_mode: bool,
        kernel: impl Fn(f64) -> (f64, f64),
    ) {
        let (u, qc, d) = locate::<ALIGNED>(k, p);
        if !reaches(&u) {
            return;
        }
        let m = &k.m();
        let (strength, diag) = (k.strength(), k.diag());
        let mut contribution = [0.0; LANES];
        for l in 0..LANES {
            let (kv, ku) = kernel(u[l].min(1.0));
            let s = if u[l] < 1.0 { strength } else { 0.0 };
            let c = s * kv;
            contribution[l] = c;
            self.sum[l] += c;
            let g = 2.0 * s * ku;
            let (hx, hy, hz) = if ALIGNED {
                (diag.x * qc[0][l], diag.y * qc[1][l], diag.z * qc[2][l])
            } else {
                // glam's `m.transpose() * qc`: row r of m dotted with qc, left to right.
                (
                    m.x_axis.x * qc[0][l] + m.x_axis.y * qc[1][l] + m.x_axis.z * qc[2][l],
                    m.y_axis.x * qc[0][l] + m.y_axis.y * qc[1][l] + m.y_axis.z * qc[2][l],
                    m.z_axis.x * qc[0][l] + m.z_axis.y * qc[1][l] + m.z_axis.z * qc[2][l],
                )
            };
            self.gx[l] += g * hx;
            self.gy[l] += g * hy;
            self.gz[l] += g * hz;
        }
        if !keys_mode {
            return;
        }
        match k.fhc_map() {
            FhcRef::World(fm, b) => {
                for l in 0..LANES {
                    // `fm·(P − centre) + b`, in glam's order.
                    let (dx, dy, dz) = (d[0][l], d[1][l], d[2][l]);
                    let v = (
                        fm.x_axis.x * dx + fm.y_axis.x * dy + fm.z_axis.x * dz + b.x,
                        fm.x_axis.y * dx + fm.y_axis.y * dy + fm.z_axis.y * dz + b.y,
                        fm.x_axis.z * dx + fm.y_axis.z * dy + fm.z_axis.z * dz + b.z,
                    );
                    self.blend(l, contribution[l], v);
                }
            }
            FhcRef::Offset(b) => {
                for l in 0..LANES {
                    let v = (d[0][l] + b.x, d[1][l] + b.y, d[2][l] + b.z);
                    self.blend(l, contribution[l], v);
                }
            }
            FhcRef::Local(..) => self.blend_local(k, p, &contribution),
        }
    }

    /// The `<f,h,c>` part of one key's iteration for a key with a general texture map, out of
    /// line (a call in the vectorised loop would keep every running sum in memory).
    #[inline(never)]
    fn blend_local(&mut self, k: &impl KeyView, p: &Points, contribution: &[f64; LANES]) {
        for l in 0..LANES {
            let positive = contribution[l] > 0.0;
            let v = if positive { k.fhc(DVec3::new(p.x[l], p.y[l], p.z[l])) } else { DVec3::ZERO };
            self.blend(l, contribution[l], (v.x, v.y, v.z));
        }
    }

    /// The `<f,h,c>` part of one key's iteration in lane `l`.
    #[inline(always)]
    fn blend(&mut self, l: usize, contribution: f64, v: (f64, f64, f64)) {
        let positive = contribution > 0.0;
        let w = if positive { contribution } else { 0.0 };
        // The last contributor's coordinates: with a lone contributor, its own, as
        // `Field::sample_with` returns them.
        self.sx[l] = if positive { v.0 } else { self.sx[l] };
        self.sy[l] = if positive { v.1 } else { self.sy[l] };
        self.sz[l] = if positive { v.2 } else { self.sz[l] };
        self.fx[l] += w * v.0;
        self.fy[l] += w * v.1;
        self.fz[l] += w * v.2;
        self.weight[l] += w;
        self.contributors[l] += if positive { 1.0 } else { 0.0 };
    }
}

/// One key's iteration of [`Field::value_slope_with`] in every lane, given its located lanes.
#[inline(always)]
fn add_slope(
    k: &impl KeyView,
    select: &[[f64; LANES]; 3],
    u: [f64; LANES],
    qc: &[[f64; LANES]; 3],
    kernel: impl Fn(f64) -> (f64, f64),
    sum: &mut [f64; LANES],
    slope: &mut [f64; LANES],
) {
    let (m, strength) = (&k.m(), k.strength());
    for l in 0..LANES {
        let (kv, ku) = kernel(u[l].min(1.0));
        let s = if u[l] < 1.0 { strength } else { 0.0 };
        sum[l] += s * kv;
        // `m.col(axis)`, chosen per lane by 0/1 weights: two of the three terms are exact
        // zeros, so each component is the chosen column's bit for bit.
        let (s0, s1, s2) = (select[0][l], select[1][l], select[2][l]);
        let cx = s0 * m.x_axis.x + s1 * m.y_axis.x + s2 * m.z_axis.x;
        let cy = s0 * m.x_axis.y + s1 * m.y_axis.y + s2 * m.z_axis.y;
        let cz = s0 * m.x_axis.z + s1 * m.y_axis.z + s2 * m.z_axis.z;
        slope[l] += (2.0 * s * ku) * (qc[0][l] * cx + qc[1][l] * cy + qc[2][l] * cz);
    }
}

impl Field {
    /// [`Field::sample_with`] at each of `points`, into `out`: bitwise the same samples,
    /// computed several points at a time (see the module docs).
    ///
    /// # Panics
    /// If `out.len() != points.len()`.
    pub fn sample_many_with(&self, keys: &[u32], points: &[DVec3], out: &mut [Sample]) {
        assert_eq!(points.len(), out.len(), "one output per point");
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the only feature the function enables.
            unsafe { self.sample_many_avx2(keys, points, out) };
            return;
        }
        self.sample_many_lanes(keys, points, out);
    }

    /// [`Field::sample_many_lanes`] compiled for AVX2 (four `f64` lanes per instruction).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn sample_many_avx2(&self, keys: &[u32], points: &[DVec3], out: &mut [Sample]) {
        self.sample_many_lanes(keys, points, out);
    }

    #[inline(always)]
    fn sample_many_lanes(&self, keys: &[u32], points: &[DVec3], out: &mut [Sample]) {
        let keys_mode = self.mode == TextureSpaceMode::Keys;
        for (pts, out) in points.chunks(LANES).zip(out.chunks_mut(LANES)) {
            let p = Points::load(pts);
            let mut s = SampleSums::default();
            for &i in keys {
                with_key!(self.keys, i as usize, |k| {
                    if k.aligned() {
                        with_kernel!(k.kernel(), value_deriv_sq_unchecked, |kernel| {
                            s.add::<true>(k, &p, keys_mode, kernel)
                        });
                    } else {
                        with_kernel!(k.kernel(), value_deriv_sq_unchecked, |kernel| {
                            s.add::<false>(k, &p, keys_mode, kernel)
                        });
                    }
                });
            }
            for (l, o) in out.iter_mut().enumerate() {
                let fhc = match self.mode {
                    TextureSpaceMode::Keys if s.contributors[l] == 1.0 => {
                        Some(DVec3::new(s.sx[l], s.sy[l], s.sz[l]))
                    }
                    TextureSpaceMode::Keys => {
                        (s.weight[l] > 0.0).then(|| DVec3::new(s.fx[l], s.fy[l], s.fz[l]) / s.weight[l])
                    }
                    TextureSpaceMode::World => Some(pts[l]),
                    TextureSpaceMode::Centroid => Some(pts[l] - self.centroid),
                };
                *o = Sample { value: s.sum[l], gradient: DVec3::new(s.gx[l], s.gy[l], s.gz[l]), fhc };
            }
        }
    }

    /// [`Field::value_slope_with`] at each of `points`, along `axes[i]` at `points[i]`, into
    /// `out`: bitwise the same pairs, computed several points at a time.
    ///
    /// # Panics
    /// If the three slices differ in length or an axis is above 2.
    pub fn value_slope_many_with(&self, keys: &[u32], points: &[DVec3], axes: &[u8], out: &mut [(f64, f64)]) {
        assert!(points.len() == out.len() && axes.len() == out.len(), "one axis and output per point");
        assert!(axes.iter().all(|&a| a < 3), "axes are 0, 1 or 2");
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the only feature the function enables.
            unsafe { self.value_slope_many_avx2(keys, points, axes, out) };
            return;
        }
        self.value_slope_many_lanes(keys, points, axes, out);
    }

    /// [`Field::value_slope_many_lanes`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn value_slope_many_avx2(
        &self,
        keys: &[u32],
        points: &[DVec3],
        axes: &[u8],
        out: &mut [(f64, f64)],
    ) {
        self.value_slope_many_lanes(keys, points, axes, out);
    }

    #[inline(always)]
    fn value_slope_many_lanes(&self, keys: &[u32], points: &[DVec3], axes: &[u8], out: &mut [(f64, f64)]) {
        for ((pts, ax), out) in points.chunks(LANES).zip(axes.chunks(LANES)).zip(out.chunks_mut(LANES)) {
            let p = Points::load(pts);
            let axis: [u8; LANES] = std::array::from_fn(|l| ax[l.min(ax.len() - 1)]);
            let select: [[f64; LANES]; 3] = std::array::from_fn(|a| {
                std::array::from_fn(|l| f64::from(u8::from(usize::from(axis[l]) == a)))
            });
            let mut sum = [0.0; LANES];
            let mut slope = [0.0; LANES];
            for &i in keys {
                with_key!(self.keys, i as usize, |k| {
                    let (u, qc, _) = if k.aligned() { locate::<true>(k, &p) } else { locate::<false>(k, &p) };
                    if reaches(&u) {
                        with_kernel!(k.kernel(), value_deriv_sq_unchecked, |kernel| {
                            add_slope(k, &select, u, &qc, kernel, &mut sum, &mut slope)
                        });
                    }
                });
            }
            for (l, o) in out.iter_mut().enumerate() {
                *o = (sum[l], slope[l]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Kernel, Key, KeyShape, Model};
    use crate::texspace::FhcMap;

    /// The portable lanes (what CPUs without AVX2 run) agree bit for bit with the one-point
    /// queries too; the public functions test the AVX2 build where the CPU has it.
    #[test]
    fn portable_lanes_are_bitwise_the_one_point_queries() {
        let general = FhcMap::parse(["x + sin(y)", "y*z", "z - 1"], &[]).unwrap();
        let keys = vec![
            Key::new(DVec3::new(0.1, 0.0, -0.1), 0.6),
            Key::new(DVec3::new(0.4, 0.2, 0.0), 0.5)
                .with_rotation(DVec3::new(20.0, -35.0, 10.0))
                .with_axes(DVec3::new(1.3, 0.7, 1.0))
                .with_kernel(Kernel::Soft),
            Key::new(DVec3::new(-0.3, 0.1, 0.2), 0.5).with_shape(KeyShape::Segment { length: 0.4 }),
            Key::new(DVec3::new(0.0, -0.2, 0.1), 0.4).with_strength(-0.5).with_kernel(Kernel::Metaball),
            Key::new(DVec3::new(0.2, -0.1, -0.2), 0.5).with_kernel(Kernel::Blinn).with_fhc(general),
        ];
        for mode in [TextureSpaceMode::Keys, TextureSpaceMode::World, TextureSpaceMode::Centroid] {
            let mut m = Model::new(keys.clone());
            m.texture_space = mode;
            let f = m.field();
            let list: Vec<u32> = (0..f.key_count() as u32).collect();
            let points: Vec<DVec3> = (0..13)
                .map(|i| {
                    let t = f64::from(i);
                    DVec3::new((0.7 * t).sin(), (1.3 * t).cos(), (0.4 * t).sin()) * 0.6
                })
                .collect();
            let axes: Vec<u8> = (0..13).map(|i| i % 3).collect();
            let mut samples = vec![Sample { value: 0.0, gradient: DVec3::ZERO, fhc: None }; points.len()];
            f.sample_many_lanes(&list, &points, &mut samples);
            let mut slopes = vec![(0.0, 0.0); points.len()];
            f.value_slope_many_lanes(&list, &points, &axes, &mut slopes);
            for (i, &p) in points.iter().enumerate() {
                let want = f.sample_with(&list, p);
                assert_eq!(samples[i].value.to_bits(), want.value.to_bits());
                assert_eq!(
                    samples[i].gradient.to_array().map(f64::to_bits),
                    want.gradient.to_array().map(f64::to_bits)
                );
                assert_eq!(
                    samples[i].fhc.map(|v| v.to_array().map(f64::to_bits)),
                    want.fhc.map(|v| v.to_array().map(f64::to_bits))
                );
                let (v, s) = f.value_slope_with(&list, p, usize::from(axes[i]));
                assert_eq!((slopes[i].0.to_bits(), slopes[i].1.to_bits()), (v.to_bits(), s.to_bits()));
            }
            assert!(samples.iter().any(|s| s.value != 0.0));
        }
    }
}
