//! The lattice and what every phase shares: the context (`Ctx`: lattice, clip box, `δ`,
//! margins, key reaches), the coarse key bins, and the one test of which keys may matter in a box.

use glam::DVec3;

use super::budget::Budget;
use super::{PolygonizeError, PolygonizeOptions, B};
use crate::math::hash::FxMap;
use crate::math::Aabb;
use crate::model::{Field, GridSpec, KeyReach};

/// The hash key of brick (or bin) coordinates `b`.
pub(super) fn brick_id(b: [usize; 3]) -> u64 {
    (b[0] as u64) | ((b[1] as u64) << 21) | ((b[2] as u64) << 42)
}

/// Everything the phases share: the field and options, the lattice laid over the clip box, the
/// keys' conservative reaches and their coarse bins.
pub(super) struct Ctx<'a> {
    pub(super) field: &'a Field,
    pub(super) opts: &'a PolygonizeOptions<'a>,
    pub(super) magic: f64,
    /// Global lattice: point `g` is `grid.point(g)`; corners with an index 0 or `n − 1` lie
    /// outside the clip box.
    pub(super) grid: GridSpec,
    pub(super) n: [usize; 3],
    /// Bricks per axis.
    pub(super) nb: [usize; 3],
    pub(super) clip: Aabb,
    /// The mesh's origin ([`Mesh::origin`](crate::mesh::Mesh::origin)): vertex positions are
    /// stored as `f32` offsets from it. Zero unless world `f32` positions would be too coarse.
    pub(super) origin: DVec3,
    pub(super) h: f64,
    /// Smallest edge parameter (and 1 − largest).
    pub(super) delta: f64,
    /// Slack for box tests against key supports (covers `f32` rounding of positions).
    pub(super) margin: f64,
    pub(super) reaches: Reaches<'a>,
    bins: KeyBins,
    /// Bricks whose every corner bounds prove inside (`interior.rs`), by brick id.
    pub(super) interior: FxMap<u64, ()>,
    /// The caps on cells and triangles, and the errors past them.
    pub(super) budget: Budget,
}

/// The keys' conservative reaches ([`Field::key_reach`]), read from the compiled keys when
/// asked rather than held (120 bytes a key: a million particles' worth is 120 MB).
#[derive(Clone, Copy)]
pub(super) struct Reaches<'a>(&'a Field);

impl Reaches<'_> {
    /// Key `k`'s reach.
    #[inline]
    pub(super) fn get(&self, k: usize) -> KeyReach {
        self.0.key_reach(k)
    }

    /// Number of keys.
    pub(super) fn len(&self) -> usize {
        self.0.key_count()
    }
}

/// Keys listed by coarse bins of `2^shift` bricks per axis.
struct KeyBins {
    shift: u32,
    ranges: FxMap<u64, (u32, u32)>,
    keys: Vec<u32>,
}

/// One `f32` ulp at `|x|` (at least the smallest normal's).
fn ulp32(x: f64) -> f64 {
    let f = (x.abs() as f32).clamp(f32::MIN_POSITIVE, f32::MAX / 2.0);
    f64::from(f32::from_bits(f.to_bits() + 1)) - f64::from(f)
}

impl<'a> Ctx<'a> {
    /// Lay the lattice over `clip` at spacing `h`: one corner outside the box on each side,
    /// the rest centred in it; then `δ`, the margin and the key bins.
    pub(super) fn new(
        field: &'a Field,
        opts: &'a PolygonizeOptions<'a>,
        clip: Aabb,
        h: f64,
    ) -> Result<Ctx<'a>, PolygonizeError> {
        let budget = Budget::new(opts, h);
        let size = clip.size();
        let mut n = [0usize; 3];
        let mut origin = DVec3::ZERO;
        for a in 0..3 {
            let cells = (size[a] / h).floor();
            budget.check_axis(cells, size)?;
            let n_in = cells as usize + 1;
            let slack = size[a] - (n_in - 1) as f64 * h;
            origin[a] = clip.min[a] + 0.5 * slack - h;
            n[a] = n_in + 2;
        }
        let grid = GridSpec { origin, spacing: DVec3::splat(h), dims: n };
        let top = grid.point(n[0] - 1, n[1] - 1, n[2] - 1);
        let mut far = top.abs().max(origin.abs()).max_element();
        // Near the origin vertices are stored in world coordinates (so meshes there are what
        // they always were); farther out, where world `f32` positions would be too coarse for
        // the cell, relative to a local origin at a lattice corner near the lattice's centre.
        let mut local = DVec3::ZERO;
        if 3.0 * ulp32(far) / h > 0.01 {
            let mid = n.map(|c| c / 2);
            local = grid.point(mid[0], mid[1], mid[2]);
            far = (top - local).abs().max((origin - local).abs()).max_element();
        }
        let delta_abs = 3.0 * ulp32(far);
        let delta = (delta_abs / h).max(1e-9);
        if delta > 0.01 {
            return Err(PolygonizeError::BelowPrecision { cell: h, coordinate: far });
        }
        let nb = n.map(|c| (c - 1).div_ceil(B));
        let reaches = Reaches(field);
        let margin = 4.0 * ulp32(far) + 1e-9 * h;
        let bins = KeyBins::new(reaches, &grid, nb, h, margin);
        Ok(Ctx {
            field,
            opts,
            magic: field.magic(),
            grid,
            n,
            nb,
            clip,
            origin: local,
            h,
            delta,
            margin,
            reaches,
            bins,
            interior: FxMap::default(),
            budget,
        })
    }

    /// `p` as stored in the mesh: its `f32` offset from the mesh's origin.
    #[inline]
    pub(super) fn local(&self, p: DVec3) -> glam::Vec3 {
        if self.origin == DVec3::ZERO {
            p.as_vec3()
        } else {
            (p - self.origin).as_vec3()
        }
    }

    /// The world point a stored position `v` stands for (exactly, in `f64`).
    #[inline]
    pub(super) fn world(&self, v: glam::Vec3) -> DVec3 {
        // Without an origin, no addition: `0.0 + -0.0` would turn a `-0.0` into `+0.0`.
        if self.origin == DVec3::ZERO {
            v.as_dvec3()
        } else {
            self.origin + v.as_dvec3()
        }
    }

    /// Does corner `g` lie outside the clip box (so it counts as outside)?
    pub(super) fn forced(&self, g: [usize; 3]) -> bool {
        (0..3).any(|a| g[a] == 0 || g[a] == self.n[a] - 1)
    }

    /// World position of corner `g`.
    pub(super) fn point(&self, g: [usize; 3]) -> DVec3 {
        self.grid.point(g[0], g[1], g[2])
    }

    /// World box of lattice corners `lo..=hi`.
    pub(super) fn corner_box(&self, lo: [usize; 3], hi: [usize; 3]) -> Aabb {
        Aabb::new(self.point(lo), self.point(hi))
    }

    /// First corner and corner counts of brick `b`.
    pub(super) fn brick_block(&self, b: [usize; 3]) -> ([usize; 3], [usize; 3]) {
        let start = b.map(|x| x * B);
        let dims = [0, 1, 2].map(|a| (B + 1).min(self.n[a] - start[a]));
        (start, dims)
    }

    /// Whether brick `b`'s triangles are kept by [`PolygonizeOptions::visible`] (always, without
    /// one): its cells' box, grown by the `f32` rounding of vertex positions.
    pub(super) fn emits(&self, b: [usize; 3]) -> bool {
        let hi = [0, 1, 2].map(|a| ((b[a] + 1) * B).min(self.n[a] - 1));
        self.keeps(&self.corner_box(b.map(|x| x * B), hi).expanded(self.margin))
    }

    /// The visibility filter and the occlusion test on `bx`.
    pub(super) fn keeps(&self, bx: &Aabb) -> bool {
        self.opts.visible.is_none_or(|keep| keep(bx)) && self.opts.occlusion.is_none_or(|o| o.keeps(bx))
    }

    /// The processing order of brick `b` under occlusion culling (nearest first).
    pub(super) fn order(&self, b: [usize; 3]) -> f64 {
        let hi = [0, 1, 2].map(|a| ((b[a] + 1) * B).min(self.n[a] - 1));
        self.opts.occlusion.map_or(0.0, |o| o.order(&self.corner_box(b.map(|x| x * B), hi)))
    }

    /// Whether any brick of `lo .. lo + size` (in bricks) may be processed: it emits, or owns
    /// a vertex of a brick that emits (those lie at −x, −y, −z of it). One test of the union of
    /// their boxes: the filter is monotone in the box (a box it keeps keeps every box around it).
    pub(super) fn may_process(&self, lo: [usize; 3], size: usize) -> bool {
        if self.opts.visible.is_none() && self.opts.occlusion.is_none() {
            return true;
        }
        let first = lo.map(|x| x.saturating_sub(1) * B);
        let hi = [0, 1, 2].map(|a| ((lo[a] + size) * B).min(self.n[a] - 1));
        self.keeps(&self.corner_box(first, hi).expanded(self.margin))
    }

    /// Keys listed in the bin of brick `b` whose support box meets the corner box `lo..=hi`
    /// (which must lie in one bin), into `out` (cleared first): the keys a lattice sample there
    /// is summed over.
    pub(super) fn brick_keys(&self, b: [usize; 3], lo: [usize; 3], hi: [usize; 3], out: &mut Vec<u32>) {
        out.clear();
        let bin = b.map(|x| x >> self.bins.shift);
        let Some(&(s, e)) = self.bins.ranges.get(&brick_id(bin)) else { return };
        let bx = self.corner_box(lo, hi).expanded(self.margin);
        for &k in &self.bins.keys[s as usize..e as usize] {
            if boxes_meet(&self.reaches.get(k as usize).support, &bx) {
                out.push(k);
            }
        }
    }

    /// Keys of `from` that may be nonzero in the corner box `lo..=hi`, into `out` (cleared
    /// first): those whose support box meets it and whose centre comes within their reach of
    /// it, both within `margin`.
    pub(super) fn keys_near(&self, from: &[u32], lo: [usize; 3], hi: [usize; 3], out: &mut Vec<u32>) {
        out.clear();
        let bx = self.corner_box(lo, hi).expanded(self.margin);
        for &k in from {
            let r = self.reaches.get(k as usize);
            if boxes_meet(&r.support, &bx) && box_distances(&bx, r.center).0 < r.outer + self.margin {
                out.push(k);
            }
        }
    }
}

fn boxes_meet(a: &Aabb, b: &Aabb) -> bool {
    a.min.cmple(b.max).all() && b.min.cmple(a.max).all()
}

/// Distance from `p` to the nearest and farthest points of `b`.
pub(super) fn box_distances(b: &Aabb, p: DVec3) -> (f64, f64) {
    let near = (b.min - p).max(p - b.max).max(DVec3::ZERO);
    let far = (p - b.min).abs().max((b.max - p).abs());
    (near.length(), far.length())
}

impl KeyBins {
    fn new(reaches: Reaches<'_>, grid: &GridSpec, nb: [usize; 3], h: f64, margin: f64) -> KeyBins {
        let bh = h * B as f64;
        let brick_range = |r: &KeyReach| -> [(usize, usize); 3] {
            [0, 1, 2].map(|a| {
                let lo = ((r.support.min[a] - margin - grid.origin[a]) / bh).floor();
                let hi = ((r.support.max[a] + margin - grid.origin[a]) / bh).floor();
                let top = (nb[a] - 1) as f64;
                (lo.clamp(0.0, top) as usize, hi.clamp(0.0, top) as usize)
            })
        };
        // Brick ranges as `u32` (bricks per axis stay below 2²¹, see `brick_id`): half the
        // bytes, and these are per key.
        let ranges: Vec<[[u32; 2]; 3]> = (0..reaches.len())
            .map(|k| brick_range(&reaches.get(k)).map(|(lo, hi)| [lo as u32, hi as u32]))
            .collect();
        // Coarsen until the (bin, key) pairs stay proportional to the key count.
        let budget = (64 * reaches.len()).max(1 << 16) as u64;
        let bins_of = |r: &[[u32; 2]; 3], shift: u32| r.map(|[lo, hi]| (lo >> shift)..=(hi >> shift));
        let mut shift = 0u32;
        loop {
            let pairs: u64 = ranges
                .iter()
                .map(|r| {
                    bins_of(r, shift).iter().map(|b| u64::from(b.end() - b.start() + 1)).product::<u64>()
                })
                .sum();
            if pairs <= budget || shift >= 20 {
                break;
            }
            shift += 1;
        }
        // A counting sort, by bin and within a bin by key: each bin's keys in ascending order,
        // the bins laid out in ascending id, as a sort of the (bin, key) pairs would give, but
        // without holding the pairs (16 bytes each, several per key).
        let each_bin = |r: &[[u32; 2]; 3], f: &mut dyn FnMut(u64)| {
            let [bx, by, bz] = bins_of(r, shift);
            for z in bz {
                for y in by.clone() {
                    for x in bx.clone() {
                        f(brick_id([x, y, z].map(|v| v as usize)));
                    }
                }
            }
        };
        let mut count: FxMap<u64, (u32, u32)> = FxMap::default();
        for r in &ranges {
            each_bin(r, &mut |id| count.entry(id).or_insert((0, 0)).1 += 1);
        }
        let mut ids: Vec<u64> = count.keys().copied().collect();
        ids.sort_unstable();
        let mut total = 0u32;
        for id in &ids {
            let c = count.get_mut(id).expect("counted");
            let n = c.1;
            *c = (total, total);
            total += n;
        }
        drop(ids);
        let mut keys = vec![0u32; total as usize];
        for (k, r) in ranges.iter().enumerate() {
            each_bin(r, &mut |id| {
                let c = count.get_mut(&id).expect("counted");
                keys[c.1 as usize] = k as u32;
                c.1 += 1;
            });
        }
        KeyBins { shift, ranges: count, keys }
    }
}

#[cfg(test)]
mod tests {
    use super::ulp32;

    #[test]
    fn ulp32_is_an_f32_step() {
        assert_eq!(ulp32(1.0), f64::from(f32::EPSILON));
        assert!(ulp32(0.0) > 0.0);
    }
}
