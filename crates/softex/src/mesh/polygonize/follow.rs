//! Surface following: `Ctx::run` (seed rounds, then the bound search) and `Ctx::follow`
//! (parallel waves of bricks across faces with a sign change), within the caps of `Budget`.

use std::sync::atomic::Ordering;

use rayon::prelude::*;

use super::brick::{leaf_of, BrickData, Scratch};
use super::lattice::{brick_id, Ctx};
use super::tables::case_table;
use super::{PolygonizeError, PolygonizeStats, B, LEAF, SUB};
use crate::math::hash::FxMap;
use crate::math::Aabb;

impl Ctx<'_> {
    /// Seed, follow the surface, and return the processed bricks sorted by lattice coordinates.
    ///
    /// Key-centre walks run in rounds of doubling size (1, 2, 4, … keys, in key order), each
    /// followed before the next; a key whose walk would start in a processed brick with a
    /// crossed cell is dropped unwalked. That loses nothing: if its start corner is outside,
    /// its walk seeds nothing; if inside, a lattice path inside that brick from it to an outside
    /// corner crosses the boundary of its inside component there, so that component is already
    /// being followed, and the walk's brick is in the closure anyway. The processed set, hence
    /// the mesh, is the one every walk would give.
    pub(super) fn run(&self, stats: &mut PolygonizeStats) -> Result<Vec<BrickData>, PolygonizeError> {
        let mut done: FxMap<u64, usize> = FxMap::default();
        let mut bricks: Vec<BrickData> = Vec::new();
        // With the bound search, the processed set is every brick holding a crossed cell,
        // whatever the seeds (the search finds those that following does not reach), so the
        // walks only need to find the surface fast: one walk per start brick (its first key),
        // none from a certainly-interior brick. Without it, every key walks (passing through
        // interior bricks unsampled), as the guarantee on reachable components needs.
        let mut walked: FxMap<u64, ()> = FxMap::default();
        let mut rest: Vec<usize> = (0..self.reaches.len())
            .filter(|&k| self.reaches.get(k).strength > 0.0)
            .filter(|&k| {
                let start = self.walk_start(self.reaches.get(k).center).1;
                let id = brick_id(start);
                // A start brick the visibility filter rules out is not walked (with the search
                // on, the seeds do not decide the mesh).
                !self.opts.complete_search
                    || (!self.interior.contains_key(&id)
                        && self.may_process(start, 1)
                        && walked.insert(id, ()).is_none())
            })
            .collect();
        if self.opts.occlusion.is_some() {
            // Nearest keys first, so that the surface in front is meshed (and occludes) first.
            self.add_interior_occluders();
            let depth: Vec<f64> =
                rest.iter().map(|&k| self.order(self.walk_start(self.reaches.get(k).center).1)).collect();
            let mut idx: Vec<usize> = (0..rest.len()).collect();
            idx.sort_by(|&a, &b| depth[a].total_cmp(&depth[b]).then(rest[a].cmp(&rest[b])));
            rest = idx.into_iter().map(|i| rest[i]).collect();
        }
        let mut round = 1;
        while !rest.is_empty() {
            self.check_cancel()?;
            if self.opts.occlusion.is_some() {
                rest.retain(|&k| self.may_process(self.walk_start(self.reaches.get(k).center).1, 1));
            }
            let take: Vec<usize> = rest.drain(..round.min(rest.len())).collect();
            let seeds = self.centre_seeds(&take, &done, stats);
            stats.seeds += seeds.len();
            self.follow(seeds, &mut done, &mut bricks, stats)?;
            rest.retain(|&k| {
                let b = self.walk_start(self.reaches.get(k).center).1;
                done.get(&brick_id(b)).is_none_or(|&i| bricks[i].cells.is_empty())
            });
            round *= 2;
        }
        if self.opts.complete_search {
            self.check_cancel()?;
            let more = self.search_seeds(&done, stats)?;
            stats.search_seeds = more.len();
            self.budget.check_cells(stats.cells_visited, 0)?;
            let tris: u64 = bricks.iter().map(|b| u64::from(b.triangles)).sum();
            self.budget.check_triangles(tris, bricks.len(), 0)?;
            self.follow(more, &mut done, &mut bricks, stats)?;
        }
        bricks.sort_unstable_by_key(|d| (d.coord[2], d.coord[1], d.coord[0]));
        if self.opts.visible.is_some() || self.opts.occlusion.is_some() {
            // Decided now, against every solid box found: a brick kept now was kept all along
            // (the tests only cull more as boxes are added), so the bricks owning its vertices
            // were never ruled out, and are here.
            // The same, leaf by leaf, in the bricks that emit: a leaf rejected puts none of its
            // cells' triangles into the mesh (they lie inside its box).
            bricks.par_iter_mut().for_each(|d| {
                d.emit = self.emits(d.coord);
                if d.emit {
                    self.cull_leaves(d);
                }
            });
        }
        Ok(bricks)
    }

    /// Surface following from `frontier` in parallel waves.
    fn follow(
        &self,
        mut frontier: Vec<[usize; 3]>,
        done: &mut FxMap<u64, usize>,
        bricks: &mut Vec<BrickData>,
        stats: &mut PolygonizeStats,
    ) -> Result<(), PolygonizeError> {
        frontier.retain(|b| !done.contains_key(&brick_id(*b)) && self.may_process(*b, 1));
        frontier.sort_unstable_by_key(|b| (b[2], b[1], b[0]));
        frontier.dedup();
        let occlusion = self.opts.occlusion.is_some();
        if occlusion {
            self.sort_near_first(&mut frontier);
        }
        let mut queued: FxMap<u64, ()> = frontier.iter().map(|b| (brick_id(*b), ())).collect();
        let mut tris: u64 = bricks.iter().map(|b| u64::from(b.triangles)).sum();
        while !frontier.is_empty() {
            // Bound the work of one batch by what the caps still allow, triangles at the densest
            // brick seen so far (at first, two triangles per cell of a brick face).
            let densest =
                bricks.iter().map(|b| u64::from(b.triangles)).max().unwrap_or(0).max(2 * (B * B) as u64);
            let mut take = self.budget.wave(stats.cells_visited, tris, densest, frontier.len())?;
            if occlusion {
                // Small waves, nearest first: what they hide is known before the next.
                take = take.min(OCCLUSION_WAVE);
            }
            let mut batch: Vec<[usize; 3]> = frontier.drain(..take).collect();
            if occlusion {
                // What the bricks done so far hide is ruled out now, not when it was queued.
                batch.retain(|b| self.may_process(*b, 1));
                if batch.is_empty() {
                    continue;
                }
            }
            // A cancelled wave skips its remaining bricks (`None`) and reports the cancel.
            let results: Vec<BrickData> = batch
                .par_iter()
                .map_init(Scratch::default, |s, &b| (!self.cancelled()).then(|| self.process_brick(b, s)))
                .collect::<Option<_>>()
                .ok_or(PolygonizeError::Cancelled)?;
            let mut next = Vec::new();
            if occlusion {
                let boxes: Vec<Aabb> = results.iter().flat_map(|d| self.solid_boxes(d)).collect();
                if let Some(o) = self.opts.occlusion {
                    o.add_solid(&boxes);
                }
            }
            for d in results {
                stats.cells_visited += d.cells_visited;
                stats.corner_evaluations += d.corner_evals;
                stats.vertex_evaluations += d.verts.evals;
                tris += u64::from(d.triangles);
                for a in 0..3 {
                    for side in 0..2 {
                        if d.neighbours & (1 << (2 * a + side)) != 0 {
                            let mut nb = d.coord;
                            if side == 0 {
                                nb[a] -= 1;
                            } else {
                                nb[a] += 1;
                            }
                            let id = brick_id(nb);
                            if !done.contains_key(&id) && !queued.contains_key(&id) && self.may_process(nb, 1)
                            {
                                queued.insert(id, ());
                                next.push(nb);
                            }
                        }
                    }
                }
                done.insert(brick_id(d.coord), bricks.len());
                bricks.push(d);
            }
            let pending = frontier.len() + next.len();
            self.budget.check_triangles(tris, bricks.len(), pending)?;
            self.budget.check_cells(stats.cells_visited, pending)?;
            next.sort_unstable_by_key(|b| (b[2], b[1], b[0]));
            frontier.extend(next);
            if occlusion {
                self.sort_near_first(&mut frontier);
            }
        }
        Ok(())
    }
}

impl Ctx<'_> {
    /// Clear the leaves of brick `d` whose box (grown by the `f32` rounding of vertex
    /// positions) the visibility tests reject, and count the triangles left.
    fn cull_leaves(&self, d: &mut BrickData) {
        let mut occupied = 0u64;
        for &c in &d.cells {
            occupied |= 1 << leaf_of(c);
        }
        let start = d.coord.map(|x| x * B);
        let mut leaves = u64::MAX;
        let mut rest = occupied;
        while rest != 0 {
            let l = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            let lo = [l % SUB, (l / SUB) % SUB, l / (SUB * SUB)].map(|x| x * LEAF);
            let lo = [0, 1, 2].map(|a| start[a] + lo[a]);
            let hi = [0, 1, 2].map(|a| (lo[a] + LEAF).min(self.n[a] - 1));
            if !self.keeps(&self.corner_box(lo, hi).expanded(self.margin)) {
                leaves &= !(1u64 << l);
            }
        }
        if leaves & occupied != occupied {
            d.leaves = leaves;
            let table = case_table();
            d.kept =
                d.cells.iter().filter(|&&c| d.leaf_kept(c)).map(|&c| table.count((c & 0xff) as u8)).sum();
        }
    }
}

/// Bricks per wave under occlusion culling.
const OCCLUSION_WAVE: usize = 32;

impl Ctx<'_> {
    /// Sort `bricks` nearest the eye first (ties by lattice order).
    fn sort_near_first(&self, bricks: &mut [[usize; 3]]) {
        let mut keyed: Vec<(f64, [usize; 3])> = bricks.iter().map(|&b| (self.order(b), b)).collect();
        keyed.sort_by(|a, b| {
            a.0.total_cmp(&b.0).then((a.1[2], a.1[1], a.1[0]).cmp(&(b.1[2], b.1[1], b.1[0])))
        });
        for (dst, (_, b)) in bricks.iter_mut().zip(keyed) {
            *dst = b;
        }
    }

    /// The solid cells of a processed brick as world boxes.
    fn solid_boxes(&self, d: &BrickData) -> Vec<Aabb> {
        let start = d.coord.map(|x| x * B);
        d.solid
            .iter()
            .map(|[lo, hi]| {
                let g = |c: [u8; 3]| [0, 1, 2].map(|a| start[a] + usize::from(c[a]));
                self.corner_box(g(*lo), g(*hi))
            })
            .collect()
    }

    /// The bricks bounds prove inside, as solid boxes (in lattice order).
    fn add_interior_occluders(&self) {
        let Some(o) = self.opts.occlusion else { return };
        let mut ids: Vec<u64> = self.interior.keys().copied().collect();
        ids.sort_unstable();
        let boxes: Vec<Aabb> = ids
            .into_iter()
            .map(|id| {
                let b = [id & 0x1f_ffff, (id >> 21) & 0x1f_ffff, id >> 42].map(|x| x as usize);
                let hi = [0, 1, 2].map(|a| ((b[a] + 1) * B).min(self.n[a] - 1));
                self.corner_box(b.map(|x| x * B), hi)
            })
            .collect();
        o.add_solid(&boxes);
    }
}

impl Ctx<'_> {
    /// Whether [`PolygonizeOptions::cancel`](super::PolygonizeOptions::cancel) is set.
    fn cancelled(&self) -> bool {
        self.opts.cancel.is_some_and(|c| c.load(Ordering::Relaxed))
    }

    /// [`PolygonizeError::Cancelled`] once the cancel flag is set.
    pub(super) fn check_cancel(&self) -> Result<(), PolygonizeError> {
        if self.cancelled() {
            Err(PolygonizeError::Cancelled)
        } else {
            Ok(())
        }
    }
}
