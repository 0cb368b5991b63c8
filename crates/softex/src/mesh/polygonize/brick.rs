//! One brick of 16³ cells, in phases: sample its corners, classify them, list its crossed
//! cells, find the neighbours to visit, then number its owned crossed edges and place their
//! vertices.

use super::lattice::Ctx;
use super::tables::case_table;
use super::vertex::{Batch, EdgeJob, Vertices};
use super::{B, LEAF, SUB};
use crate::model::SegmentField;

/// Key bins per brick.
const BINS: usize = SUB * SUB * SUB;

/// Crossed owned edges of one lattice row of a brick: bit `i` of `m[a]` is the edge along axis
/// `a` from local corner `(i, j, k)`; `base[a]` counts the brick's vertices before this row's
/// edges along axis `a` (those of earlier rows, then this row's along earlier axes).
#[derive(Debug, Clone, Copy, Default)]
struct RowEdges {
    m: [u32; 3],
    base: [u32; 3],
}

/// Everything kept of a processed brick.
pub(super) struct BrickData {
    pub(super) coord: [usize; 3],
    rows: Box<[RowEdges]>,
    /// The vertices on its owned crossed edges, numbered row by row.
    pub(super) verts: Vertices,
    /// `(local cell index << 8) | case` of each crossed cell, in lattice order.
    pub(super) cells: Vec<u32>,
    pub(super) triangles: u32,
    /// Whether its triangles go into the mesh ([`PolygonizeOptions::visible`](super::PolygonizeOptions::visible)
    /// and the occlusion test, decided once every brick is done); a brick processed only for
    /// the vertices it owns has `false`.
    pub(super) emit: bool,
    /// Which of its `SUB³` leaves (4³-cell blocks, bit `lx + SUB·(ly + SUB·lz)`) put their
    /// cells' triangles into the mesh when it emits: the visibility tests on each leaf, decided
    /// with `emit` (all set otherwise).
    pub(super) leaves: u64,
    /// The triangles of its cells in those leaves.
    pub(super) kept: u32,
    /// Its solid cells as boxes of local corner indices (`solid_boxes`); only under occlusion
    /// culling (empty otherwise).
    pub(super) solid: Vec<[[u8; 3]; 2]>,
    /// Neighbours to visit: bit `2a` for −axis `a`, `2a + 1` for +axis `a`.
    pub(super) neighbours: u8,
    pub(super) corner_evals: u64,
    pub(super) cells_visited: u64,
}

impl BrickData {
    /// The triangles it puts into the mesh: its own, or none when it does not emit.
    #[inline]
    pub(super) fn emitted(&self) -> u32 {
        if self.emit {
            self.kept
        } else {
            0
        }
    }

    /// Whether crossed cell `packed` (as in `cells`) lies in a leaf that emits.
    #[inline]
    pub(super) fn leaf_kept(&self, packed: u32) -> bool {
        self.leaves & (1u64 << leaf_of(packed)) != 0
    }

    /// Index of the vertex on the owned edge along `a` from local corner `(i, j, k)`.
    #[inline]
    pub(super) fn vertex(&self, i: usize, j: usize, k: usize, a: usize) -> u32 {
        let r = &self.rows[j + B * k];
        r.base[a] + (r.m[a] & ((1u32 << i) - 1)).count_ones()
    }
}

/// The leaf (4³-cell block, `lx + SUB·(ly + SUB·lz)`) of crossed cell `packed` (as in
/// [`BrickData::cells`]).
#[inline]
pub(super) fn leaf_of(packed: u32) -> usize {
    let li = (packed >> 8) as usize;
    let (ci, cj, ck) = (li % B, (li / B) % B, li / (B * B));
    ci / LEAF + SUB * (cj / LEAF + SUB * (ck / LEAF))
}

/// The brick's solid cells (all 8 corners inside) as boxes of local corner indices
/// `[lo, hi]` (per layer of cells along z, rectangles grown greedily along x, then y; a
/// rectangle the layer below had too extends that layer's box: a solid brick is one box, not
/// sixteen, for the occlusion buffer to project).
fn solid_boxes(signs: &Signs) -> Vec<[[u8; 3]; 2]> {
    let [cx, cy, cz] = signs.dims;
    let mut out = Vec::new();
    if cx < 2 || cy < 2 || cz < 2 {
        return out;
    }
    let cells = (1u64 << (cx - 1)) - 1;
    let mut rows = vec![0u64; cy - 1];
    // The boxes reaching the top of the layer below (indices into `out`), and this layer's.
    let (mut open, mut next): (Vec<usize>, Vec<usize>) = (Vec::new(), Vec::new());
    for k in 0..cz - 1 {
        for (j, r) in rows.iter_mut().enumerate() {
            let m = signs.row(j, k) & signs.row(j + 1, k) & signs.row(j, k + 1) & signs.row(j + 1, k + 1);
            *r = m & (m >> 1) & cells;
        }
        for j in 0..cy - 1 {
            while rows[j] != 0 {
                let i0 = rows[j].trailing_zeros() as usize;
                let run = (!(rows[j] >> i0)).trailing_zeros() as usize;
                let want = ((1u64 << run) - 1) << i0;
                let mut j1 = j + 1;
                while j1 < cy - 1 && rows[j1] & want == want {
                    rows[j1] &= !want;
                    j1 += 1;
                }
                rows[j] &= !want;
                let (lo, hi) = ([i0 as u8, j as u8], [(i0 + run) as u8, j1 as u8]);
                let below =
                    open.iter().copied().find(|&b: &usize| out[b][0][..2] == lo && out[b][1][..2] == hi);
                if let Some(b) = below {
                    out[b][1][2] = (k + 1) as u8;
                    next.push(b);
                } else {
                    out.push([[lo[0], lo[1], k as u8], [hi[0], hi[1], (k + 1) as u8]]);
                    next.push(out.len() - 1);
                }
            }
        }
        std::mem::swap(&mut open, &mut next);
        next.clear();
    }
    out
}

/// Per-thread buffers.
#[derive(Default)]
pub(super) struct Scratch {
    /// The keys near the brick.
    keys: Vec<u32>,
    /// Its corner values.
    vals: Vec<f64>,
    /// Its inside bits, one word per corner row.
    bits: Vec<u64>,
    edges: EdgeBufs,
}

/// Buffers for the owned crossed edges of a brick and the placing of their vertices.
#[derive(Default)]
struct EdgeBufs {
    jobs: Vec<EdgeJob>,
    /// Job indices grouped by key bin.
    sorted: Vec<u32>,
    bin_keys: Vec<u32>,
    batch: Batch,
    seg: SegmentField,
}

/// A brick's inside bits: bit `i` of row `(j, k)` is set when local corner `(i, j, k)` is
/// inside.
struct Signs<'a> {
    bits: &'a [u64],
    dims: [usize; 3],
}

impl Signs<'_> {
    #[inline]
    fn row(&self, j: usize, k: usize) -> u64 {
        self.bits[j + self.dims[1] * k]
    }
}

impl Ctx<'_> {
    /// Process brick `b`: sample, classify, place owned vertices.
    pub(super) fn process_brick(&self, b: [usize; 3], s: &mut Scratch) -> BrickData {
        let Scratch { keys, vals, bits, edges } = s;
        let (start, dims) = self.brick_block(b);
        self.sample(b, start, dims, keys, vals);
        self.classify(start, dims, vals, bits);
        let signs = Signs { bits, dims };
        let (cells, triangles) = crossed_cells(&signs);
        let neighbours = self.neighbours(b, &signs);
        let (rows, count) = owned_edges(&signs);
        let mut verts = Vertices::new(count as usize, self.opts.color.is_some());
        let per_bin = edge_jobs(start, dims, &rows, vals, &mut edges.jobs);
        self.place_vertices(start, keys, &per_bin, edges, &mut verts);
        let [cx, cy, cz] = dims;
        BrickData {
            coord: b,
            rows,
            verts,
            cells,
            triangles,
            emit: true,
            leaves: u64::MAX,
            kept: triangles,
            solid: if self.opts.occlusion.is_some() { solid_boxes(&signs) } else { Vec::new() },
            neighbours,
            corner_evals: (cx * cy * cz) as u64,
            cells_visited: ((cx - 1) * (cy - 1) * (cz - 1)) as u64,
        }
    }

    /// The brick's corner values (`dims` from `start`) into `vals`, summed over the keys near it
    /// (into `keys`).
    fn sample(
        &self,
        b: [usize; 3],
        start: [usize; 3],
        dims: [usize; 3],
        keys: &mut Vec<u32>,
        vals: &mut Vec<f64>,
    ) {
        let [cx, cy, cz] = dims;
        let hi = [0, 1, 2].map(|a| start[a] + dims[a] - 1);
        self.brick_keys(b, start, hi, keys);
        vals.resize(cx * cy * cz, 0.0);
        self.field.sample_lattice(&self.grid, start, dims, keys, vals);
    }

    /// Inside bits per corner row (bit i: local corner (i, j, k) inside) into `bits`.
    fn classify(&self, start: [usize; 3], dims: [usize; 3], vals: &[f64], bits: &mut Vec<u64>) {
        let [cx, cy, cz] = dims;
        let magic = self.magic;
        let mut xforced = 0u64;
        for i in 0..cx {
            let g = start[0] + i;
            if g == 0 || g == self.n[0] - 1 {
                xforced |= 1 << i;
            }
        }
        bits.clear();
        bits.resize(cy * cz, 0);
        for k in 0..cz {
            let fk = start[2] + k == 0 || start[2] + k == self.n[2] - 1;
            for j in 0..cy {
                let fj = start[1] + j == 0 || start[1] + j == self.n[1] - 1;
                if fk || fj {
                    continue;
                }
                let row = &vals[cx * (j + cy * k)..cx * (j + cy * k + 1)];
                let mut row_mask = 0u64;
                for (i, &v) in row.iter().enumerate() {
                    row_mask |= u64::from(v > magic) << i;
                }
                bits[j + cy * k] = row_mask & !xforced;
            }
        }
    }

    /// Neighbours across faces with a sign change (bits as [`BrickData::neighbours`]).
    fn neighbours(&self, b: [usize; 3], signs: &Signs) -> u8 {
        let dims = signs.dims;
        let [cx, cy, cz] = dims;
        let full = (1u64 << cx) - 1;
        let mut neighbours = 0u8;
        let uniform = |it: &mut dyn Iterator<Item = u64>, width_full: u64| -> bool {
            let (mut any, mut all) = (0u64, width_full);
            for r in it {
                any |= r;
                all &= r;
            }
            any == 0 || all == width_full
        };
        for (a, side) in [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1)] {
            let exists = if side == 0 { b[a] > 0 } else { b[a] + 1 < self.nb[a] && dims[a] == B + 1 };
            if !exists {
                continue;
            }
            let u = match a {
                0 => {
                    let bit = if side == 0 { 0 } else { cx - 1 };
                    uniform(&mut signs.bits.iter().map(|r| (r >> bit) & 1), 1)
                }
                1 => {
                    let j = if side == 0 { 0 } else { cy - 1 };
                    uniform(&mut (0..cz).map(|k| signs.row(j, k)), full)
                }
                _ => {
                    let k = if side == 0 { 0 } else { cz - 1 };
                    uniform(&mut (0..cy).map(|j| signs.row(j, k)), full)
                }
            };
            if !u {
                neighbours |= 1 << (2 * a + side);
            }
        }
        neighbours
    }

    /// The vertices of the owned crossed edges `jobs`, grouped by key bin (`per_bin`: each bin's
    /// first job in that grouping, and the total), each bin placed as one batch with the keys
    /// near it, into `verts`.
    fn place_vertices(
        &self,
        start: [usize; 3],
        brick_keys: &[u32],
        per_bin: &[u32; BINS + 1],
        bufs: &mut EdgeBufs,
        verts: &mut Vertices,
    ) {
        let EdgeBufs { jobs, sorted, bin_keys, batch, seg } = bufs;
        // Counting sort by bin.
        sorted.clear();
        sorted.resize(jobs.len(), 0);
        let mut fill = *per_bin;
        for (n, job) in jobs.iter().enumerate() {
            let slot = &mut fill[job.bin as usize];
            sorted[*slot as usize] = n as u32;
            *slot += 1;
        }
        for bin in 0..BINS {
            let (r0, r1) = (per_bin[bin] as usize, per_bin[bin + 1] as usize);
            if r0 == r1 {
                continue;
            }
            let sb = [bin % SUB, (bin / SUB) % SUB, bin / (SUB * SUB)];
            let lo = [0, 1, 2].map(|a| start[a] + sb[a] * LEAF);
            let hi = [0, 1, 2].map(|a| (lo[a] + LEAF).min(self.n[a] - 1));
            self.keys_near(brick_keys, lo, hi, bin_keys);
            self.place_batch(&sorted[r0..r1], jobs, bin_keys, batch, seg, verts);
        }
    }
}

/// The crossed cells, as [`BrickData::cells`], and their triangle count.
fn crossed_cells(signs: &Signs) -> (Vec<u32>, u32) {
    let table = case_table();
    let [cx, cy, cz] = signs.dims;
    let (nx, ny, nz) = (cx - 1, cy - 1, cz - 1);
    let cell_mask = (1u64 << nx) - 1;
    let mut cells = Vec::new();
    let mut triangles = 0u32;
    for k in 0..nz {
        for j in 0..ny {
            let (r00, r10, r01, r11) =
                (signs.row(j, k), signs.row(j + 1, k), signs.row(j, k + 1), signs.row(j + 1, k + 1));
            let any = r00 | r10 | r01 | r11;
            let all = r00 & r10 & r01 & r11;
            let mut crossed = ((any | (any >> 1)) & !(all & (all >> 1))) & cell_mask;
            while crossed != 0 {
                let i = crossed.trailing_zeros() as usize;
                crossed &= crossed - 1;
                let case = ((r00 >> i) & 3)
                    | (((r10 >> i) & 3) << 2)
                    | (((r01 >> i) & 3) << 4)
                    | (((r11 >> i) & 3) << 6);
                let case = case as u8;
                triangles += table.count(case);
                cells.push((((i + B * (j + B * k)) as u32) << 8) | u32::from(case));
            }
        }
    }
    (cells, triangles)
}

/// The owned crossed edges (those whose lower corner lies in the brick), row by row, and their
/// count.
fn owned_edges(signs: &Signs) -> (Box<[RowEdges]>, u32) {
    let dims = signs.dims;
    let [cx, cy, cz] = dims;
    let own = [0, 1, 2].map(|a| B.min(dims[a]));
    let xmask = (1u64 << B.min(cx - 1)) - 1;
    let imask = (1u64 << own[0]) - 1;
    let mut rows = vec![RowEdges::default(); B * B].into_boxed_slice();
    let mut count = 0u32;
    for k in 0..own[2] {
        for j in 0..own[1] {
            let r = signs.row(j, k);
            let mx = (r ^ (r >> 1)) & xmask;
            let my = if j + 1 < cy { (r ^ signs.row(j + 1, k)) & imask } else { 0 };
            let mz = if k + 1 < cz { (r ^ signs.row(j, k + 1)) & imask } else { 0 };
            let m = [mx as u32, my as u32, mz as u32];
            let mut base = [0u32; 3];
            for a in 0..3 {
                base[a] = count;
                count += m[a].count_ones();
            }
            rows[j + B * k] = RowEdges { m, base };
        }
    }
    (rows, count)
}

/// The owned crossed edges as jobs into `jobs`, numbered in row order, with the lattice values
/// along their lines; returns the first job of each key bin once grouped by bin (and the total).
fn edge_jobs(
    start: [usize; 3],
    dims: [usize; 3],
    rows: &[RowEdges],
    vals: &[f64],
    jobs: &mut Vec<EdgeJob>,
) -> [u32; BINS + 1] {
    let [cx, cy, _] = dims;
    let own = [0, 1, 2].map(|a| B.min(dims[a]));
    let strides = [1, cx, cx * cy];
    jobs.clear();
    let mut per_bin = [0u32; BINS + 1];
    let mut vertex = 0u32;
    for k in 0..own[2] {
        for j in 0..own[1] {
            let e = rows[j + B * k];
            for (a, &m) in e.m.iter().enumerate() {
                let mut m = m;
                while m != 0 {
                    let i = m.trailing_zeros() as usize;
                    m &= m - 1;
                    let local = [i, j, k];
                    let l = i + cx * (j + cy * k);
                    let st = strides[a];
                    let la = local[a];
                    let line = [
                        (la >= 1).then(|| vals[l - st]),
                        Some(vals[l]),
                        Some(vals[l + st]),
                        (la + 2 < dims[a]).then(|| vals[l + 2 * st]),
                    ];
                    let bin = bin_of(local);
                    per_bin[bin + 1] += 1;
                    jobs.push(EdgeJob {
                        g: [0, 1, 2].map(|x| start[x] + local[x]),
                        a: a as u8,
                        bin: bin as u8,
                        vertex,
                        line,
                    });
                    vertex += 1;
                }
            }
        }
    }
    for i in 1..per_bin.len() {
        per_bin[i] += per_bin[i - 1];
    }
    per_bin
}

/// The key bin (of [`SUB`]³ per brick) holding local corner `local`.
#[inline]
fn bin_of(local: [usize; 3]) -> usize {
    let sb = local.map(|x| (x / LEAF).min(SUB - 1));
    sb[0] + SUB * (sb[1] + SUB * sb[2])
}
