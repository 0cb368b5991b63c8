//! Values on a regular lattice: [`GridSpec`], [`Field::sample_grid`] (a whole lattice) and
//! [`Field::sample_lattice`] (a block of one, bitwise independent of the block), by splatting
//! each key over the rows its support crosses.

use glam::DVec3;
use rayon::prelude::*;

use super::{with_key, Field, KeyView};
use crate::math::Aabb;
use crate::model::with_kernel;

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

impl Field {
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
            (0..self.keys.len()).map(|i| lattice_range(grid, &self.keys.bounds(i))).collect();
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
                let r = ranges[ki as usize].expect("listed keys have a range");
                with_key!(self.keys, ki as usize, |key| {
                    for j in r[1].0..=r[1].1 {
                        let row = &mut slab[j * nx..(j + 1) * nx];
                        splat_row(key, grid, j, kz, (r[0].0, r[0].1), row);
                    }
                });
            }
        });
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
            with_key!(self.keys, ki as usize, |key| splat_key_block(key, grid, start, dims, out));
        }
    }
}

/// One key's share of [`Field::sample_lattice`]'s block.
#[inline(always)]
fn splat_key_block(
    key: &impl KeyView,
    grid: &GridSpec,
    start: [usize; 3],
    dims: [usize; 3],
    out: &mut [f64],
) {
    let [dx, dy, _] = dims;
    let Some(r) = lattice_range_fast(grid, &key.bounds()) else { return };
    let lo = [0, 1, 2].map(|a| r[a].0.max(start[a]));
    let hi = [0, 1, 2].map(|a| r[a].1.min(start[a] + dims[a] - 1));
    if (0..3).any(|a| lo[a] > hi[a]) {
        return;
    }
    if splat_block_separable(key, grid, start, dims, lo, hi, out) {
        return;
    }
    // Rows (j, k) meeting the ball of radius `outer` around the centre: a conservative
    // cull (every point with u < 1 is strictly inside that ball), computed from global
    // indices like everything else.
    let rows = RowSetup::new(key, grid);
    let outer = (key.half() * key.scale().x + key.scale().max_element()) * (1.0 + 1e-9);
    let outer2 = outer * outer;
    for k in lo[2]..=hi[2] {
        let dz = grid.origin.z + k as f64 * grid.spacing.z - key.center().z;
        let w2 = outer2 - dz * dz;
        if w2 <= 0.0 {
            continue;
        }
        let w = w2.sqrt() + 1e-9 * grid.spacing.y;
        let jy = (key.center().y - grid.origin.y) / grid.spacing.y;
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
fn splat_row(key: &impl KeyView, grid: &GridSpec, j: usize, k: usize, span: (usize, usize), row: &mut [f64]) {
    // Along the row q(i) = a + i·b.
    let a = key.m() * (grid.point(0, j, k) - key.center());
    let b = key.m().col(0) * grid.spacing.x;
    let s = key.strength();
    if key.half() == 0.0 {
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
        with_kernel!(key.kernel(), value_sq_masked, |kernel| splat!(kernel));
    } else {
        for (i, o) in row.iter_mut().enumerate().take(span.1 + 1).skip(span.0) {
            let q = a + b * i as f64;
            let qx = q.x - q.x.clamp(-key.half(), key.half());
            let u = qx * qx + q.y * q.y + q.z * q.z;
            if u < 1.0 {
                *o += s * key.kernel().value_sq(u);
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
    key: &impl KeyView,
    grid: &GridSpec,
    start: [usize; 3],
    dims: [usize; 3],
    lo: [usize; 3],
    hi: [usize; 3],
    out: &mut [f64],
) -> bool {
    let m = &key.m();
    let diagonal = m.x_axis.y == 0.0
        && m.x_axis.z == 0.0
        && m.y_axis.x == 0.0
        && m.y_axis.z == 0.0
        && m.z_axis.x == 0.0
        && m.z_axis.y == 0.0;
    if key.half() != 0.0 || !diagonal || dims.iter().any(|&d| d > SEPARABLE_MAX) {
        return false;
    }
    let inv = [m.x_axis.x, m.y_axis.y, m.z_axis.z];
    let mut sq = [[0.0f64; SEPARABLE_MAX]; 3];
    for a in 0..3 {
        let c = ((key.center()[a] - grid.origin[a]) / grid.spacing[a]).round();
        let qc = inv[a] * (grid.origin[a] + c * grid.spacing[a] - key.center()[a]);
        let step = inv[a] * grid.spacing[a];
        for g in lo[a]..=hi[a] {
            let q = qc + step * (g as f64 - c);
            sq[a][g - lo[a]] = q * q;
        }
    }
    let [xs, ys, zs] = &sq;
    let xs = &xs[..=hi[0] - lo[0]];
    let s = key.strength();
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
    with_kernel!(key.kernel(), value_sq_masked, |kernel| splat!(kernel));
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
    fn new(key: &impl KeyView, grid: &GridSpec) -> RowSetup {
        let c = ((key.center() - grid.origin) / grid.spacing).round();
        let b = key.m().col(0) * grid.spacing.x;
        let bb = b.length_squared();
        RowSetup {
            c,
            qc: key.m() * (grid.origin + c * grid.spacing - key.center()),
            aj: key.m().col(1) * grid.spacing.y,
            ak: key.m().col(2) * grid.spacing.z,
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
    key: &impl KeyView,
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
    let s = key.strength();
    if key.half() == 0.0 {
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
        with_kernel!(key.kernel(), value_sq_masked, |kernel| splat!(kernel));
    } else {
        for i in span.0..=span.1 {
            let q = a + b * (i as f64 - ci);
            let qx = q.x - q.x.clamp(-key.half(), key.half());
            let u = qx * qx + q.y * q.y + q.z * q.z;
            if u < 1.0 {
                row[i - i0] += s * key.kernel().value_sq(u);
            }
        }
    }
}
