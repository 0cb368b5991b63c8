//! The compiled field: `F(P) = Σ Q_i(P)`, its analytic gradient, and the `<f,h,c>` blend.

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::{Kernel, KeyIndex, KeyShape, Model};
use crate::math::Aabb;
use crate::texspace::{FhcMap, TextureSpaceMode};

mod batch;

/// Everything known about the field at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// `F(P)`.
    pub value: f64,
    /// `∇F(P)`, analytic.
    pub gradient: DVec3,
    /// `<f,h,c>`; `None` where it is undefined (in `"keys"` mode: no key contributes positively).
    pub fhc: Option<DVec3>,
}

/// A regular lattice of sample points: point `(i, j, k)` is `origin + (i, j, k) ⊙ spacing`,
/// stored at `i + nx·(j + ny·k)` (x fastest).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    /// World position of point (0, 0, 0).
    pub origin: DVec3,
    /// Distance between neighbouring points along x, y, z.
    pub spacing: DVec3,
    /// Number of points along x, y, z.
    pub dims: [usize; 3],
}

impl GridSpec {
    /// `n³` points spanning `bounds` corner to corner (`n >= 2`).
    #[must_use]
    pub fn spanning(bounds: Aabb, n: usize) -> GridSpec {
        let n = n.max(2);
        GridSpec { origin: bounds.min, spacing: bounds.size() / (n - 1) as f64, dims: [n; 3] }
    }

    /// Total number of points.
    #[must_use]
    pub fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// True when the lattice has no point.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// World position of lattice point `(i, j, k)`.
    #[must_use]
    pub fn point(&self, i: usize, j: usize, k: usize) -> DVec3 {
        self.origin + DVec3::new(i as f64, j as f64, k as f64) * self.spacing
    }
}

/// How a key's `<f,h,c>` is computed from a world point.
#[derive(Debug, Clone)]
enum KeyFhc {
    /// Affine map folded with the key's rotation: `fhc = m·(P − center) + b`.
    World(DMat3, DVec3),
    /// The same with `m` exactly the identity (an unrotated key with the default texture
    /// space, the common case): `fhc = (P − center) + b`, without the product.
    Offset(DVec3),
    /// General map of the texture frame's coordinates `t = m·(P − center)`.
    Local(Box<FhcMap>, DMat3),
}

/// A key prepared for evaluation: its support is the unit ball of `q = m·(P − center)`
/// (less the clamped segment part along x).
///
/// Laid out for point queries, which visit keys in no particular order: what locating and
/// weighting an unrotated key needs fills its first 64-byte line.
#[derive(Debug, Clone)]
#[repr(C, align(64))]
struct CompiledKey {
    kernel: Kernel,
    /// `m` is diagonal (an unrotated key): `q = diag ⊙ (P − centre)`.
    aligned: bool,
    strength: f64,
    center: DVec3,
    /// The diagonal of `m`.
    diag: DVec3,
    /// Half segment length in `q` units (0 for a point key).
    half: f64,
    /// `diag(1/(R·axes)) · key_from_world`.
    m: DMat3,
    fhc: KeyFhc,
    /// `R·axes`: recovers local coordinates as `scale ⊙ q`.
    scale: DVec3,
    bounds: Aabb,
}

impl CompiledKey {
    /// `(u, q_clamped)` at `p`: `u = |q_clamped|²` is `(d/R)²`.
    #[inline(always)]
    fn locate(&self, p: DVec3) -> (f64, DVec3) {
        let d = p - self.center;
        // The diagonal product is the full one less its exact zero terms.
        let q = if self.aligned { self.diagonal() * d } else { self.m * d };
        let qc = DVec3::new(q.x - q.x.clamp(-self.half, self.half), q.y, q.z);
        (qc.length_squared(), qc)
    }

    #[inline(always)]
    fn diagonal(&self) -> DVec3 {
        self.diag
    }

    /// `∂u/∂P / 2 = mᵀ·q_clamped`.
    #[inline(always)]
    fn half_du(&self, qc: DVec3) -> DVec3 {
        if self.aligned {
            self.diagonal() * qc
        } else {
            self.m.transpose() * qc
        }
    }

    #[inline(always)]
    fn fhc(&self, p: DVec3) -> DVec3 {
        match &self.fhc {
            KeyFhc::World(m, b) => *m * (p - self.center) + *b,
            KeyFhc::Offset(b) => (p - self.center) + *b,
            KeyFhc::Local(map, m) => map.eval(*m * (p - self.center)),
        }
    }
}

/// The compiled, indexed field of a [`Model`]. Cheap to share between threads.
///
/// Guarantees: every query touches only the keys whose support box contains the point (through
/// [`KeyIndex`]); contributions are summed in key order, so results do not depend on threads.
#[derive(Debug, Clone)]
pub struct Field {
    keys: Vec<CompiledKey>,
    index: KeyIndex,
    magic: f64,
    mode: TextureSpaceMode,
    centroid: DVec3,
    bounds: Aabb,
}

impl Field {
    /// Compile `model`. Assumes it is valid (see [`Model::validate`]).
    #[must_use]
    pub fn new(model: &Model) -> Field {
        let keys: Vec<CompiledKey> = model
            .keys
            .iter()
            .map(|k| {
                let world_from_key = k.world_from_key();
                let key_from_world = world_from_key.transpose();
                let scale = k.axes * k.radius;
                let m = DMat3::from_diagonal(scale.recip()) * key_from_world;
                let texture_from_world = k.world_from_texture().transpose();
                let fhc = match k.fhc.affine() {
                    // fhc = (A·Tᵀ)·(P − c) + b; an identity A keeps Tᵀ exactly.
                    Some((a, b)) => match a * texture_from_world {
                        m if m == DMat3::IDENTITY => KeyFhc::Offset(b),
                        m => KeyFhc::World(m, b),
                    },
                    None => KeyFhc::Local(Box::new(k.fhc.clone()), texture_from_world),
                };
                let half = match k.shape {
                    KeyShape::Point => 0.0,
                    KeyShape::Segment { length } => 0.5 * length / scale.x,
                };
                let aligned = m.x_axis.y == 0.0
                    && m.x_axis.z == 0.0
                    && m.y_axis.x == 0.0
                    && m.y_axis.z == 0.0
                    && m.z_axis.x == 0.0
                    && m.z_axis.y == 0.0;
                CompiledKey {
                    aligned,
                    diag: DVec3::new(m.x_axis.x, m.y_axis.y, m.z_axis.z),
                    center: k.position,
                    m,
                    scale,
                    half,
                    strength: k.strength,
                    kernel: k.kernel,
                    fhc,
                    bounds: k.support_bounds(),
                }
            })
            .collect();
        let boxes: Vec<Aabb> = keys.iter().map(|k| k.bounds).collect();
        Field {
            index: KeyIndex::new(&boxes),
            bounds: boxes.iter().fold(Aabb::EMPTY, |b, k| b.union(k)),
            keys,
            magic: model.magic,
            mode: model.texture_space,
            centroid: model.centroid(),
        }
    }

    /// The iso-value.
    #[must_use]
    pub fn magic(&self) -> f64 {
        self.magic
    }

    /// The texture-space mode.
    #[must_use]
    pub fn texture_space(&self) -> TextureSpaceMode {
        self.mode
    }

    /// Number of keys.
    #[must_use]
    pub fn key_count(&self) -> usize {
        self.keys.len()
    }

    /// Union of the keys' support boxes: `F = 0` outside.
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// The spatial index.
    #[must_use]
    pub fn index(&self) -> &KeyIndex {
        &self.index
    }

    /// `F(p)`.
    #[inline]
    #[must_use]
    pub fn value(&self, p: DVec3) -> f64 {
        let mut sum = 0.0;
        for &i in self.index.candidates(p) {
            let k = &self.keys[i as usize];
            let (u, _) = k.locate(p);
            if u < 1.0 {
                sum += k.strength * k.kernel.value_sq(u);
            }
        }
        sum
    }

    /// `(F(p), ∇F(p))`.
    #[inline]
    #[must_use]
    pub fn value_gradient(&self, p: DVec3) -> (f64, DVec3) {
        let mut sum = 0.0;
        let mut grad = DVec3::ZERO;
        for &i in self.index.candidates(p) {
            let k = &self.keys[i as usize];
            let (u, qc) = k.locate(p);
            if u < 1.0 {
                let (kv, ku) = k.kernel.value_deriv_sq(u);
                sum += k.strength * kv;
                // ∂u/∂P = 2·mᵀ·q_clamped
                grad += (2.0 * k.strength * ku) * (k.m.transpose() * qc);
            }
        }
        (sum, grad)
    }

    /// `<f,h,c>` at `p`, or `None` where it is undefined: in `"keys"` mode, where no key has a
    /// positive contribution (outside every positive key's support). `"world"` and
    /// `"centroid"` modes are defined everywhere.
    #[must_use]
    pub fn fhc(&self, p: DVec3) -> Option<DVec3> {
        self.sample(p).fhc
    }

    /// Value, gradient and `<f,h,c>` in one pass over the keys.
    #[must_use]
    pub fn sample(&self, p: DVec3) -> Sample {
        let mut sum = 0.0;
        let mut grad = DVec3::ZERO;
        let mut weight = 0.0;
        let mut fhc = DVec3::ZERO;
        let mut contributors = 0u32;
        let mut single = DVec3::ZERO;
        let keys_mode = self.mode == TextureSpaceMode::Keys;
        for &i in self.index.candidates(p) {
            let k = &self.keys[i as usize];
            let (u, qc) = k.locate(p);
            if u < 1.0 {
                let (kv, ku) = k.kernel.value_deriv_sq(u);
                let contribution = k.strength * kv;
                sum += contribution;
                grad += (2.0 * k.strength * ku) * (k.m.transpose() * qc);
                if keys_mode && contribution > 0.0 {
                    let v = k.fhc(p);
                    // A lone contributor's coordinates are returned exactly, not as (Q·v)/Q.
                    if contributors == 0 {
                        single = v;
                    }
                    fhc += contribution * v;
                    weight += contribution;
                    contributors += 1;
                }
            }
        }
        let fhc = match self.mode {
            TextureSpaceMode::Keys if contributors == 1 => Some(single),
            TextureSpaceMode::Keys => (weight > 0.0).then(|| fhc / weight),
            TextureSpaceMode::World => Some(p),
            TextureSpaceMode::Centroid => Some(p - self.centroid),
        };
        Sample { value: sum, gradient: grad, fhc }
    }

    /// `F(p)` summing over every key, without the index (a reference for tests and benchmarks).
    #[must_use]
    pub fn value_brute_force(&self, p: DVec3) -> f64 {
        let mut sum = 0.0;
        for k in &self.keys {
            let (u, _) = k.locate(p);
            if u < 1.0 {
                sum += k.strength * k.kernel.value_sq(u);
            }
        }
        sum
    }

    /// `F` at many points, in parallel: `out[i] = F(points[i])`.
    ///
    /// # Panics
    /// If `out.len() != points.len()`.
    pub fn values(&self, points: &[DVec3], out: &mut [f64]) {
        assert_eq!(points.len(), out.len(), "one output per point");
        out.par_chunks_mut(4096).zip(points.par_chunks(4096)).for_each(|(o, p)| {
            for (o, p) in o.iter_mut().zip(p) {
                *o = self.value(*p);
            }
        });
    }

    /// `F` on every point of `grid`, in parallel, into the caller's buffer (`x` fastest).
    ///
    /// Each key is splatted over the exact span of each lattice row that its support crosses,
    /// so the cost is the number of (point, key) pairs inside supports plus one write per point.
    /// Values agree with [`Field::value`] to rounding, summed in key order: each row is expanded
    /// as a quadratic from its first point, so the difference grows with the row's distance from
    /// the key (measured: at most 5e-13 with R = 0.05 on a 256³ lattice of the unit cube, 1e-14
    /// with R = 0.2).
    ///
    /// # Panics
    /// If `out.len() != grid.len()`.
    pub fn sample_grid(&self, grid: &GridSpec, out: &mut [f64]) {
        assert_eq!(out.len(), grid.len(), "one output per lattice point");
        let [nx, ny, nz] = grid.dims;
        if out.is_empty() {
            return;
        }
        // Lattice index range of each key's support box along each axis.
        let ranges: Vec<Option<[(usize, usize); 3]>> =
            self.keys.iter().map(|k| lattice_range(grid, &k.bounds)).collect();
        // Keys overlapping each z slice, in key order.
        let mut per_slice: Vec<Vec<u32>> = vec![Vec::new(); nz];
        for (i, r) in ranges.iter().enumerate() {
            if let Some(r) = r {
                for slice in &mut per_slice[r[2].0..=r[2].1] {
                    slice.push(i as u32);
                }
            }
        }
        out.par_chunks_mut(nx * ny).enumerate().for_each(|(kz, slab)| {
            slab.fill(0.0);
            for &ki in &per_slice[kz] {
                let key = &self.keys[ki as usize];
                let r = ranges[ki as usize].expect("listed keys have a range");
                for j in r[1].0..=r[1].1 {
                    let row = &mut slab[j * nx..(j + 1) * nx];
                    splat_row(key, grid, j, kz, (r[0].0, r[0].1), row);
                }
            }
        });
    }
}

/// Inclusive lattice index ranges covered by `b`, or `None` if it misses the lattice.
fn lattice_range(grid: &GridSpec, b: &Aabb) -> Option<[(usize, usize); 3]> {
    let mut out = [(0, 0); 3];
    for (a, o) in out.iter_mut().enumerate() {
        let n = grid.dims[a];
        let lo = ((b.min[a] - grid.origin[a]) / grid.spacing[a]).ceil();
        let hi = ((b.max[a] - grid.origin[a]) / grid.spacing[a]).floor();
        // NaN bounds fail `lo <= hi` and miss the lattice too.
        if n == 0 || lo.partial_cmp(&hi).is_none_or(|o| o.is_gt()) || hi < 0.0 || lo > (n - 1) as f64 {
            return None;
        }
        *o = (lo.max(0.0) as usize, (hi as usize).min(n - 1));
    }
    Some(out)
}

/// Add one key's contribution to the points `i0..=i1` of lattice row `(j, k)`.
#[inline]
fn splat_row(key: &CompiledKey, grid: &GridSpec, j: usize, k: usize, span: (usize, usize), row: &mut [f64]) {
    // Along the row q(i) = a + i·b.
    let a = key.m * (grid.point(0, j, k) - key.center);
    let b = key.m.col(0) * grid.spacing.x;
    let s = key.strength;
    if key.half == 0.0 {
        // u(i) = |a|² + 2i(a·b) + i²|b|² is a quadratic: solve u < 1 for the exact span.
        let (aa, ab, bb) = (a.length_squared(), a.dot(b), b.length_squared());
        let disc = ab * ab - bb * (aa - 1.0);
        if disc <= 0.0 || bb <= 0.0 {
            return;
        }
        let root = disc.sqrt();
        let lo = ((-ab - root) / bb).ceil().max(span.0 as f64);
        let hi = ((-ab + root) / bb).floor().min(span.1 as f64);
        if lo.partial_cmp(&hi).is_none_or(|o| o.is_gt()) {
            return;
        }
        let (lo, hi) = (lo as usize, hi as usize);
        let (c0, c1) = (aa, 2.0 * ab);
        let row = &mut row[lo..=hi];
        macro_rules! splat {
            ($k:expr) => {
                for (n, o) in row.iter_mut().enumerate() {
                    let t = (lo + n) as f64;
                    let u = c0 + t * (c1 + t * bb);
                    let v = $k(u);
                    *o += if u < 1.0 { s * v } else { 0.0 };
                }
            };
        }
        match key.kernel {
            Kernel::Wyvill => splat!(|u: f64| 1.0 + u * (-22.0 / 9.0 + u * (17.0 / 9.0 - u * (4.0 / 9.0)))),
            Kernel::Soft => splat!(|u: f64| {
                let w = 1.0 - u;
                w * w * w
            }),
            Kernel::Povray => splat!(|u: f64| {
                let w = 1.0 - u;
                w * w
            }),
            other => splat!(|u: f64| other.value_sq(u)),
        }
    } else {
        for (i, o) in row.iter_mut().enumerate().take(span.1 + 1).skip(span.0) {
            let q = a + b * i as f64;
            let qx = q.x - q.x.clamp(-key.half, key.half);
            let u = qx * qx + q.y * q.y + q.z * q.z;
            if u < 1.0 {
                *o += s * key.kernel.value_sq(u);
            }
        }
    }
}

/// Conservative geometry of one key, for bounding the field over a region without evaluating it
/// (see [`Field::key_reach`]): every point `p` where the key contributes satisfies
/// `|p − center| < outer`, and its normalised distance `u = (d/R)²` satisfies
/// `(max(0, |p − center| − half_length) / max_scale)² <= u <= (|p − center| / min_scale)²`.
/// Since every kernel decreases with `u`, this bounds the contribution over any box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyReach {
    /// Centre of the key (midpoint of a segment key).
    pub center: DVec3,
    /// Peak contribution (negative keys subtract).
    pub strength: f64,
    /// Fall-off function.
    pub kernel: Kernel,
    /// Half the segment length in world units (0 for a point key).
    pub half_length: f64,
    /// `R · max(axes)`.
    pub max_scale: f64,
    /// `R · min(axes)`.
    pub min_scale: f64,
    /// `half_length + max_scale`: radius of a ball holding the whole support.
    pub outer: f64,
    /// The support's bounding box (as in [`super::Key::support_bounds`]).
    pub support: Aabb,
}

impl Field {
    /// Conservative geometry of key `i` (in model order), for bounds and seeding.
    ///
    /// # Panics
    /// If `i >= key_count()`.
    #[must_use]
    pub fn key_reach(&self, i: usize) -> KeyReach {
        let k = &self.keys[i];
        let half_length = k.half * k.scale.x;
        let max_scale = k.scale.max_element();
        KeyReach {
            center: k.center,
            strength: k.strength,
            kernel: k.kernel,
            half_length,
            max_scale,
            min_scale: k.scale.min_element(),
            outer: half_length + max_scale,
            support: k.bounds,
        }
    }

    /// [`Field::sample`] summed over the listed keys only.
    ///
    /// Bitwise equal to [`Field::sample`] when `keys` is ascending and holds every key whose
    /// support contains `p` (the others contribute exactly nothing).
    #[must_use]
    pub fn sample_with(&self, keys: &[u32], p: DVec3) -> Sample {
        let mut sum = 0.0;
        let mut grad = DVec3::ZERO;
        let mut weight = 0.0;
        let mut fhc = DVec3::ZERO;
        let mut contributors = 0u32;
        let mut single = DVec3::ZERO;
        let keys_mode = self.mode == TextureSpaceMode::Keys;
        // Branch-free over the keys (most listed keys do not reach `p`, unpredictably): a key
        // outside its support gets strength 0, so it adds exact zeros, and the sums are those
        // of `Field::sample` bit for bit.
        for &i in keys {
            let k = &self.keys[i as usize];
            let (u, qc) = k.locate(p);
            let (kv, ku) = k.kernel.value_deriv_sq_unchecked(u.min(1.0));
            let s = if u < 1.0 { k.strength } else { 0.0 };
            let contribution = s * kv;
            sum += contribution;
            grad += (2.0 * s * ku) * k.half_du(qc);
            if keys_mode {
                let positive = contribution > 0.0;
                let v = match &k.fhc {
                    // Cheap enough to compute for every key; weighted by 0 where it does not count.
                    KeyFhc::World(m, b) => *m * (p - k.center) + *b,
                    KeyFhc::Offset(b) => (p - k.center) + *b,
                    KeyFhc::Local(..) if positive => k.fhc(p),
                    KeyFhc::Local(..) => DVec3::ZERO,
                };
                let w = if positive { contribution } else { 0.0 };
                single = if positive && contributors == 0 { v } else { single };
                fhc += w * v;
                weight += w;
                contributors += u32::from(positive);
            }
        }
        let fhc = match self.mode {
            TextureSpaceMode::Keys if contributors == 1 => Some(single),
            TextureSpaceMode::Keys => (weight > 0.0).then(|| fhc / weight),
            TextureSpaceMode::World => Some(p),
            TextureSpaceMode::Centroid => Some(p - self.centroid),
        };
        Sample { value: sum, gradient: grad, fhc }
    }

    /// `(F(p), ∂F/∂p_axis)` summed over the listed keys only: the value and one component of
    /// the gradient, without the rest of [`Field::sample_with`] (for root finding along a
    /// lattice edge). Equal to [`Field::value_gradient`]'s value and gradient component to
    /// rounding when `keys` holds every key whose support contains `p`.
    ///
    /// # Panics
    /// If `axis > 2`.
    #[inline]
    #[must_use]
    pub fn value_slope_with(&self, keys: &[u32], p: DVec3, axis: usize) -> (f64, f64) {
        let mut sum = 0.0;
        let mut slope = 0.0;
        // Branch-free, as in `sample_with`.
        for &i in keys {
            let k = &self.keys[i as usize];
            let (u, qc) = k.locate(p);
            let (kv, ku) = k.kernel.value_deriv_sq_unchecked(u.min(1.0));
            let s = if u < 1.0 { k.strength } else { 0.0 };
            sum += s * kv;
            // ∂u/∂p_axis = 2·q_clamped·(m·e_axis)
            slope += (2.0 * s * ku) * qc.dot(k.m.col(axis));
        }
        (sum, slope)
    }

    /// `F` on the block `start .. start + dims` of the lattice `grid`, summed over the listed
    /// keys, into `out` (x fastest, `out[i + dims[0]·(j + dims[1]·k)]` is lattice point
    /// `start + (i, j, k)`).
    ///
    /// Rows are splatted as in [`Field::sample_grid`], but every quantity is computed from the
    /// *global* lattice row, never from the block's corner: a lattice point gets bitwise the same
    /// value from every block that contains it (given ascending `keys` holding every key whose
    /// support contains the point). That is what lets a polygonizer sample overlapping blocks
    /// independently and still make the same inside/outside decision everywhere. Values agree
    /// with [`Field::value`] to rounding, as in `sample_grid` (below 1e-12 absolute).
    ///
    /// # Panics
    /// If `out.len()` is not the block's point count.
    pub fn sample_lattice(
        &self,
        grid: &GridSpec,
        start: [usize; 3],
        dims: [usize; 3],
        keys: &[u32],
        out: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the only feature the function enables.
            unsafe { self.sample_lattice_avx2(grid, start, dims, keys, out) };
            return;
        }
        self.sample_lattice_impl(grid, start, dims, keys, out);
    }

    /// [`Field::sample_lattice`] compiled for AVX2: four `f64` lanes per instruction in the
    /// row loops. Bitwise the same values (no fused multiply-add is enabled).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn sample_lattice_avx2(
        &self,
        grid: &GridSpec,
        start: [usize; 3],
        dims: [usize; 3],
        keys: &[u32],
        out: &mut [f64],
    ) {
        self.sample_lattice_impl(grid, start, dims, keys, out);
    }

    #[inline(always)]
    fn sample_lattice_impl(
        &self,
        grid: &GridSpec,
        start: [usize; 3],
        dims: [usize; 3],
        keys: &[u32],
        out: &mut [f64],
    ) {
        let [dx, dy, dz] = dims;
        assert_eq!(out.len(), dx * dy * dz, "one output per block point");
        out.fill(0.0);
        if out.is_empty() {
            return;
        }
        for &ki in keys {
            let key = &self.keys[ki as usize];
            let Some(r) = lattice_range_fast(grid, &key.bounds) else { continue };
            let lo = [0, 1, 2].map(|a| r[a].0.max(start[a]));
            let hi = [0, 1, 2].map(|a| r[a].1.min(start[a] + dims[a] - 1));
            if (0..3).any(|a| lo[a] > hi[a]) {
                continue;
            }
            if splat_block_separable(key, grid, start, dims, lo, hi, out) {
                continue;
            }
            // Rows (j, k) meeting the ball of radius `outer` around the centre: a conservative
            // cull (every point with u < 1 is strictly inside that ball), computed from global
            // indices like everything else.
            let rows = RowSetup::new(key, grid);
            let outer = (key.half * key.scale.x + key.scale.max_element()) * (1.0 + 1e-9);
            let outer2 = outer * outer;
            for k in lo[2]..=hi[2] {
                let dz = grid.origin.z + k as f64 * grid.spacing.z - key.center.z;
                let w2 = outer2 - dz * dz;
                if w2 <= 0.0 {
                    continue;
                }
                let w = w2.sqrt() + 1e-9 * grid.spacing.y;
                let jy = (key.center.y - grid.origin.y) / grid.spacing.y;
                let wj = w / grid.spacing.y;
                let j0 = ceil_fast(jy - wj).max(lo[1] as f64);
                let j1 = floor_fast(jy + wj).min(hi[1] as f64);
                if j0.partial_cmp(&j1).is_none_or(|o| o.is_gt()) {
                    continue;
                }
                for j in j0 as usize..=j1 as usize {
                    let base = dx * ((j - start[1]) + dy * (k - start[2]));
                    let row = &mut out[base..base + dx];
                    splat_row_block(key, &rows, j, k, (lo[0], hi[0]), start[0], row);
                }
            }
        }
    }
}

/// Most points per axis of a block [`splat_block_separable`] handles.
const SEPARABLE_MAX: usize = 64;

/// One axis-aligned point key's share of the block `lo..=hi` (global indices, inside the block
/// `start .. start + dims` that `out` holds): there `u = X(i) + Y(j) + Z(k)` separates, so each
/// axis' squared offsets are computed once and a row costs one add per point, with no
/// per-row span. Every term comes from global indices (offsets from the lattice point nearest
/// the centre, as [`RowSetup`]), so a point's value does not depend on the block. Returns
/// `false`, doing nothing, for keys this does not cover (rotated, segments, blocks longer
/// than [`SEPARABLE_MAX`]).
#[inline(always)]
fn splat_block_separable(
    key: &CompiledKey,
    grid: &GridSpec,
    start: [usize; 3],
    dims: [usize; 3],
    lo: [usize; 3],
    hi: [usize; 3],
    out: &mut [f64],
) -> bool {
    let m = &key.m;
    let diagonal = m.x_axis.y == 0.0
        && m.x_axis.z == 0.0
        && m.y_axis.x == 0.0
        && m.y_axis.z == 0.0
        && m.z_axis.x == 0.0
        && m.z_axis.y == 0.0;
    if key.half != 0.0 || !diagonal || dims.iter().any(|&d| d > SEPARABLE_MAX) {
        return false;
    }
    let inv = [m.x_axis.x, m.y_axis.y, m.z_axis.z];
    let mut sq = [[0.0f64; SEPARABLE_MAX]; 3];
    for a in 0..3 {
        let c = ((key.center[a] - grid.origin[a]) / grid.spacing[a]).round();
        let qc = inv[a] * (grid.origin[a] + c * grid.spacing[a] - key.center[a]);
        let step = inv[a] * grid.spacing[a];
        for g in lo[a]..=hi[a] {
            let q = qc + step * (g as f64 - c);
            sq[a][g - lo[a]] = q * q;
        }
    }
    let [xs, ys, zs] = &sq;
    let xs = &xs[..=hi[0] - lo[0]];
    let s = key.strength;
    let (dx, dy) = (dims[0], dims[1]);
    macro_rules! splat {
        ($k:expr) => {
            for k in lo[2]..=hi[2] {
                let z = zs[k - lo[2]];
                if z >= 1.0 {
                    continue;
                }
                for j in lo[1]..=hi[1] {
                    let yz = ys[j - lo[1]] + z;
                    if yz >= 1.0 {
                        continue;
                    }
                    let base = dx * ((j - start[1]) + dy * (k - start[2])) + (lo[0] - start[0]);
                    let row = &mut out[base..base + xs.len()];
                    for (o, &x) in row.iter_mut().zip(xs) {
                        let u = x + yz;
                        let v = $k(u);
                        *o += if u < 1.0 { s * v } else { 0.0 };
                    }
                }
            }
        };
    }
    match key.kernel {
        Kernel::Wyvill => splat!(|u: f64| 1.0 + u * (-22.0 / 9.0 + u * (17.0 / 9.0 - u * (4.0 / 9.0)))),
        Kernel::Soft => splat!(|u: f64| {
            let w = 1.0 - u;
            w * w * w
        }),
        Kernel::Povray => splat!(|u: f64| {
            let w = 1.0 - u;
            w * w
        }),
        other => splat!(|u: f64| other.value_sq(u.min(1.0))),
    }
    true
}

/// `x.floor()` without a libm call (exact; falls back to `floor` for huge or NaN `x`).
#[inline(always)]
fn floor_fast(x: f64) -> f64 {
    if x.abs() < 4.0e15 {
        let t = x as i64 as f64;
        if t > x {
            t - 1.0
        } else {
            t
        }
    } else {
        x.floor()
    }
}

/// `x.ceil()` without a libm call (exact; falls back to `ceil` for huge or NaN `x`).
#[inline(always)]
fn ceil_fast(x: f64) -> f64 {
    if x.abs() < 4.0e15 {
        let t = x as i64 as f64;
        if t < x {
            t + 1.0
        } else {
            t
        }
    } else {
        x.ceil()
    }
}

/// [`lattice_range`] with inline rounding.
#[inline]
fn lattice_range_fast(grid: &GridSpec, b: &Aabb) -> Option<[(usize, usize); 3]> {
    let mut out = [(0, 0); 3];
    for (a, o) in out.iter_mut().enumerate() {
        let n = grid.dims[a];
        let lo = ceil_fast((b.min[a] - grid.origin[a]) / grid.spacing[a]);
        let hi = floor_fast((b.max[a] - grid.origin[a]) / grid.spacing[a]);
        if n == 0 || lo.partial_cmp(&hi).is_none_or(|o| o.is_gt()) || hi < 0.0 || lo > (n - 1) as f64 {
            return None;
        }
        *o = (lo.max(0.0) as usize, (hi as usize).min(n - 1));
    }
    Some(out)
}

/// Per-key constants of the rows of a lattice, relative to the lattice point `c` nearest the
/// key's centre: point `(i, j, k)` has `q = qc + (i − c_i)·b + (j − c_j)·aj + (k − c_k)·ak`.
/// Everything is a function of the key and the global indices only (so a point's value does not
/// depend on the block it is computed for), and the offsets stay small inside the support.
struct RowSetup {
    c: DVec3,
    qc: DVec3,
    aj: DVec3,
    ak: DVec3,
    b: DVec3,
    bb: f64,
    inv_bb: f64,
}

impl RowSetup {
    fn new(key: &CompiledKey, grid: &GridSpec) -> RowSetup {
        let c = ((key.center - grid.origin) / grid.spacing).round();
        let b = key.m.col(0) * grid.spacing.x;
        let bb = b.length_squared();
        RowSetup {
            c,
            qc: key.m * (grid.origin + c * grid.spacing - key.center),
            aj: key.m.col(1) * grid.spacing.y,
            ak: key.m.col(2) * grid.spacing.z,
            b,
            bb,
            inv_bb: 1.0 / bb,
        }
    }

    /// `q` at `(c_i, j, k)`: the start of row `(j, k)`'s parametrisation.
    #[inline]
    fn row(&self, j: usize, k: usize) -> DVec3 {
        self.qc + self.aj * (j as f64 - self.c.y) + self.ak * (k as f64 - self.c.z)
    }
}

/// Add one key's contribution to the points `span` of lattice row `(j, k)`, into a slice holding
/// points `i0 ..` of the row. Every quantity comes from the global indices, so each point's value
/// does not depend on `i0` or on the block.
#[inline(always)]
fn splat_row_block(
    key: &CompiledKey,
    rs: &RowSetup,
    j: usize,
    k: usize,
    span: (usize, usize),
    i0: usize,
    row: &mut [f64],
) {
    // Along the row q(t) = a + t·b with t = i − c_i.
    let a = rs.row(j, k);
    let b = rs.b;
    let ci = rs.c.x;
    let s = key.strength;
    if key.half == 0.0 {
        let (aa, ab, bb) = (a.length_squared(), a.dot(b), rs.bb);
        let disc = ab * ab - bb * (aa - 1.0);
        if disc <= 0.0 || bb <= 0.0 {
            return;
        }
        let root = disc.sqrt();
        let lo = (ceil_fast((-ab - root) * rs.inv_bb) + ci).max(span.0 as f64);
        let hi = (floor_fast((-ab + root) * rs.inv_bb) + ci).min(span.1 as f64);
        if lo.partial_cmp(&hi).is_none_or(|o| o.is_gt()) {
            return;
        }
        let (lo, hi) = (lo as usize, hi as usize);
        let (c0, c1) = (aa, 2.0 * ab);
        let t0 = lo as f64 - ci;
        let row = &mut row[lo - i0..=hi - i0];
        macro_rules! splat {
            ($k:expr) => {
                for (n, o) in row.iter_mut().enumerate() {
                    let t = t0 + n as f64;
                    let u = c0 + t * (c1 + t * bb);
                    let v = $k(u);
                    *o += if u < 1.0 { s * v } else { 0.0 };
                }
            };
        }
        match key.kernel {
            Kernel::Wyvill => splat!(|u: f64| 1.0 + u * (-22.0 / 9.0 + u * (17.0 / 9.0 - u * (4.0 / 9.0)))),
            Kernel::Soft => splat!(|u: f64| {
                let w = 1.0 - u;
                w * w * w
            }),
            Kernel::Povray => splat!(|u: f64| {
                let w = 1.0 - u;
                w * w
            }),
            other => splat!(|u: f64| other.value_sq(u)),
        }
    } else {
        for i in span.0..=span.1 {
            let q = a + b * (i as f64 - ci);
            let qx = q.x - q.x.clamp(-key.half, key.half);
            let u = qx * qx + q.y * q.y + q.z * q.z;
            if u < 1.0 {
                row[i - i0] += s * key.kernel.value_sq(u);
            }
        }
    }
}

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
            let k = &self.keys[i as usize];
            let q0 = k.m * (p0 - k.center);
            let dq = k.m * d;
            let near = if k.half == 0.0 {
                // min over t in [0, 1] of u(t) = A + 2Bt + Ct², against 1 + margin.
                let (a, b, c) = (q0.length_squared(), q0.dot(dq), dq.length_squared());
                let u_min_below = |level: f64| -> bool {
                    a < level || a + 2.0 * b + c < level || (b < 0.0 && -b < c && (a - level) * c < b * b)
                };
                u_min_below(1.0) || {
                    // Within rounding of the support: allow the f32 rounding of a point.
                    let dqs = slack / k.scale.min_element();
                    u_min_below(1.0 + 2.0 * dqs + dqs * dqs + 1e-12)
                }
            } else {
                // Segment keys: the bounding ball against the world segment.
                let c = d.length_squared();
                let t = if c > 0.0 { ((k.center - p0).dot(d) / c).clamp(0.0, 1.0) } else { 0.0 };
                let outer = k.half * k.scale.x + k.scale.max_element();
                (p0 + t * d - k.center).length() < outer * (1.0 + 1e-9) + 2.0 * slack
            };
            if near {
                out.terms.push(SegmentTerm { q0, dq, half: k.half, strength: k.strength, kernel: k.kernel });
                out.keys.push(i);
            }
        }
    }
}
