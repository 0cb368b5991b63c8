//! Seeds for surface following: walks from key centres to the first outside corner, and the
//! exhaustive bound search (an octree over bricks, then over cells, pruned by conservative
//! bounds of the field).

use glam::DVec3;
use rayon::prelude::*;

use super::interior::Buckets;
use super::lattice::{box_distances, brick_id, Ctx};
use super::{PolygonizeError, PolygonizeStats, B, LEAF};
use crate::math::hash::FxMap;
use crate::math::Aabb;

/// Key lists longer than this are not filtered per octree node in the search's descent over
/// bricks.
const HUGE_LIST: usize = 1 << 15;

impl Ctx<'_> {
    /// Brick holding cell `c`.
    fn brick_of_cell(&self, c: [usize; 3]) -> [usize; 3] {
        c.map(|x| x / B)
    }

    /// Key-centre walks from the listed keys (positive ones): one seed brick per key whose
    /// nearest corner is inside.
    ///
    /// With the bound search, a walk that reaches a processed brick stops there without a seed:
    /// the search makes the mesh complete whatever the seeds, so walks need only find surfaces
    /// fast, and that one is being followed already.
    pub(super) fn centre_seeds(
        &self,
        keys: &[usize],
        done: &FxMap<u64, usize>,
        stats: &mut PolygonizeStats,
    ) -> Vec<[usize; 3]> {
        let stop = self.opts.complete_search.then_some(done);
        let results: Vec<(Option<[usize; 3]>, u64)> = keys
            .par_iter()
            .map_init(
                || (Vec::new(), Vec::new()),
                |(list, vals), &k| self.walk(self.reaches.get(k).center, stop, list, vals),
            )
            .collect();
        let mut seeds: Vec<[usize; 3]> = Vec::new();
        for (s, e) in results {
            stats.corner_evaluations += e;
            if let Some(b) = s {
                seeds.push(b);
            }
        }
        seeds.sort_unstable_by_key(|b| (b[2], b[1], b[0]));
        seeds.dedup();
        seeds
    }

    /// Where the walk from centre `c` starts: the nearest lattice corner inside the clip box,
    /// and the brick whose cells hold it as their lowest corner.
    pub(super) fn walk_start(&self, c: DVec3) -> ([usize; 3], [usize; 3]) {
        let mut g = [0usize; 3];
        for a in 0..3 {
            let x = ((c[a] - self.grid.origin[a]) / self.h).round();
            g[a] = x.clamp(1.0, (self.n[a] - 2) as f64) as usize;
        }
        (g, [0, 1, 2].map(|a| (g[a] / B).min(self.nb[a] - 1)))
    }

    /// The walk from centre `c` along +x: the brick of the crossed cell where it leaves the
    /// inside (`None` if it starts outside), and the corners it sampled.
    fn walk(
        &self,
        c: DVec3,
        stop: Option<&FxMap<u64, usize>>,
        keys: &mut Vec<u32>,
        vals: &mut Vec<f64>,
    ) -> (Option<[usize; 3]>, u64) {
        let (g, _) = self.walk_start(c);
        let mut evals = 0u64;
        let mut first = true;
        let mut sampled = 0;
        let (j, k) = (g[1], g[2]);
        let mut i = g[0];
        loop {
            let b = [(i / B).min(self.nb[0] - 1), (j / B).min(self.nb[1] - 1), (k / B).min(self.nb[2] - 1)];
            let end = ((b[0] + 1) * B).min(self.n[0] - 1);
            if stop.is_some_and(|d| d.contains_key(&brick_id(b))) {
                return (None, evals);
            }
            // With the search behind them, walks are only a fast way to the surface: one that
            // has sampled two bricks without leaving the inside gives up.
            if stop.is_some() && sampled == 2 {
                return (None, evals);
            }
            if self.interior.contains_key(&brick_id(b)) {
                // Every corner of the brick is inside, `end` (on its face) included.
                first = false;
                i = end;
                continue;
            }
            sampled += 1;
            let len = end - i + 1;
            self.brick_keys(b, [i, j, k], [end, j, k], keys);
            vals.resize(len, 0.0);
            self.field.sample_lattice(&self.grid, [i, j, k], [len, 1, 1], keys, vals);
            evals += len as u64;
            for (n, &v) in vals.iter().enumerate() {
                let gi = i + n;
                let inside = v > self.magic && !self.forced([gi, j, k]);
                if !inside {
                    if first && n == 0 {
                        return (None, evals);
                    }
                    return (Some(self.brick_of_cell([gi - 1, j, k])), evals);
                }
                first = false;
            }
            i = end;
        }
    }

    /// Conservative `(lower, upper)` bounds of `F` over `bx` from `keys`, and the slack to allow
    /// for rounding in the sampled values.
    fn bounds(&self, keys: &[u32], bx: &Aabb) -> (f64, f64, f64) {
        let (mut lb, mut ub, mut total) = (0.0, 0.0, 0.0);
        for &k in keys {
            let r = self.reaches.get(k as usize);
            let (near, far) = box_distances(bx, r.center);
            if near >= r.outer {
                continue;
            }
            let t_lo = (near - r.half_length).max(0.0) / r.max_scale;
            let t_hi = far / r.min_scale;
            let k_hi = r.kernel.value_sq(t_lo * t_lo);
            let k_lo = r.kernel.value_sq(t_hi * t_hi);
            if r.strength > 0.0 {
                ub += r.strength * k_hi;
                lb += r.strength * k_lo;
            } else {
                ub += r.strength * k_lo;
                lb += r.strength * k_hi;
            }
            total += r.strength.abs();
        }
        (lb, ub, 1e-9 * (total + self.magic.abs()))
    }

    /// Can the corner box `lo..=hi` (with these keys) hold no sign change?
    fn decided(&self, keys: &[u32], lo: [usize; 3], hi: [usize; 3]) -> bool {
        let (lb, ub, tol) = self.bounds(keys, &self.corner_box(lo, hi));
        if ub + tol <= self.magic {
            return true;
        }
        let touches_outside = (0..3).any(|a| lo[a] == 0 || hi[a] == self.n[a] - 1);
        !touches_outside && lb - tol > self.magic
    }

    /// The bound search: seed bricks (not in `done`) holding a sign change.
    ///
    /// The candidates are sampled in chunks, the cell cap and the cancel flag checked before
    /// each: a lattice too fine for the cap (a thin key meshed at a small cell) is refused after
    /// one chunk past the cap, not after sampling every candidate (seconds, issue 18).
    pub(super) fn search_seeds(
        &self,
        done: &FxMap<u64, usize>,
        stats: &mut PolygonizeStats,
    ) -> Result<Vec<[usize; 3]>, PolygonizeError> {
        // Descend over bricks.
        let all: Vec<u32> = (0..self.reaches.len() as u32)
            .filter(|&k| self.reaches.get(k as usize).strength != 0.0)
            .collect();
        let mut candidates: Vec<([usize; 3], Vec<u32>)> = Vec::new();
        let top = self.nb.iter().copied().max().unwrap_or(1).next_power_of_two();
        self.descend_bricks([0; 3], top, &all, done, &mut candidates);
        let mut seeds = Vec::new();
        let mut from = 0;
        while from < candidates.len() {
            self.check_cancel()?;
            self.budget.check_cells(stats.cells_visited, 0)?;
            let take = self.budget.search_chunk(stats.cells_visited).min(candidates.len() - from);
            let chunk = &candidates[from..from + take];
            from += take;
            self.search_chunk(chunk, stats, &mut seeds);
        }
        Ok(seeds)
    }

    /// Sample `candidates` (in parallel) for a sign change; those with one go into `seeds`.
    fn search_chunk(
        &self,
        candidates: &[([usize; 3], Vec<u32>)],
        stats: &mut PolygonizeStats,
        seeds: &mut Vec<[usize; 3]>,
    ) {
        let results: Vec<(bool, u64, u64)> = candidates
            .par_iter()
            .map_init(
                || (vec![Vec::new()], Vec::new(), Buckets::default()),
                |(bufs, vals, inner): &mut (Vec<Vec<u32>>, Vec<f64>, Buckets), (b, keys)| {
                    let mut evals = 0;
                    let mut cells = 0;
                    if self.certainly_inside(*b, inner) {
                        return (false, 0, 0);
                    }
                    let start = b.map(|x| x * B);
                    let found = if self.octants_undecided(start, keys, &mut bufs[..]) {
                        self.brick_has_change(*b, bufs, vals, &mut evals, &mut cells)
                    } else {
                        self.descend_cells(start, B, keys, 0, bufs, vals, &mut evals, &mut cells)
                    };
                    (found, evals, cells)
                },
            )
            .collect();
        for ((b, _), (found, evals, cells)) in candidates.iter().zip(results) {
            stats.corner_evaluations += evals;
            stats.cells_visited += cells;
            if found {
                seeds.push(*b);
            }
        }
    }

    /// Does no bound decide any octant (8³ cells) of the brick at `start`? Then sampling the
    /// brick whole costs fewer corners than descending to its 64 leaves.
    fn octants_undecided(&self, start: [usize; 3], keys: &[u32], bufs: &mut [Vec<u32>]) -> bool {
        let half = B / 2;
        let near = &mut bufs[0];
        for c in 0..8 {
            let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
            let lo = [0, 1, 2].map(|a| start[a] + o[a] * half);
            if (0..3).any(|a| lo[a] >= self.n[a] - 1) {
                return false;
            }
            let hi = [0, 1, 2].map(|a| (lo[a] + half).min(self.n[a] - 1));
            self.keys_near(keys, lo, hi, near);
            if !near.iter().any(|&k| self.reaches.get(k as usize).strength > 0.0)
                || self.decided(near, lo, hi)
            {
                return false;
            }
        }
        true
    }

    /// Does brick `b`'s lattice, sampled whole, hold an inside and an outside corner?
    fn brick_has_change(
        &self,
        b: [usize; 3],
        bufs: &mut [Vec<u32>],
        vals: &mut Vec<f64>,
        evals: &mut u64,
        cells: &mut u64,
    ) -> bool {
        let (start, dims) = self.brick_block(b);
        let hi = [0, 1, 2].map(|a| start[a] + dims[a] - 1);
        let keys = &mut bufs[0];
        self.brick_keys(b, start, hi, keys);
        vals.resize(dims.iter().product(), 0.0);
        self.field.sample_lattice(&self.grid, start, dims, keys, vals);
        *evals += vals.len() as u64;
        *cells += ((dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1)) as u64;
        let mut seen = [false; 2];
        let mut n = 0;
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let g = [start[0] + i, start[1] + j, start[2] + k];
                    seen[usize::from(vals[n] > self.magic && !self.forced(g))] = true;
                    n += 1;
                }
            }
        }
        seen[0] && seen[1]
    }

    /// The bricks of the octree node `lo .. lo + size` (in bricks) that no bound decides and no
    /// processed brick covers, each with the keys near it, into `out`.
    fn descend_bricks(
        &self,
        lo: [usize; 3],
        size: usize,
        parent: &[u32],
        done: &FxMap<u64, usize>,
        out: &mut Vec<([usize; 3], Vec<u32>)>,
    ) {
        if (0..3).any(|a| lo[a] >= self.nb[a]) {
            return;
        }
        if size == 1 && (done.contains_key(&brick_id(lo)) || self.interior.contains_key(&brick_id(lo))) {
            return;
        }
        // Bricks the visibility filter rules out are never processed: nothing to seed there.
        if !self.may_process(lo, size) {
            return;
        }
        let clo = lo.map(|x| x * B);
        let chi = [0, 1, 2].map(|a| ((lo[a] + size) * B).min(self.n[a] - 1));
        let mut keys = Vec::new();
        if parent.len() > HUGE_LIST {
            // Filtering a huge list (a dense key set's top nodes, where no bound decides
            // anything) costs more than it saves, and runs on one thread: pass it down, and
            // take a brick's keys from the key bins.
            if size > 1 {
                let half = size / 2;
                for c in 0..8 {
                    let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
                    let child = [0, 1, 2].map(|a| lo[a] + o[a] * half);
                    self.descend_bricks(child, half, parent, done, out);
                }
                return;
            }
            let mut listed = Vec::new();
            self.brick_keys(lo, clo, chi, &mut listed);
            self.keys_near(&listed, clo, chi, &mut keys);
        } else {
            self.keys_near(parent, clo, chi, &mut keys);
        }
        if !keys.iter().any(|&k| self.reaches.get(k as usize).strength > 0.0) || self.decided(&keys, clo, chi)
        {
            return;
        }
        if size == 1 {
            out.push((lo, keys));
            return;
        }
        let half = size / 2;
        for c in 0..8 {
            let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
            let child = [0, 1, 2].map(|a| lo[a] + o[a] * half);
            self.descend_bricks(child, half, &keys, done, out);
        }
    }

    /// Search the cells `lo .. lo + size` (clipped to the lattice) for a sign change.
    #[allow(clippy::too_many_arguments)]
    fn descend_cells(
        &self,
        lo: [usize; 3],
        size: usize,
        parent: &[u32],
        depth: usize,
        bufs: &mut Vec<Vec<u32>>,
        vals: &mut Vec<f64>,
        evals: &mut u64,
        cells: &mut u64,
    ) -> bool {
        if (0..3).any(|a| lo[a] >= self.n[a] - 1) {
            return false;
        }
        let hi = [0, 1, 2].map(|a| (lo[a] + size).min(self.n[a] - 1));
        if bufs.len() <= depth {
            bufs.push(Vec::new());
        }
        let mut keys = std::mem::take(&mut bufs[depth]);
        self.keys_near(parent, lo, hi, &mut keys);
        let mut found = false;
        if keys.iter().any(|&k| self.reaches.get(k as usize).strength > 0.0) && !self.decided(&keys, lo, hi) {
            if size <= LEAF {
                let dims = [0, 1, 2].map(|a| hi[a] - lo[a] + 1);
                vals.resize(dims.iter().product(), 0.0);
                self.field.sample_lattice(&self.grid, lo, dims, &keys, vals);
                *evals += vals.len() as u64;
                *cells += ((dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1)) as u64;
                let mut seen = [false; 2];
                let mut n = 0;
                for k in 0..dims[2] {
                    for j in 0..dims[1] {
                        for i in 0..dims[0] {
                            let g = [lo[0] + i, lo[1] + j, lo[2] + k];
                            let inside = vals[n] > self.magic && !self.forced(g);
                            seen[usize::from(inside)] = true;
                            n += 1;
                        }
                    }
                }
                found = seen[0] && seen[1];
            } else {
                let half = size / 2;
                for c in 0..8 {
                    let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
                    let child = [0, 1, 2].map(|a| lo[a] + o[a] * half);
                    if self.descend_cells(child, half, &keys, depth + 1, bufs, vals, evals, cells) {
                        found = true;
                        break;
                    }
                }
            }
        }
        bufs[depth] = keys;
        found
    }
}
