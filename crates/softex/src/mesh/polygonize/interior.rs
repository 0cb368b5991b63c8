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
use crate::math::Aabb;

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

/// Relative amount a key's solo radius is shrunk by, and added to the level it must reach:
/// far above the rounding of the lattice's sums and of keys stored in `f32`.
const SOLO_SLACK: f64 = 1e-6;

impl Ctx<'_> {
    /// Boxes of lattice cells certainly inside, from the keys alone, before any brick is
    /// sampled: for each positive key, the lattice-aligned box inscribed in its *solo ball*,
    /// the ball around its centre where it alone brings `F` above `magic` (in lattice order of
    /// the keys; empty where some negative key reaches the box).
    ///
    /// Why the box's corners are inside: with no negative key reaching a point, every other
    /// key adds `≥ 0` there, so `F ≥` this key's value, and kernels decrease with distance
    /// (`t ≤ |p − centre| / (R·min(axes))`, for segments too: the distance to the segment is at
    /// most that to its midpoint). The box holds only lattice corners within the ball shrunk by
    /// [`SOLO_SLACK`], none on the lattice's outer layer (forced outside), so each of its cells
    /// has eight inside corners: no triangle lies in it and it is inside the mesh's solid, as
    /// the solid cells a brick reports are.
    pub(super) fn key_solid_boxes(&self) -> Vec<Aabb> {
        let count = self.reaches.len();
        let (mut negatives, mut total) = (Vec::new(), self.magic.abs());
        for k in 0..count {
            let r = self.reaches.get(k);
            total += r.strength.abs();
            if r.strength < 0.0 {
                negatives.push(r.support.expanded(self.margin));
            }
        }
        let positives = count - negatives.len();
        // The test of every box against every negative key's support is quadratic: beyond a
        // few million pairs, no boxes (they only speed culling up).
        if !negatives.is_empty() && (positives as u64) * (negatives.len() as u64) > 4_000_000 {
            return Vec::new();
        }
        let need = self.magic + SOLO_SLACK * self.magic.abs() + 1e-9 * total;
        // Solo radii depend only on the kernel and the strength: many keys share them.
        let mut solo: FxMap<(u8, u64), f64> = FxMap::default();
        let mut out = Vec::new();
        for k in 0..count {
            let r = self.reaches.get(k);
            if r.strength <= 0.0 {
                continue;
            }
            let t = *solo
                .entry((r.kernel as u8, r.strength.to_bits()))
                .or_insert_with(|| solo_reach(r.kernel, r.strength, need));
            let radius = t * r.min_scale * (1.0 - SOLO_SLACK) - self.margin;
            if !(radius > 0.0) {
                continue;
            }
            let half = radius / 3f64.sqrt();
            let mut lo = [0usize; 3];
            let mut hi = [0usize; 3];
            let mut ok = true;
            for a in 0..3 {
                let g0 = ((r.center[a] - half - self.grid.origin[a]) / self.h).ceil().max(1.0);
                let g1 =
                    ((r.center[a] + half - self.grid.origin[a]) / self.h).floor().min((self.n[a] - 2) as f64);
                if !(g1 > g0) {
                    ok = false;
                    break;
                }
                (lo[a], hi[a]) = (g0 as usize, g1 as usize);
            }
            if !ok {
                continue;
            }
            let bx = self.corner_box(lo, hi);
            // Rounding of the corners' positions: checked, not assumed.
            if box_distances(&bx, r.center).1 > radius {
                continue;
            }
            let near = bx.expanded(self.margin);
            if negatives.iter().any(|n| n.min.cmple(near.max).all() && near.min.cmple(n.max).all()) {
                continue;
            }
            out.push(bx);
        }
        out
    }
}

/// The largest `t ∈ [0, 1)` (to within 2⁻⁴⁰) with `strength · K(t²) ≥ need`, where `K` decreases:
/// the reach of a key's solo iso-surface in units of its radius; 0 where even its centre falls short.
fn solo_reach(kernel: crate::model::Kernel, strength: f64, need: f64) -> f64 {
    if strength * kernel.value_sq(0.0) < need {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if strength * kernel.value_sq(mid * mid) >= need {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::super::lattice::Ctx;
    use super::super::PolygonizeOptions;
    use crate::model::Kernel;
    use crate::scene::Scene;

    /// Every lattice corner of every key box is inside, by the values the bricks sample
    /// (`sample_lattice` over every key), and none lies on the lattice's outer layer.
    fn check(src: &str, cell: f64) -> usize {
        let scene = Scene::from_toml_str(src, "test.toml").unwrap_or_else(|e| panic!("{e}"));
        let field = scene.model.try_field().unwrap();
        let opts = PolygonizeOptions::DEFAULT;
        let clip = field.bounds().expanded(cell);
        let ctx = Ctx::new(&field, &opts, clip, cell).unwrap();
        let keys: Vec<u32> = (0..field.key_count() as u32).collect();
        let boxes = ctx.key_solid_boxes();
        for b in &boxes {
            let lo = [0, 1, 2].map(|a| ((b.min[a] - ctx.grid.origin[a]) / cell).round() as usize);
            let hi = [0, 1, 2].map(|a| ((b.max[a] - ctx.grid.origin[a]) / cell).round() as usize);
            assert_eq!(ctx.corner_box(lo, hi), *b, "lattice-aligned");
            assert!((0..3).all(|a| lo[a] >= 1 && hi[a] + 2 <= ctx.n[a] && lo[a] < hi[a]));
            let dims = [0, 1, 2].map(|a| hi[a] - lo[a] + 1);
            let mut vals = vec![0.0; dims.iter().product()];
            field.sample_lattice(&ctx.grid, lo, dims, &keys, &mut vals);
            for (i, v) in vals.iter().enumerate() {
                assert!(*v > field.magic(), "corner {i} of {b:?}: {v} in {src}");
            }
        }
        boxes.len()
    }

    #[test]
    fn a_key_alone_gives_its_inscribed_box() {
        // Wyvill, strength 1, magic 0.5: the solo sphere has radius R/2 = 0.5.
        let n = check("[[key]]\nposition = [0.1, 0.2, 0.3]\nradius = 1.0\n", 0.02);
        assert_eq!(n, 1);
        // Below magic alone: no box; a negative key near: none either.
        assert_eq!(check("[[key]]\nposition = [0, 0, 0]\nradius = 1.0\nstrength = 0.4\n", 0.02), 0);
        let src =
            "[[key]]\nposition = [0, 0, 0]\nradius = 1.0\n[[key]]\nposition = [0.9, 0, 0]\nradius = 1.0\n\
                   strength = -1.0\n[[key]]\nposition = [5, 0, 0]\nradius = 1.0\n";
        assert_eq!(check(src, 0.05), 1, "only the key the negative one does not reach");
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

        /// Random keys of every kernel and shape, some negative, at random cells and thresholds.
        #[test]
        fn key_boxes_hold_only_inside_corners(
            keys in prop::collection::vec((
                (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 0.2f64..0.9, -0.6f64..2.5, 0usize..5,
                prop::option::of(0.1f64..0.8), (0.5f64..1.5, 0.5f64..1.5, 0.5f64..1.5),
                (0.0f64..90.0, 0.0f64..90.0),
            ), 1..8),
            magic in 0.1f64..0.9,
            cell in 0.03f64..0.12,
        ) {
            let mut src = format!("magic = {magic}\n");
            for ((x, y, z), r, s, kernel, length, axes, rot) in keys {
                let s = if s.abs() < 0.05 { 1.0 } else { s };
                src.push_str(&format!(
                    "[[key]]\nposition = [{x}, {y}, {z}]\nradius = {r}\nstrength = {s}\nkernel = \"{}\"\n\
                     axes = [{}, {}, {}]\nrotation = [{}, {}, 0]\n",
                    Kernel::ALL[kernel].name(), axes.0, axes.1, axes.2, rot.0, rot.1
                ));
                if let Some(l) = length {
                    src.push_str(&format!("shape = \"segment\"\nlength = {l}\n"));
                }
            }
            check(&src, cell);
        }
    }
}
