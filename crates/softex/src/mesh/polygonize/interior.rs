//! Bricks certainly inside: proved by conservative lower bounds of the field over each 4³-cell
//! leaf of the brick, without sampling its lattice. Key-centre walks pass through them without
//! sampling, and neither the walks nor the bound search start there.
//!
//! Why leaves and not the brick: at the default cell (`R/8`) a brick is `2R` across, so no key
//! is certain to reach all of it, and a bound over the whole brick can never prove it inside;
//! over a leaf (`R/2` across) the keys within about `R/2` of it already do, in a dense key set.

use rayon::prelude::*;

use super::lattice::{box_distances, brick_id, Ctx};
use super::{B, LEAF, SUB};
use crate::math::hash::FxMap;

/// Centre buckets per brick axis: one per leaf, and one leaf of halo on each side.
const HALO: usize = SUB + 2;

/// Per-thread buffers of [`Ctx::certainly_inside`].
#[derive(Default)]
pub(super) struct Buckets {
    keys: Vec<u32>,
    /// `starts[c]..starts[c + 1]` is bucket `c`'s range in `sorted`.
    starts: Vec<u32>,
    sorted: Vec<u32>,
    slot: Vec<u8>,
}

impl Ctx<'_> {
    /// The bricks holding the walk start of some positive key whose every corner bounds prove
    /// inside (by brick id): the bricks of a dense key set's interior.
    pub(super) fn interior_bricks(&self) -> FxMap<u64, ()> {
        let mut starts: Vec<u64> = (0..self.reaches.len())
            .filter(|&k| self.reaches.get(k).strength > 0.0)
            .map(|k| brick_id(self.walk_start(self.reaches.get(k).center).1))
            .collect();
        starts.sort_unstable();
        starts.dedup();
        let inside: Vec<bool> = starts
            .par_iter()
            .map_init(Buckets::default, |s, &id| self.certainly_inside(unpack(id), s))
            .collect();
        starts.into_iter().zip(inside).filter(|p| p.1).map(|(id, _)| (id, ())).collect()
    }

    /// Is every corner of brick `b` (its 17³, faces included) certainly inside and in the clip
    /// box? Each leaf's lower bound sums, over positive keys whose centre lies in the leaf or a
    /// neighbouring one, the key's value at its farthest point of the leaf (kernels decrease
    /// with distance); leaving other positive keys out only lowers the bound. A brick with a
    /// negative key near it is never called inside (a negative key would have to be counted
    /// at its nearest point, everywhere it reaches; such bricks are left to sampling).
    pub(super) fn certainly_inside(&self, b: [usize; 3], s: &mut Buckets) -> bool {
        let (start, dims) = self.brick_block(b);
        // A brick touching the lattice's outer layer holds corners outside the clip box.
        if dims != [B + 1; 3] || (0..3).any(|a| start[a] == 0 || start[a] + B >= self.n[a] - 1) {
            return false;
        }
        let hi = start.map(|x| x + B);
        self.brick_keys(b, start, hi, &mut s.keys);
        let mut total = self.magic.abs();
        for &k in &s.keys {
            let st = self.reaches.get(k as usize).strength;
            if st < 0.0 {
                return false;
            }
            total += st;
        }
        // The slack the bound search allows for rounding, over every key that may touch the brick.
        let tol = 1e-9 * total;
        let need = self.magic + tol;
        // Counting sort of the keys by the leaf bucket holding their centre (halo included).
        let leaf_w = LEAF as f64 * self.h;
        let lo_world = self.point(start);
        s.slot.clear();
        s.starts.clear();
        s.starts.resize(HALO * HALO * HALO + 1, 0);
        for &k in &s.keys {
            let c = self.reaches.get(k as usize).center;
            let mut slot = 0usize;
            let mut ok = true;
            for a in (0..3).rev() {
                let x = ((c[a] - lo_world[a]) / leaf_w).floor() + 1.0;
                if !(0.0..HALO as f64).contains(&x) {
                    ok = false;
                    break;
                }
                slot = slot * HALO + x as usize;
            }
            let slot = if ok { slot } else { usize::from(u8::MAX) };
            s.slot.push(slot as u8);
            if ok {
                s.starts[slot + 1] += 1;
            }
        }
        for i in 1..s.starts.len() {
            s.starts[i] += s.starts[i - 1];
        }
        s.sorted.clear();
        s.sorted.resize(s.starts[HALO * HALO * HALO] as usize, 0);
        let mut fill = s.starts.clone();
        for (&k, &slot) in s.keys.iter().zip(&s.slot) {
            if slot != u8::MAX {
                let f = &mut fill[slot as usize];
                s.sorted[*f as usize] = k;
                *f += 1;
            }
        }
        for lz in 0..SUB {
            for ly in 0..SUB {
                for lx in 0..SUB {
                    let l = [lx, ly, lz];
                    let llo = [0, 1, 2].map(|a| start[a] + l[a] * LEAF);
                    if !self.box_inside(s, l, llo, LEAF, need) {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// Is the corner box `lo ..= lo + size` (inside leaf `l` of the brick) certainly inside?
    /// Its lower bound from the keys bucketed in the leaf's neighbourhood, or, failing that,
    /// those of its eight halves, down to single cells (smaller boxes have nearer far points).
    fn box_inside(&self, s: &Buckets, l: [usize; 3], lo: [usize; 3], size: usize, need: f64) -> bool {
        let bx = self.corner_box(lo, lo.map(|x| x + size));
        let mut lb = 0.0;
        for dz in 0..3 {
            for dy in 0..3 {
                let row = l[0] + HALO * ((l[1] + dy) + HALO * (l[2] + dz));
                let (r0, r1) = (s.starts[row] as usize, s.starts[row + 3] as usize);
                for &k in &s.sorted[r0..r1] {
                    let r = self.reaches.get(k as usize);
                    let t = box_distances(&bx, r.center).1 / r.min_scale;
                    lb += r.strength * r.kernel.value_sq(t * t);
                    if lb > need {
                        return true;
                    }
                }
            }
        }
        if size == 1 {
            return false;
        }
        let half = size / 2;
        (0..8).all(|c| {
            let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
            self.box_inside(s, l, [0, 1, 2].map(|a| lo[a] + o[a] * half), half, need)
        })
    }
}

/// The brick coordinates of a brick id.
fn unpack(id: u64) -> [usize; 3] {
    let m = (1u64 << 21) - 1;
    [(id & m) as usize, ((id >> 21) & m) as usize, (id >> 42) as usize]
}
