//! A bounding-volume hierarchy over boxes (the keys' support boxes), for per-ray culling.
//!
//! Built once, top-down: each node splits its items at the median of their box centres along
//! the longest axis of those centres, down to leaves of at most [`LEAF_SIZE`] items. Nodes are
//! stored depth first (a node's left child follows it; it records where its right child is),
//! so a traversal is a loop over one array with a small fixed stack and no allocation.
//!
//! The build is a deterministic function of the boxes (no threads, no hashing), and a query
//! reports items in the same order every time for the same ray.

use glam::DVec3;

use crate::math::Aabb;

/// Most items in a leaf.
pub const LEAF_SIZE: usize = 4;

/// Room on the traversal stack: at most two entries per level of a tree (the median split
/// halves the items at each level, so a tree over `n` items is about `log2(n / LEAF_SIZE)`
/// deep; 64 levels is far beyond any key count).
const MAX_DEPTH: usize = 128;

#[derive(Debug, Clone, Copy)]
struct Node {
    /// `[min.x, min.y, min.z, max.x, max.y, max.z]`.
    bounds: [f64; 6],
    /// Leaf: first item in `items`. Inner node: index of the right child.
    index: u32,
    /// Leaf: number of items (> 0). Inner node: 0.
    count: u32,
}

/// A bounding-volume hierarchy over a list of boxes; queries return box indices.
#[derive(Debug, Clone, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    items: Vec<u32>,
    /// The box of each entry of `items` (as [`Node::bounds`]): leaves test their items one by
    /// one.
    boxes: Vec<[f64; 6]>,
}

impl Bvh {
    /// Build over `boxes`; item `i` is `boxes[i]`. Empty boxes are left out.
    #[must_use]
    pub fn new(boxes: &[Aabb]) -> Bvh {
        let mut items: Vec<u32> =
            (0..boxes.len() as u32).filter(|&i| !boxes[i as usize].is_empty()).collect();
        let centres: Vec<DVec3> = boxes.iter().map(Aabb::center).collect();
        let mut nodes = Vec::with_capacity(2 * items.len() / LEAF_SIZE + 1);
        if !items.is_empty() {
            build(boxes, &centres, &mut items, 0, &mut nodes);
        }
        let boxes = items.iter().map(|&i| corners(&boxes[i as usize])).collect();
        Bvh { nodes, items, boxes }
    }

    /// Append to `out` every item whose box the ray `origin + s·dir`, `s ∈ [s_min, s_max]`,
    /// meets (a ray touching a box's face, or lying in its plane, counts as meeting it), in
    /// the order of [`Bvh::walk`]. `dir` need not be unit length; components may be zero.
    /// (The tests' view of a walk.)
    #[cfg(test)]
    pub fn collect(&self, origin: DVec3, dir: DVec3, s_min: f64, s_max: f64, out: &mut Vec<u32>) {
        self.walk(origin, dir, s_min, s_max, |event| {
            if let Walk::Item(i) = event {
                out.push(i);
            }
            false
        });
    }

    /// Walk the items whose box the ray meets (as [`Bvh::collect`]), nearest subtree first.
    ///
    /// `visit` gets [`Walk::Item`] for each such item and, after each leaf that had one, a
    /// [`Walk::Frontier`]`(f)`: every item not reported yet has its box entry at `s ≥ f`
    /// (frontiers never decrease; the last is `s_max`). Returning `true` stops the walk.
    pub fn walk(&self, origin: DVec3, dir: DVec3, s_min: f64, s_max: f64, visit: impl FnMut(Walk) -> bool) {
        self.walk_grown(origin, dir, s_min, s_max, 0.0, visit);
    }

    /// [`Bvh::walk`] against every box grown by `grow ≥ 0` on each side: the items whose grown
    /// box the ray meets, and frontiers in terms of the grown boxes' entries. A ray that stays
    /// within `grow` of this one (at equal parameters `s`) meets only listed items, and enters
    /// an item's box no earlier than the frontier reported before it: one walk serves a bundle
    /// of nearby rays.
    pub fn walk_grown(
        &self,
        origin: DVec3,
        dir: DVec3,
        s_min: f64,
        s_max: f64,
        grow: f64,
        mut visit: impl FnMut(Walk) -> bool,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let mut cursor = self.cursor(origin, dir, s_min, s_max, grow);
        loop {
            match self.resume(&mut cursor, &mut |i| visit(Walk::Item(i))) {
                Leaf::Stopped => return,
                Leaf::Met(frontier) => {
                    if visit(Walk::Frontier(frontier)) {
                        return;
                    }
                }
                Leaf::End => break,
            }
        }
        visit(Walk::Frontier(s_max));
    }

    /// A walk of [`Bvh::walk_grown`] not started yet, to be run leaf by leaf with
    /// [`Bvh::resume`].
    pub(super) fn cursor(&self, origin: DVec3, dir: DVec3, s_min: f64, s_max: f64, grow: f64) -> Cursor {
        // Slab test with the near plane of each axis chosen by the direction's sign, as
        // `t = plane·inv − origin·inv`. A zero component gets `inv = 1e200`: its slab distances
        // are then huge or infinite with the right signs, 0 when the origin lies on the plane
        // (never NaN, so plain comparisons do). Growing a box moves each plane by `grow`
        // outwards, i.e. the ray's origin by `grow` inwards along each axis (`o` below).
        let slabs = Slabs::new(origin, dir, s_min, s_max, grow);
        let mut cursor = Cursor { slabs, stack: [(0, 0.0); MAX_DEPTH], top: 0 };
        if let Some(root) = self.nodes.first() {
            if let Some(t) = cursor.slabs.entry(&root.bounds) {
                cursor.stack[0] = (0, t);
                cursor.top = 1;
            }
        }
        cursor
    }

    /// Run the walk of `cursor` up to the end of the next leaf holding an item the ray meets,
    /// passing those items to `visit` (nearest subtree first; `true` stops the walk there):
    /// [`Leaf::Met`] with the frontier after that leaf, or [`Leaf::End`] when no such leaf is
    /// left. The walk takes up where it stopped, so resuming until the end reports what
    /// [`Bvh::walk_grown`] reports, in its order.
    pub(super) fn resume(&self, cursor: &mut Cursor, visit: &mut impl FnMut(u32) -> bool) -> Leaf {
        let Cursor { slabs, stack, top } = cursor;
        let entry = |b: &[f64; 6]| slabs.entry(b);
        while *top > 0 {
            *top -= 1;
            let (node, _) = stack[*top];
            let n = &self.nodes[node as usize];
            if n.count > 0 {
                let start = n.index as usize;
                let mut any = false;
                for k in start..start + n.count as usize {
                    if entry(&self.boxes[k]).is_some() {
                        any = true;
                        if visit(self.items[k]) {
                            return Leaf::Stopped;
                        }
                    }
                }
                if any {
                    return Leaf::Met(stack[..*top].iter().fold(slabs.s_max, |f, &(_, t)| f.min(t)));
                }
                continue;
            }
            let (l, r) = (node + 1, n.index);
            let (ln, rn) = (&self.nodes[l as usize], &self.nodes[r as usize]);
            match (entry(&ln.bounds), entry(&rn.bounds)) {
                (Some(tl), Some(tr)) => {
                    // The nearer child on top of the stack.
                    let (near, far) = if tl <= tr { ((l, tl), (r, tr)) } else { ((r, tr), (l, tl)) };
                    stack[*top] = far;
                    stack[*top + 1] = near;
                    *top += 2;
                }
                (Some(tl), None) => {
                    stack[*top] = (l, tl);
                    *top += 1;
                }
                (None, Some(tr)) => {
                    stack[*top] = (r, tr);
                    *top += 1;
                }
                (None, None) => {}
            }
        }
        Leaf::End
    }
}

/// What a walk of the key hierarchy reports, key by key in order of entry along the ray (a
/// recorded walk, [`Tracer::bundle`](crate::Tracer::bundle), replays it for nearby rays).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Walk {
    /// An item whose box the ray meets.
    Item(u32),
    /// Every item not reported yet has its box entry at or beyond this ray parameter.
    Frontier(f64),
}

/// Where [`Bvh::resume`] stopped.
pub(super) enum Leaf {
    /// A leaf held items the ray meets; every item not reported yet has its box entry at or
    /// beyond this frontier.
    Met(f64),
    /// `visit` stopped the walk.
    Stopped,
    /// No item is left.
    End,
}

/// A walk of the hierarchy in progress (see [`Bvh::cursor`]): the ray and the nodes still to
/// visit, nearest on top.
#[derive(Debug, Clone)]
pub(super) struct Cursor {
    slabs: Slabs,
    stack: [(u32, f64); MAX_DEPTH],
    top: usize,
}

/// A ray prepared for slab tests.
#[derive(Debug, Clone)]
struct Slabs {
    inv: [f64; 3],
    /// `origin·inv`, per axis, for the near planes (moved out by the growth).
    o: [f64; 3],
    /// The same for the far planes.
    o_far: [f64; 3],
    near_ix: [usize; 3],
    far_ix: [usize; 3],
    s_min: f64,
    s_max: f64,
}

impl Slabs {
    fn new(origin: DVec3, dir: DVec3, s_min: f64, s_max: f64, grow: f64) -> Slabs {
        let inv = [dir.x, dir.y, dir.z].map(|c| if c == 0.0 { 1e200 } else { 1.0 / c });
        let near_ix = [0, 1, 2].map(|a| if inv[a] < 0.0 { a + 3 } else { a });
        // Near plane `b_min − grow` (positive direction) is `b_min·inv − (origin + grow)·inv`;
        // with a negative direction the near plane is `b_max + grow`, the same shift with the
        // sign of `inv`. Far planes shift the other way.
        let sign = |a: usize| if inv[a] < 0.0 { -1.0 } else { 1.0 };
        let o = [0, 1, 2].map(|a| (origin[a] + sign(a) * grow) * inv[a]);
        let o_far = [0, 1, 2].map(|a| (origin[a] - sign(a) * grow) * inv[a]);
        Slabs {
            inv,
            o,
            o_far,
            near_ix,
            far_ix: near_ix.map(|i| if i >= 3 { i - 3 } else { i + 3 }),
            s_min,
            s_max,
        }
    }

    /// The entry distance of the ray into the box, if it meets it.
    #[inline(always)]
    fn entry(&self, b: &[f64; 6]) -> Option<f64> {
        let (inv, o, of) = (&self.inv, &self.o, &self.o_far);
        let (n, f) = (&self.near_ix, &self.far_ix);
        let near = max(
            max(self.s_min, b[n[0]] * inv[0] - o[0]),
            max(b[n[1]] * inv[1] - o[1], b[n[2]] * inv[2] - o[2]),
        );
        let far = min(
            min(self.s_max, b[f[0]] * inv[0] - of[0]),
            min(b[f[1]] * inv[1] - of[1], b[f[2]] * inv[2] - of[2]),
        );
        (near <= far).then_some(near)
    }
}

fn corners(b: &Aabb) -> [f64; 6] {
    [b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z]
}

#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// Build the subtree over `items` (indices into `boxes`, which start at `offset` in the final
/// item array), appending its nodes depth first.
fn build(boxes: &[Aabb], centres: &[DVec3], items: &mut [u32], offset: usize, nodes: &mut Vec<Node>) {
    let bounds = items.iter().fold(Aabb::EMPTY, |b, &i| b.union(&boxes[i as usize]));
    let me = nodes.len();
    nodes.push(Node { bounds: corners(&bounds), index: offset as u32, count: items.len() as u32 });
    if items.len() <= LEAF_SIZE {
        return;
    }
    let (lo, hi) = items.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &i| {
        (lo.min(centres[i as usize]), hi.max(centres[i as usize]))
    });
    let extent = hi - lo;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let mid = items.len() / 2;
    // Ties broken by index, so the split is a function of the boxes alone.
    items.select_nth_unstable_by(mid, |&a, &b| {
        centres[a as usize][axis].total_cmp(&centres[b as usize][axis]).then(a.cmp(&b))
    });
    let (left, right) = items.split_at_mut(mid);
    build(boxes, centres, left, offset, nodes);
    let right_index = nodes.len() as u32;
    build(boxes, centres, right, offset + mid, nodes);
    nodes[me].index = right_index;
    nodes[me].count = 0;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boxes(n: usize) -> Vec<Aabb> {
        // A deterministic scatter of small boxes.
        let mut s = 12345u64;
        let mut r = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let c = DVec3::new(r(), r(), r()) * 10.0;
                let h = DVec3::new(r(), r(), r()) * 0.5 + 0.05;
                Aabb::new(c - h, c + h)
            })
            .collect()
    }

    fn brute(b: &[Aabb], o: DVec3, d: DVec3, s0: f64, s1: f64) -> Vec<u32> {
        (0..b.len() as u32)
            .filter(|&i| {
                let bx = &b[i as usize];
                let (mut near, mut far) = (s0, s1);
                for a in 0..3 {
                    if d[a] == 0.0 {
                        if o[a] < bx.min[a] || o[a] > bx.max[a] {
                            return false;
                        }
                    } else {
                        let t1 = (bx.min[a] - o[a]) / d[a];
                        let t2 = (bx.max[a] - o[a]) / d[a];
                        near = near.max(t1.min(t2));
                        far = far.min(t1.max(t2));
                    }
                }
                near <= far
            })
            .collect()
    }

    #[test]
    fn queries_match_brute_force() {
        let b = boxes(500);
        let bvh = Bvh::new(&b);
        let mut out = Vec::new();
        for k in 0..300 {
            let t = k as f64 * 0.37;
            let o = DVec3::new(-2.0, 5.0 + 4.0 * t.sin(), 5.0 + 4.0 * (1.3 * t).cos());
            let mut d = DVec3::new(1.0, 0.3 * (0.7 * t).sin(), 0.2 * (t * 1.1).cos());
            if k % 7 == 0 {
                d.y = 0.0;
                d.z = 0.0;
            }
            out.clear();
            bvh.collect(o, d, 0.0, f64::INFINITY, &mut out);
            out.sort_unstable();
            assert_eq!(out, brute(&b, o, d, 0.0, f64::INFINITY), "ray {k}");
        }
    }

    #[test]
    fn empty_and_single() {
        let mut out = Vec::new();
        Bvh::new(&[]).collect(DVec3::ZERO, DVec3::X, 0.0, 1.0, &mut out);
        assert!(out.is_empty());
        let one = [Aabb::new(DVec3::splat(1.0), DVec3::splat(2.0))];
        Bvh::new(&one).collect(DVec3::ZERO, DVec3::ONE, 0.0, 10.0, &mut out);
        assert_eq!(out, vec![0]);
        out.clear();
        Bvh::new(&one).collect(DVec3::ZERO, DVec3::ONE, 0.0, 0.5, &mut out);
        assert!(out.is_empty(), "the box is beyond s_max");
    }
}
