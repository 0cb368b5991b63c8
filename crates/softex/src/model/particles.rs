//! Particles as keys: each particle's texture frame, the rotation of its neighbourhood from
//! its rest positions to now, so that `<f,h,c>` stays on the material as it moves.
//!
//! A particle has a position now (`x_i`) and a rest position (`r_i`). Its map is
//! `fhc = Q_iᵀ·(P − x_i) + r_i`: at rest (`Q_i = I`, `x_i = r_i`) it is the world position, and
//! when the material around the particle has turned by `Q_i`, so does its texture. `Q_i` is the
//! rotation part (polar decomposition) of `A_i = Σ_j w_ij (x_j − x_i)(r_j − r_i)ᵀ` over the
//! neighbours within the particle's radius both now and at rest, `w_ij = (1 − d²/R²)²` with `d`
//! measured now: for a
//! rigid motion `x = Q·r + t`, `A_i = Q·S_i` with `S_i` symmetric, so `Q_i = Q` (to rounding) and
//! every attached point keeps its `<f,h,c>`. Fewer than three neighbours spanning 3-D, or a
//! neighbourhood turned inside out (`det A_i ≤ 0`), give `Q_i = I` (translation only).

use glam::{DMat3, DVec3};

use crate::math::hash::FxMap;

/// `Q_i` for every particle (see the module docs); all identity where `now == rest` exactly.
#[must_use]
pub fn particle_rotations(now: &[DVec3], rest: &[DVec3], radius: &dyn Fn(usize) -> f64) -> Vec<DMat3> {
    assert_eq!(now.len(), rest.len(), "one rest position per particle");
    if now == rest {
        return vec![DMat3::IDENTITY; now.len()];
    }
    let rmax = (0..now.len()).map(radius).fold(0.0f64, f64::max);
    if !(rmax > 0.0 && rmax.is_finite()) {
        return vec![DMat3::IDENTITY; now.len()];
    }
    // A hash grid of cell `rmax` over the current positions; cells list particles in index order.
    let cell_of = |p: DVec3| -> [i64; 3] { (p / rmax).floor().to_array().map(|v| v as i64) };
    let key = |c: [i64; 3]| -> u64 {
        (c[0] as u64 & 0x1f_ffff) | ((c[1] as u64 & 0x1f_ffff) << 21) | ((c[2] as u64 & 0x1f_ffff) << 42)
    };
    let mut order: Vec<(u64, u32)> =
        now.iter().enumerate().map(|(i, &p)| (key(cell_of(p)), i as u32)).collect();
    order.sort_unstable();
    let mut cells: FxMap<u64, (u32, u32)> = FxMap::default();
    let mut s = 0;
    while s < order.len() {
        let mut e = s;
        while e < order.len() && order[e].0 == order[s].0 {
            e += 1;
        }
        cells.insert(order[s].0, (s as u32, e as u32));
        s = e;
    }
    (0..now.len())
        .map(|i| {
            let (xi, ri, r) = (now[i], rest[i], radius(i));
            let c = cell_of(xi);
            let mut a = DMat3::ZERO;
            let mut n = 0;
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let Some(&(s, e)) = cells.get(&key([c[0] + dx, c[1] + dy, c[2] + dz])) else {
                            continue;
                        };
                        for &(_, j) in &order[s as usize..e as usize] {
                            let j = j as usize;
                            let d = now[j] - xi;
                            let u = d.length_squared() / (r * r);
                            if j == i || u >= 1.0 {
                                continue;
                            }
                            let q = rest[j] - ri;
                            // Neighbours at rest too: a particle that appeared later (its
                            // rest elsewhere) does not turn the others.
                            if q.length_squared() >= r * r {
                                continue;
                            }
                            let w = (1.0 - u) * (1.0 - u);
                            a += DMat3::from_cols(d * q.x, d * q.y, d * q.z) * w;
                            n += 1;
                        }
                    }
                }
            }
            if n < 3 {
                DMat3::IDENTITY
            } else {
                polar_rotation(a).unwrap_or(DMat3::IDENTITY)
            }
        })
        .collect()
}

/// The rotation `Q` of the polar decomposition `A = Q·S` (Higham's scaled Newton iteration),
/// or `None` when `A` is singular or reflects (`det A ≤ 0`, relative to its size).
fn polar_rotation(a: DMat3) -> Option<DMat3> {
    let norm =
        |m: DMat3| (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt();
    let size = norm(a);
    if !(size > 0.0 && size.is_finite()) || a.determinant() <= 1e-9 * size * size * size {
        return None;
    }
    let mut x = a;
    for _ in 0..60 {
        let inv_t = x.inverse().transpose();
        let g = (norm(inv_t) / norm(x)).sqrt();
        let next = (x * g + inv_t * (1.0 / g)) * 0.5;
        let change = norm(next - x);
        x = next;
        if change <= 1e-15 {
            break;
        }
    }
    // A few unscaled steps: the scaled iteration's last steps can stall a few ulps off.
    for _ in 0..2 {
        x = (x + x.inverse().transpose()) * 0.5;
    }
    (x.determinant() > 0.0 && x.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rigid_motion_gives_its_rotation_everywhere() {
        let q = DMat3::from_euler(glam::EulerRot::ZYX, 0.7, -0.4, 1.9);
        let t = DVec3::new(3.0, -1.0, 0.5);
        let mut rest = Vec::new();
        let mut s = 12345u64;
        for _ in 0..300 {
            let mut r = || {
                s = crate::math::hash::splitmix64(s);
                (s >> 11) as f64 / (1u64 << 53) as f64
            };
            rest.push(DVec3::new(r(), r(), r()));
        }
        let now: Vec<DVec3> = rest.iter().map(|&r| q * r + t).collect();
        let rots = particle_rotations(&now, &rest, &|_| 0.3);
        for m in rots {
            assert!((m - q).to_cols_array().iter().all(|d| d.abs() < 1e-12), "{m:?} vs {q:?}");
        }
        assert!(particle_rotations(&rest, &rest, &|_| 0.3).iter().all(|m| *m == DMat3::IDENTITY));
    }

    #[test]
    fn lonely_or_flat_neighbourhoods_keep_the_identity() {
        let rest = vec![DVec3::ZERO, DVec3::X, DVec3::new(2.0, 0.0, 0.0)];
        let now: Vec<DVec3> = rest.iter().map(|&r| r + DVec3::Y).collect();
        assert!(particle_rotations(&now, &rest, &|_| 1.5).iter().all(|m| *m == DMat3::IDENTITY));
    }
}
