//! Noise: Perlin's improved noise (2002) computed exactly as his Java reference code, its
//! analytic gradient, fractal sums, and Worley cellular noise. `docs/textures.md` gives each
//! algorithm precisely enough to port bit for bit.

use crate::math::floor;
use glam::DVec3;

/// The permutation table of Perlin's reference implementation (a permutation of 0..=255; the
/// reference code doubles it to 512 entries, which is `PERMUTATION[i & 255]`).
pub const PERMUTATION: [u8; 256] = [
    151, 160, 137, 91, 90, 15, 131, 13, 201, 95, 96, 53, 194, 233, 7, 225, 140, 36, 103, 30, 69, 142, 8, 99,
    37, 240, 21, 10, 23, 190, 6, 148, 247, 120, 234, 75, 0, 26, 197, 62, 94, 252, 219, 203, 117, 35, 11, 32,
    57, 177, 33, 88, 237, 149, 56, 87, 174, 20, 125, 136, 171, 168, 68, 175, 74, 165, 71, 134, 139, 48, 27,
    166, 77, 146, 158, 231, 83, 111, 229, 122, 60, 211, 133, 230, 220, 105, 92, 41, 55, 46, 245, 40, 244,
    102, 143, 54, 65, 25, 63, 161, 1, 216, 80, 73, 209, 76, 132, 187, 208, 89, 18, 169, 200, 196, 135, 130,
    116, 188, 159, 86, 164, 100, 109, 198, 173, 186, 3, 64, 52, 217, 226, 250, 124, 123, 5, 202, 38, 147,
    118, 126, 255, 82, 85, 212, 207, 206, 59, 227, 47, 16, 58, 17, 182, 189, 28, 42, 223, 183, 170, 213, 119,
    248, 152, 2, 44, 154, 163, 70, 221, 153, 101, 155, 167, 43, 172, 9, 129, 22, 39, 253, 19, 98, 108, 110,
    79, 113, 224, 232, 178, 185, 112, 104, 218, 246, 97, 228, 251, 34, 242, 193, 238, 210, 144, 12, 191, 179,
    162, 241, 81, 51, 145, 235, 249, 14, 239, 107, 49, 192, 214, 31, 181, 199, 106, 157, 184, 84, 204, 176,
    115, 121, 50, 45, 127, 4, 150, 254, 138, 236, 205, 93, 222, 114, 67, 29, 24, 72, 243, 141, 128, 195, 78,
    66, 215, 61, 156, 180,
];

/// `p[i]` of the reference code (`i < 512`).
#[inline]
fn perm(i: usize) -> usize {
    usize::from(PERMUTATION[i & 255])
}

#[inline]
fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// `d fade / dt = 30 t² (t − 1)²`.
#[inline]
fn fade_deriv(t: f64) -> f64 {
    let s = t * (t - 1.0);
    30.0 * s * s
}

#[inline]
fn lerp(t: f64, a: f64, b: f64) -> f64 {
    a + t * (b - a)
}

#[inline]
fn grad(hash: usize, x: f64, y: f64, z: f64) -> f64 {
    let h = hash & 15;
    let u = if h < 8 { x } else { y };
    let v = if h < 4 {
        y
    } else if h == 12 || h == 14 {
        x
    } else {
        z
    };
    (if h & 1 == 0 { u } else { -u }) + (if h & 2 == 0 { v } else { -v })
}

/// Java's `(int) Math.floor(v) & 255`: Rust's `as i32` saturates like Java's cast (NaN → 0).
#[inline]
fn cell(v: f64) -> usize {
    (floor(v) as i32 & 255) as usize
}

/// Perlin's improved noise at `(x, y, z)`, bit for bit as his 2002 Java reference code. Zero at
/// every integer lattice point, periodic with period 256 on each axis, in about -1..1.
#[must_use]
pub fn noise3(x: f64, y: f64, z: f64) -> f64 {
    let (xi, yi, zi) = (cell(x), cell(y), cell(z));
    let x = x - floor(x);
    let y = y - floor(y);
    let z = z - floor(z);
    let (u, v, w) = (fade(x), fade(y), fade(z));
    let a = perm(xi) + yi;
    let aa = perm(a) + zi;
    let ab = perm(a + 1) + zi;
    let b = perm(xi + 1) + yi;
    let ba = perm(b) + zi;
    let bb = perm(b + 1) + zi;
    lerp(
        w,
        lerp(
            v,
            lerp(u, grad(perm(aa), x, y, z), grad(perm(ba), x - 1.0, y, z)),
            lerp(u, grad(perm(ab), x, y - 1.0, z), grad(perm(bb), x - 1.0, y - 1.0, z)),
        ),
        lerp(
            v,
            lerp(u, grad(perm(aa + 1), x, y, z - 1.0), grad(perm(ba + 1), x - 1.0, y, z - 1.0)),
            lerp(u, grad(perm(ab + 1), x, y - 1.0, z - 1.0), grad(perm(bb + 1), x - 1.0, y - 1.0, z - 1.0)),
        ),
    )
}

/// [`noise3`] of a point.
#[must_use]
pub fn noise(p: DVec3) -> f64 {
    noise3(p.x, p.y, p.z)
}

/// A value with its gradient (forward-mode derivative).
#[derive(Clone, Copy)]
struct Dual {
    v: f64,
    d: DVec3,
}

/// Improved noise and its analytic gradient. The value is bit-identical to [`noise`].
///
/// Forward-mode derivatives through the reference code's lerps, written out per axis: each
/// level of lerps has a weight that depends on one coordinate only, so the other two
/// components skip its (zero) derivative term (the same bits as the full dual arithmetic,
/// up to the sign of a zero), and the corners' gradient vectors come from a table.
#[must_use]
pub fn noise_gradient(p: DVec3) -> (f64, DVec3) {
    let (xi, yi, zi) = (cell(p.x), cell(p.y), cell(p.z));
    let x = p.x - floor(p.x);
    let y = p.y - floor(p.y);
    let z = p.z - floor(p.z);
    let (u, v, w) = (fade(x), fade(y), fade(z));
    let (du, dv, dw) = (fade_deriv(x), fade_deriv(y), fade_deriv(z));
    let a = perm(xi) + yi;
    let aa = perm(a) + zi;
    let ab = perm(a + 1) + zi;
    let b = perm(xi + 1) + yi;
    let ba = perm(b) + zi;
    let bb = perm(b + 1) + zi;
    let corner = |h: usize, x: f64, y: f64, z: f64| Dual { v: grad(h, x, y, z), d: GRAD_VECTORS[h & 15] };
    // `dlerp` with the weight's derivative along axis `K` only.
    #[inline(always)]
    fn along<const K: usize>(t: f64, dt: f64, a: Dual, b: Dual) -> Dual {
        let s = b.v - a.v;
        let (ad, bd) = (a.d.to_array(), b.d.to_array());
        let c = |k: usize| {
            if k == K {
                ad[k] + dt * s + t * (bd[k] - ad[k])
            } else {
                ad[k] + t * (bd[k] - ad[k])
            }
        };
        Dual { v: a.v + t * s, d: DVec3::new(c(0), c(1), c(2)) }
    }
    let lx = |a: Dual, b: Dual| along::<0>(u, du, a, b);
    let ly = |a: Dual, b: Dual| along::<1>(v, dv, a, b);
    let lz = |a: Dual, b: Dual| along::<2>(w, dw, a, b);
    let r = lz(
        ly(
            lx(corner(perm(aa), x, y, z), corner(perm(ba), x - 1.0, y, z)),
            lx(corner(perm(ab), x, y - 1.0, z), corner(perm(bb), x - 1.0, y - 1.0, z)),
        ),
        ly(
            lx(corner(perm(aa + 1), x, y, z - 1.0), corner(perm(ba + 1), x - 1.0, y, z - 1.0)),
            lx(corner(perm(ab + 1), x, y - 1.0, z - 1.0), corner(perm(bb + 1), x - 1.0, y - 1.0, z - 1.0)),
        ),
    );
    (r.v, r.d)
}

/// The gradient vector that [`grad`] takes the dot product with, for every `hash & 15`.
const GRAD_VECTORS: [DVec3; 16] = {
    let mut t = [DVec3::ZERO; 16];
    let mut h = 0;
    while h < 16 {
        let (mut u, mut v) = ([0.0f64; 3], [0.0f64; 3]);
        u[if h < 8 { 0 } else { 1 }] = if h & 1 == 0 { 1.0 } else { -1.0 };
        v[if h < 4 {
            1
        } else if h == 12 || h == 14 {
            0
        } else {
            2
        }] = if h & 2 == 0 { 1.0 } else { -1.0 };
        t[h] = DVec3::new(u[0] + v[0], u[1] + v[1], u[2] + v[2]);
        h += 1;
    }
    t
};

/// Parameters of a fractal sum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Octaves {
    /// Number of noise terms, 1..=16.
    pub octaves: u32,
    /// Frequency ratio between successive terms (usually 2).
    pub lacunarity: f64,
    /// Amplitude ratio between successive terms (usually 0.5).
    pub gain: f64,
}

impl Default for Octaves {
    fn default() -> Self {
        Octaves { octaves: 4, lacunarity: 2.0, gain: 0.5 }
    }
}

/// Fractal sum `Σ aᵢ·noise(fᵢ·p) / Σ aᵢ` with `a₀ = 1, f₀ = 1, aᵢ₊₁ = gain·aᵢ,
/// fᵢ₊₁ = lacunarity·fᵢ`: in about -1..1 (never outside the range of `noise`).
#[must_use]
pub fn fbm(p: DVec3, o: Octaves) -> f64 {
    fractal(p, o, noise)
}

/// Turbulence `Σ aᵢ·|noise(fᵢ·p)| / Σ aᵢ` (as [`fbm`] with absolute values): in 0..1.
#[must_use]
pub fn turbulence(p: DVec3, o: Octaves) -> f64 {
    fractal(p, o, |q| noise(q).abs())
}

#[inline]
fn fractal(p: DVec3, o: Octaves, term: impl Fn(DVec3) -> f64) -> f64 {
    let (mut sum, mut norm, mut amp, mut freq) = (0.0, 0.0, 1.0, 1.0);
    for _ in 0..o.octaves {
        sum += amp * term(p * freq);
        norm += amp;
        amp *= o.gain;
        freq *= o.lacunarity;
    }
    sum / norm
}

/// [`fbm`] (`abs = false`) or [`turbulence`] (`abs = true`) with its analytic gradient
/// (turbulence's is one-sided where a term crosses zero). The value is bit-identical.
#[must_use]
pub fn fractal_gradient(p: DVec3, o: Octaves, abs: bool) -> (f64, DVec3) {
    let (mut sum, mut norm, mut amp, mut freq) = (0.0, 0.0, 1.0, 1.0);
    let mut g = DVec3::ZERO;
    for _ in 0..o.octaves {
        let (mut n, mut dn) = noise_gradient(p * freq);
        if abs && n < 0.0 {
            n = -n;
            dn = -dn;
        }
        sum += amp * n;
        g += (amp * freq) * dn;
        norm += amp;
        amp *= o.gain;
        freq *= o.lacunarity;
    }
    (sum / norm, g / norm)
}

/// Chris Wellons' `lowbias32` integer hash (public domain).
#[inline]
#[must_use]
pub fn hash32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Hash of an integer lattice cell and a seed:
/// `hash32(x ^ hash32(y ^ hash32(z ^ hash32(seed))))` on the two's-complement bits.
#[inline]
#[must_use]
pub fn hash_cell(x: i32, y: i32, z: i32, seed: u32) -> u32 {
    hash32(x as u32 ^ hash32(y as u32 ^ hash32(z as u32 ^ hash32(seed))))
}

/// A hash mapped to `[0, 1)`: its top 24 bits over 2²⁴.
#[inline]
#[must_use]
pub fn unit(h: u32) -> f64 {
    f64::from(h >> 8) / 16_777_216.0
}

/// Distances to the nearest feature points of Worley's cellular noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Worley {
    /// Distance to the nearest feature point.
    pub f1: f64,
    /// Distance to the second nearest.
    pub f2: f64,
    /// [`hash_cell`] of the nearest feature point's cell: identifies the cell.
    pub id: u32,
}

/// Worley (Voronoi) noise: one feature point per unit cell `c` (integer corner), at
/// `c + 0.5 + jitter·(r − 0.5)` where `r = (unit(h₁), unit(h₂), unit(h₃))`, `h₁ = hash32(h)`,
/// `h₂ = hash32(h₁)`, `h₃ = hash32(h₂)` and `h = hash_cell(c, seed)`. The 27 cells around the
/// point's own are searched, which finds F1 exactly and F2 exactly except in rare
/// configurations when `jitter` is near 1.
#[must_use]
pub fn worley(p: DVec3, jitter: f64, seed: u32) -> Worley {
    let base = DVec3::new(floor(p.x), floor(p.y), floor(p.z));
    let (bx, by, bz) = (base.x as i32, base.y as i32, base.z as i32);
    let (mut d1, mut d2, mut id) = (f64::INFINITY, f64::INFINITY, 0u32);
    for dz in -1..=1 {
        for dy in -1..=1 {
            for dx in -1..=1 {
                let (cx, cy, cz) = (bx.wrapping_add(dx), by.wrapping_add(dy), bz.wrapping_add(dz));
                let h = hash_cell(cx, cy, cz, seed);
                let h1 = hash32(h);
                let h2 = hash32(h1);
                let h3 = hash32(h2);
                let r = DVec3::new(unit(h1), unit(h2), unit(h3));
                let c = base + DVec3::new(f64::from(dx), f64::from(dy), f64::from(dz));
                let feature = c + 0.5 + jitter * (r - 0.5);
                let d = p.distance_squared(feature);
                if d < d1 {
                    d2 = d1;
                    d1 = d;
                    id = h;
                } else if d < d2 {
                    d2 = d;
                }
            }
        }
    }
    Worley { f1: d1.sqrt(), f2: d2.sqrt(), id }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The full dual-number version that `noise_gradient` writes out per axis (and a
    /// branching `grad_vector`): the reference it must match.
    fn reference_gradient(p: DVec3) -> (f64, DVec3) {
        fn grad_vector(hash: usize) -> DVec3 {
            let h = hash & 15;
            let u = if h < 8 { DVec3::X } else { DVec3::Y };
            let v = if h < 4 {
                DVec3::Y
            } else if h == 12 || h == 14 {
                DVec3::X
            } else {
                DVec3::Z
            };
            (if h & 1 == 0 { u } else { -u }) + (if h & 2 == 0 { v } else { -v })
        }
        fn dlerp(t: Dual, a: Dual, b: Dual) -> Dual {
            Dual { v: a.v + t.v * (b.v - a.v), d: a.d + t.d * (b.v - a.v) + t.v * (b.d - a.d) }
        }
        let dgrad = |h: usize, x: f64, y: f64, z: f64| Dual { v: grad(h, x, y, z), d: grad_vector(h) };
        let (xi, yi, zi) = (cell(p.x), cell(p.y), cell(p.z));
        let (x, y, z) = (p.x - p.x.floor(), p.y - p.y.floor(), p.z - p.z.floor());
        let u = Dual { v: fade(x), d: DVec3::new(fade_deriv(x), 0.0, 0.0) };
        let v = Dual { v: fade(y), d: DVec3::new(0.0, fade_deriv(y), 0.0) };
        let w = Dual { v: fade(z), d: DVec3::new(0.0, 0.0, fade_deriv(z)) };
        let a = perm(xi) + yi;
        let (aa, ab) = (perm(a) + zi, perm(a + 1) + zi);
        let b = perm(xi + 1) + yi;
        let (ba, bb) = (perm(b) + zi, perm(b + 1) + zi);
        let r = dlerp(
            w,
            dlerp(
                v,
                dlerp(u, dgrad(perm(aa), x, y, z), dgrad(perm(ba), x - 1.0, y, z)),
                dlerp(u, dgrad(perm(ab), x, y - 1.0, z), dgrad(perm(bb), x - 1.0, y - 1.0, z)),
            ),
            dlerp(
                v,
                dlerp(u, dgrad(perm(aa + 1), x, y, z - 1.0), dgrad(perm(ba + 1), x - 1.0, y, z - 1.0)),
                dlerp(
                    u,
                    dgrad(perm(ab + 1), x, y - 1.0, z - 1.0),
                    dgrad(perm(bb + 1), x - 1.0, y - 1.0, z - 1.0),
                ),
            ),
        );
        (r.v, r.d)
    }

    #[test]
    fn noise_gradient_is_the_dual_numbers_bit_for_bit() {
        // Up to the sign of a zero (`==` on f64 ignores it).
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 600.0 - 300.0
        };
        for _ in 0..20_000 {
            let p = DVec3::new(next(), next(), next());
            let (v, g) = noise_gradient(p);
            let (rv, rg) = reference_gradient(p);
            assert!(v.to_bits() == rv.to_bits() && v == noise(p), "{p}: {v} vs {rv}");
            assert!(g == rg, "{p}: {g} vs {rg}");
        }
        for p in
            [DVec3::ZERO, DVec3::splat(0.5), DVec3::new(1.0, -2.0, 3.0), DVec3::new(255.999, 0.001, -0.5)]
        {
            assert_eq!(noise_gradient(p).1, reference_gradient(p).1, "{p}");
        }
    }

    #[test]
    fn permutation_is_a_permutation() {
        let mut seen = [false; 256];
        for &v in &PERMUTATION {
            assert!(!seen[usize::from(v)]);
            seen[usize::from(v)] = true;
        }
    }

    #[test]
    #[allow(clippy::approx_constant)] // 3.14 is the reference's own test point, not π
    fn perlin_reference_value() {
        // The value Perlin's reference Java prints for noise(3.14, 42, 7).
        assert_eq!(noise3(3.14, 42.0, 7.0), 0.136_919_958_784_000_12);
    }

    #[test]
    fn gradient_value_matches_and_derivative_matches_differences() {
        let h = 1e-6;
        for i in 0..200 {
            let p = DVec3::new(i as f64 * 0.173 - 7.1, i as f64 * 0.311 + 0.05, -(i as f64) * 0.097 + 3.3);
            let (v, g) = noise_gradient(p);
            assert_eq!(v.to_bits(), noise(p).to_bits());
            for a in 0..3 {
                let e = DVec3::AXES[a] * h;
                let fd = (noise(p + e) - noise(p - e)) / (2.0 * h);
                assert!((fd - g[a]).abs() < 1e-5, "{p} axis {a}: {fd} vs {}", g[a]);
            }
        }
    }

    #[test]
    fn fractal_gradient_values_match() {
        let o = Octaves { octaves: 5, lacunarity: 2.1, gain: 0.45 };
        let p = DVec3::new(0.3, -1.2, 4.5);
        assert_eq!(fractal_gradient(p, o, false).0.to_bits(), fbm(p, o).to_bits());
        assert_eq!(fractal_gradient(p, o, true).0.to_bits(), turbulence(p, o).to_bits());
    }

    #[test]
    fn worley_at_feature_point_is_zero() {
        // The feature point of cell (2, -1, 0) with jitter 0 is the cell centre.
        let w = worley(DVec3::new(2.5, -0.5, 0.5), 0.0, 7);
        assert!(w.f1 < 1e-12 && (w.f2 - 1.0).abs() < 1e-12);
        assert_eq!(w.id, hash_cell(2, -1, 0, 7));
    }
}
