//! Rays against the exact iso-surface: the [`Tracer`] (keys in their unit frames, a [`Bvh`]
//! over their supports), one query, [`Tracer::first_hit`] of a [`RayQuery`], and what it is
//! made of: a key's [`Piece`]s along the ray, the front-to-back sweep over their
//! sub-intervals (`advance`), the bound-then-step root finder (`solve`) and the near-miss
//! bound (`near_miss`). The method and its guarantees are in the [module docs](super).

use std::collections::BinaryHeap;

use glam::{DMat3, DVec3};

use super::bvh::{Bvh, Cursor, Leaf, Walk};
use crate::math::Aabb;
use crate::model::{Field, Kernel, Model};

/// Most safe steps in one sub-interval before it is reported as hit (a safety net: steps
/// shrink only near the surface, so real rays take a few to a few tens).
pub const MAX_STEPS: u32 = 10_000;

/// A key prepared for ray intersection: its support is `u(q) < 1` for `q = m·(P − centre)`,
/// `u = |q less the clamped segment part along x|²`, with the frame the field compiled
/// (`Field::key_frames`), so that a ray sees the very `F` that shading samples.
#[derive(Debug, Clone, Copy)]
struct RayKey {
    center: DVec3,
    m: DMat3,
    /// `m` is diagonal (an unrotated key), with this diagonal: products with it are the
    /// full ones less their exact zero terms.
    diag: Option<DVec3>,
    half: f64,
    strength: f64,
    kernel: Kernel,
    /// `1/(R·min(axes))`: a world distance `r` moves `q` by at most `r·inv_extent`.
    inv_extent: f64,
}

/// One key's share of a ray over the span `[s0, s1]`: there `u(s) = uc + c·(s − sc)²`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Piece {
    pub(super) s0: f64,
    pub(super) s1: f64,
    pub(super) uc: f64,
    pub(super) c: f64,
    pub(super) sc: f64,
    strength: f64,
    kernel: Kernel,
    inv_extent: f64,
}

impl Piece {
    /// Range of `u` over `[a, b]` (inside the piece), clamped to `[0, 1]`.
    #[inline]
    fn u_range(&self, a: f64, b: f64) -> (f64, f64) {
        let (ta, tb) = (a - self.sc, b - self.sc);
        let (qa, qb) = (ta * ta, tb * tb);
        let lo = if ta <= 0.0 && tb >= 0.0 { self.uc } else { self.uc + self.c * qa.min(qb) };
        let hi = self.uc + self.c * qa.max(qb);
        (lo.clamp(0.0, 1.0), hi.clamp(0.0, 1.0))
    }
}

/// Per-thread buffers for [`Tracer::first_hit`]: reuse one per thread, so tracing allocates
/// nothing once they have grown.
#[derive(Debug, Clone, Default)]
pub struct RayScratch {
    pieces: Vec<Piece>,
    /// Pieces found and not yet reached by the sweep, nearest start first: taking one is
    /// `O(log n)`, so pieces the walk reports far ahead of the sweep (inside a dense object)
    /// cost a push each, not a sort at every frontier.
    pending: BinaryHeap<Pending>,
    /// Pieces covering the sweep's current sub-interval.
    active: Vec<u32>,
    /// Where the sweep stands.
    cur: f64,
    /// Counters and the near-miss test of the ray being traced.
    solve: SolveState,
    /// The walk shared by the pixels being traced (see [`Tracer::start_bundle`]), kept here
    /// by the image passes so that it too is allocated once per thread.
    pub(super) bundle: LazyWalk,
}

impl RayScratch {
    /// Empty the sweep for a new ray starting at `s_min`, with the near-miss test `near`.
    fn begin(&mut self, s_min: f64, near: Option<(f64, f64)>) {
        self.pieces.clear();
        self.pending.clear();
        self.active.clear();
        self.cur = s_min;
        self.solve.near = near;
        self.solve.near_miss = false;
    }
}

/// The walk of a bundle of rays (as [`Tracer::bundle`] records it), recorded only as far as
/// its rays have needed: a ray that reaches the end of what is recorded without a hit walks
/// the hierarchy one more leaf on. So the keys behind the bundle's first hits (the interior
/// of a dense object) are never visited, and each ray replays the very events a whole
/// recording would give it, in the same order: the same hit, bit for bit.
#[derive(Debug, Clone, Default)]
pub(super) struct LazyWalk {
    /// The events recorded so far (complete ones: a leaf's frontier is added only once the
    /// next leaf, or the end, is known, as [`Tracer::bundle`] merges the last two).
    pub(super) events: Vec<Walk>,
    /// The walk in progress; `None` once it is over.
    cursor: Option<Box<Cursor>>,
    /// The frontier after the last leaf recorded, not added yet.
    frontier: Option<f64>,
    /// The bundle is too wide to share ([`Tracer::start_bundle`]): each ray walks the
    /// hierarchy itself.
    direct: bool,
}

/// A piece waiting for the sweep, ordered for the min-heap by start, then by number (pieces
/// that start together are taken up in the order they were found: the sweep depends on the
/// pieces only).
#[derive(Debug, Clone, Copy)]
struct Pending {
    s0: f64,
    index: u32,
}

impl Pending {
    fn new(s0: f64, index: u32) -> Pending {
        Pending { s0, index }
    }
}

impl PartialEq for Pending {
    fn eq(&self, o: &Pending) -> bool {
        self.cmp(o) == std::cmp::Ordering::Equal
    }
}

impl Eq for Pending {}

impl PartialOrd for Pending {
    fn partial_cmp(&self, o: &Pending) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

impl Ord for Pending {
    /// Reversed, so that `BinaryHeap`'s maximum is the earliest start.
    fn cmp(&self, o: &Pending) -> std::cmp::Ordering {
        o.s0.total_cmp(&self.s0).then(o.index.cmp(&self.index))
    }
}

/// What [`Tracer::solve`] keeps across sub-intervals and rays.
#[derive(Debug, Clone, Copy, Default)]
struct SolveState {
    steps: u64,
    /// Keys the walks of the key hierarchy reached (see [`RayScratch::key_visits`]).
    key_visits: u64,
    step_limit_hits: u64,
    /// Footprint `r(s) = r0 + r1·s` of the near-miss test, if on.
    near: Option<(f64, f64)>,
    /// The ray passed near the surface (see [`RayQuery::near`]).
    near_miss: bool,
}

impl RayScratch {
    /// Safe root-finding steps taken with this scratch (statistics).
    #[must_use]
    pub fn steps(&self) -> u64 {
        self.solve.steps
    }

    /// Keys the walks of the key hierarchy reached for the rays traced with this scratch
    /// (statistics): a ray's own walk counts the keys it met before its hit; a bundle's walk,
    /// shared by nearby rays, counts once the keys it recorded, as far as its rays needed.
    #[must_use]
    pub fn key_visits(&self) -> u64 {
        self.solve.key_visits
    }

    /// Sub-intervals that ran out of steps and were reported as hit (statistics; expected 0).
    #[must_use]
    pub fn step_limit_hits(&self) -> u64 {
        self.solve.step_limit_hits
    }
}

/// One ray for [`Tracer::first_hit`]: the ray `origin + s·dir` over `s ∈ [s_min, s_max]`, where
/// its keys come from, and whether a miss should say if it was near.
#[derive(Debug, Clone, Copy)]
pub struct RayQuery<'a> {
    /// Where the ray starts (`s = 0`).
    pub origin: DVec3,
    /// Its direction, unit length (tolerances are in its units).
    pub dir: DVec3,
    /// Start of the span searched.
    pub s_min: f64,
    /// End of the span searched (may be infinite).
    pub s_max: f64,
    /// A walk recorded by [`Tracer::bundle`] for a bundle this ray belongs to: its keys and
    /// frontiers are used instead of walking the hierarchy. `None`: walk it.
    pub walk: Option<&'a [Walk]>,
    /// The footprint `r(s) = r0 + r1·s` (world units) of the near-miss test: a ray that misses
    /// reports [`RayHit::near_miss`] when it passed within `r(s)` of a point where a key's term
    /// alone (its exact range over the ray's span, widened by that distance) could reach
    /// `magic`. Conservative for features the ray's own keys make (thin parts, sub-pixel
    /// slivers); keys whose support the ray does not enter are not considered. Adaptive
    /// antialiasing supersamples the pixels whose centre ray is a near miss. `None`: no test.
    pub near: Option<(f64, f64)>,
}

impl RayQuery<'_> {
    /// The ray `origin + s·dir` for `s ≥ 0`, walking the hierarchy, with no near-miss test.
    #[must_use]
    pub fn new(origin: DVec3, dir: DVec3) -> RayQuery<'static> {
        RayQuery { origin, dir, s_min: 0.0, s_max: f64::INFINITY, walk: None, near: None }
    }
}

/// What [`Tracer::first_hit`] found along a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// The first `s` of the span where `F ≥ magic`, or `None` if there is none.
    pub at: Option<f64>,
    /// The ray missed, but passed near the surface (only with [`RayQuery::near`]; `false`
    /// on a hit).
    pub near_miss: bool,
}

/// The exact iso-surface of a [`Model`], prepared for ray intersection.
#[derive(Debug, Clone)]
pub struct Tracer {
    keys: Vec<RayKey>,
    bvh: Bvh,
    magic: f64,
    /// Size of the model (diagonal of the keys' supports), for tolerances.
    pub(super) scale: f64,
    /// Smallest key extent `R·min(axes)`, for offsets.
    pub(super) min_extent: f64,
    /// The median half-width of the keys' support boxes: the widest a shared walk may grow
    /// ([`Tracer::start_bundle`]).
    bundle_limit: f64,
    /// The union of the keys' support boxes.
    pub(super) bounds: Aabb,
}

impl Tracer {
    /// Prepare `model` (assumed valid, see [`Model::validate`]), through its compiled
    /// [`Field`].
    #[must_use]
    pub fn new(model: &Model) -> Tracer {
        Tracer::from_field(&Field::new(model))
    }

    /// Prepare the model `field` was compiled from, with the keys' frames exactly as the
    /// field has them: the tracer's `F` is the field's, to the last bit.
    #[must_use]
    pub(super) fn from_field(field: &Field) -> Tracer {
        let mut keys = Vec::with_capacity(field.key_count());
        let mut boxes = Vec::with_capacity(field.key_count());
        let mut min_extent = f64::INFINITY;
        for k in field.key_frames() {
            let extent = k.scale.min_element();
            keys.push(RayKey {
                center: k.center,
                m: k.m,
                diag: k.diag,
                half: k.half,
                strength: k.strength,
                kernel: k.kernel,
                inv_extent: 1.0 / extent,
            });
            // A little slack, so that rounding in the box test never drops a support.
            boxes.push(k.bounds.expanded(1e-9 * k.bounds.size().max_element() + 1e-300));
            min_extent = min_extent.min(extent);
        }
        let bounds = boxes.iter().fold(Aabb::EMPTY, |a, b| a.union(b));
        let scale = if bounds.is_empty() { 1.0 } else { bounds.size().length() };
        let mut halves: Vec<f64> = boxes.iter().map(|b| 0.5 * b.size().max_element()).collect();
        let bundle_limit = if halves.is_empty() {
            f64::INFINITY
        } else {
            let mid = halves.len() / 2;
            *halves.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        Tracer {
            bvh: Bvh::new(&boxes),
            keys,
            magic: field.magic(),
            scale,
            min_extent: if min_extent.is_finite() { min_extent } else { 1.0 },
            bundle_limit,
            bounds,
        }
    }

    /// The iso-value.
    #[must_use]
    pub fn magic(&self) -> f64 {
        self.magic
    }

    /// The first `s ∈ [s_min, s_max]` where the ray `origin + s·dir` of `ray` reaches
    /// `F ≥ magic`, to about `1e-12·(|s| + model size)` ([`RayHit::at`]; `None` if it never
    /// does), and, with [`RayQuery::near`], whether a ray that misses passed near the surface.
    /// `dir` should be unit length (tolerances are in its units). With [`RayQuery::walk`], the
    /// keys come from that recorded walk instead of the hierarchy: the same hit, to the same
    /// precision, for any ray of the bundle it was recorded for.
    ///
    /// ```
    /// use glam::DVec3;
    /// use softex::{Key, Model, RayQuery, RayScratch, Tracer};
    ///
    /// let tracer = Tracer::new(&Model::new(vec![Key::new(DVec3::ZERO, 1.0)]));
    /// let mut scratch = RayScratch::default();
    /// let ray = RayQuery::new(DVec3::new(0.0, 0.0, -5.0), DVec3::Z);
    /// let s = tracer.first_hit(&ray, &mut scratch).at.expect("the ray meets the sphere");
    /// let radius = 5.0 - s;
    /// assert!(radius > 0.0 && radius < 1.0);
    ///
    /// // The same ray from a walk recorded for every ray within 0.1 of it: the same hit.
    /// let mut walk = Vec::new();
    /// tracer.bundle(ray.origin, ray.dir, 0.0, f64::INFINITY, 0.1, &mut walk);
    /// assert_eq!(tracer.first_hit(&RayQuery { walk: Some(&walk), ..ray }, &mut scratch).at, Some(s));
    ///
    /// // A parallel ray 0.001 above the surface misses, within a footprint of 0.01 of it.
    /// let above = RayQuery::new(DVec3::new(0.0, radius + 1e-3, -5.0), DVec3::Z);
    /// let hit = tracer.first_hit(&RayQuery { near: Some((0.01, 0.0)), ..above }, &mut scratch);
    /// assert!(hit.at.is_none() && hit.near_miss);
    /// ```
    pub fn first_hit(&self, ray: &RayQuery, scratch: &mut RayScratch) -> RayHit {
        scratch.begin(ray.s_min, ray.near);
        let hit = match ray.walk {
            None => self.hit_walking(ray, scratch),
            Some(walk) => self.hit_along(walk, ray, scratch),
        };
        RayHit { at: hit, near_miss: hit.is_none() && ray.near.is_some() && scratch.solve.near_miss }
    }

    /// [`Tracer::first_hit`] walking the hierarchy, nearest subtrees first: the sweep runs as
    /// far as the walk's frontier allows after each leaf, so that a ray stops at its first hit
    /// without visiting the keys behind it.
    fn hit_walking(&self, ray: &RayQuery, scratch: &mut RayScratch) -> Option<f64> {
        let mut hit = None;
        self.bvh.walk(ray.origin, ray.dir, ray.s_min, ray.s_max, |event| {
            if matches!(event, Walk::Item(_)) {
                scratch.solve.key_visits += 1;
            }
            hit = self.on_walk(event, ray, scratch);
            hit.is_some()
        });
        hit
    }

    /// [`Tracer::first_hit`] along a recorded walk.
    fn hit_along(&self, walk: &[Walk], ray: &RayQuery, scratch: &mut RayScratch) -> Option<f64> {
        for &event in walk {
            if let Some(s) = self.on_walk(event, ray, scratch) {
                return Some(s);
            }
        }
        None
    }

    /// Record in `out` the walk of a bundle of rays: every key whose support a ray staying
    /// within `grow` of `origin + s·dir` (at equal `s`, for `s ∈ [s_min, s_max]`) may enter,
    /// with frontiers valid for each such ray. [`Tracer::first_hit`] with this
    /// [`RayQuery::walk`] then traces any of them without walking the hierarchy again.
    pub fn bundle(&self, origin: DVec3, dir: DVec3, s_min: f64, s_max: f64, grow: f64, out: &mut Vec<Walk>) {
        out.clear();
        self.bvh.walk_grown(origin, dir, s_min, s_max, grow, |event| {
            // Frontiers with no item since the last one add nothing.
            if !(matches!(event, Walk::Frontier(_)) && matches!(out.last(), Some(Walk::Frontier(_)) | None)) {
                out.push(event);
            } else if let Some(last) = out.last_mut() {
                *last = event;
            }
            false
        });
    }

    /// Start in `walk` the walk that [`Tracer::bundle`] would record with these arguments, to
    /// be recorded as [`Tracer::first_hit_lazy`] needs it.
    ///
    /// A bundle grown wider than a typical key's support (coarse pixels over a large scene)
    /// is not shared: every ray of it would replay the keys of the whole tube, many times
    /// the keys near its own path, so each ray walks the hierarchy itself instead.
    pub(super) fn start_bundle(&self, origin: DVec3, dir: DVec3, grow: f64, walk: &mut LazyWalk) {
        walk.events.clear();
        walk.frontier = None;
        walk.direct = grow > self.bundle_limit;
        if walk.direct {
            walk.cursor = None;
            return;
        }
        let cursor = self.bvh.cursor(origin, dir, 0.0, f64::INFINITY, grow);
        match &mut walk.cursor {
            Some(c) => **c = cursor,
            None => walk.cursor = Some(Box::new(cursor)),
        }
    }

    /// Record one more leaf of `walk` (its items, and the frontier before them): `false` when
    /// the walk is over.
    pub(super) fn extend(&self, walk: &mut LazyWalk) -> bool {
        let LazyWalk { events, cursor: Some(cursor), frontier, .. } = walk else {
            return false;
        };
        let mut before = frontier.take();
        let leaf = self.bvh.resume(cursor, &mut |i| {
            if let Some(f) = before.take() {
                events.push(Walk::Frontier(f));
            }
            events.push(Walk::Item(i));
            false
        });
        match leaf {
            Leaf::Met(f) => {
                *frontier = Some(f);
                true
            }
            // The last frontier is the end of the span (`bundle` merges the two).
            Leaf::End | Leaf::Stopped => {
                if before.is_some() {
                    events.push(Walk::Frontier(f64::INFINITY));
                }
                walk.cursor = None;
                true
            }
        }
    }

    /// [`Tracer::first_hit`] of `ray` (its [`RayQuery::walk`] unused) along the bundle walk
    /// `walk` started by [`Tracer::start_bundle`], recording it further where this ray needs
    /// it: the hit of the whole recorded walk, bit for bit (or, for a bundle too wide to
    /// share, the ray's own walk of the hierarchy: [`Tracer::first_hit`]).
    pub(super) fn first_hit_lazy(
        &self,
        ray: &RayQuery,
        walk: &mut LazyWalk,
        scratch: &mut RayScratch,
    ) -> RayHit {
        if walk.direct {
            return self.first_hit(&RayQuery { walk: None, ..*ray }, scratch);
        }
        scratch.begin(ray.s_min, ray.near);
        let mut hit = None;
        let mut i = 0;
        'walk: loop {
            while let Some(&event) = walk.events.get(i) {
                hit = self.on_walk(event, ray, scratch);
                if hit.is_some() {
                    break 'walk;
                }
                i += 1;
            }
            if !self.extend(walk) {
                break;
            }
            let new = walk.events[i..].iter().filter(|e| matches!(e, Walk::Item(_))).count();
            scratch.solve.key_visits += new as u64;
        }
        RayHit { at: hit, near_miss: hit.is_none() && ray.near.is_some() && scratch.solve.near_miss }
    }

    /// Whether anything blocks the segment from `origin` along unit `dir` up to `distance`.
    pub fn occluded(&self, origin: DVec3, dir: DVec3, distance: f64, scratch: &mut RayScratch) -> bool {
        let ray = RayQuery { s_max: distance, ..RayQuery::new(origin, dir) };
        self.first_hit(&ray, scratch).at.is_some()
    }

    /// One step of a walk along the ray: a key's pieces, or the sweep up to a frontier.
    #[inline]
    fn on_walk(&self, event: Walk, ray: &RayQuery, scratch: &mut RayScratch) -> Option<f64> {
        match event {
            Walk::Item(k) => {
                let before = scratch.pieces.len();
                let key = &self.keys[k as usize];
                self.key_pieces(key, ray.origin, ray.dir, ray.s_min, ray.s_max, &mut scratch.pieces);
                let RayScratch { pieces, pending, .. } = scratch;
                pending.extend((before..pieces.len()).map(|i| Pending::new(pieces[i].s0, i as u32)));
                None
            }
            Walk::Frontier(limit) => {
                if scratch.pending.is_empty() && scratch.active.is_empty() {
                    return None;
                }
                self.advance(scratch, limit)
            }
        }
    }

    /// The pieces of key number `k` along the ray, clipped to `[s_min, s_max]` (the tests'
    /// view of [`Tracer::key_pieces`]).
    #[cfg(test)]
    pub(super) fn pieces_of(&self, k: usize, o: DVec3, d: DVec3, s_min: f64, s_max: f64) -> Vec<Piece> {
        let mut out = Vec::new();
        self.key_pieces(&self.keys[k], o, d, s_min, s_max, &mut out);
        out
    }

    /// Append the pieces of key `k` along the ray, clipped to `[s_min, s_max]`.
    fn key_pieces(&self, k: &RayKey, o: DVec3, d: DVec3, s_min: f64, s_max: f64, out: &mut Vec<Piece>) {
        let (a, b) = match k.diag {
            Some(g) => (g * (o - k.center), g * d),
            None => (k.m * (o - k.center), k.m * d),
        };
        let mut push = |lo: f64, hi: f64, uc: f64, c: f64, sc: f64| {
            let (lo, hi) = (lo.max(s_min), hi.min(s_max));
            if lo < hi {
                out.push(Piece {
                    s0: lo,
                    s1: hi,
                    uc,
                    c,
                    sc,
                    strength: k.strength,
                    kernel: k.kernel,
                    inv_extent: k.inv_extent,
                });
            }
        };
        // The span of `u = |a' + s·b'|² < 1`, as `(lo, hi, uc, c, sc)`.
        let quadratic = |a: DVec3, b: DVec3| -> Option<(f64, f64, f64, f64, f64)> {
            let c = b.length_squared();
            if c == 0.0 {
                let uc = a.length_squared();
                return (uc < 1.0).then_some((f64::NEG_INFINITY, f64::INFINITY, uc, 0.0, 0.0));
            }
            let sc = -a.dot(b) / c;
            let uc = (a + b * sc).length_squared();
            if uc >= 1.0 {
                return None;
            }
            let w = ((1.0 - uc) / c).sqrt();
            Some((sc - w, sc + w, uc, c, sc))
        };
        if k.half == 0.0 {
            if let Some((lo, hi, uc, c, sc)) = quadratic(a, b) {
                push(lo, hi, uc, c, sc);
            }
            return;
        }
        // Segment key: where q_x < −half (cap), −half ≤ q_x ≤ half (cylinder), q_x > half (cap).
        let h = k.half;
        let (minus, plus) = if b.x != 0.0 {
            let (t1, t2) = ((-h - a.x) / b.x, (h - a.x) / b.x);
            // Spans along s of the three regions, in order of increasing s.
            if b.x > 0.0 {
                (t1, t2)
            } else {
                (t2, t1)
            }
        } else if a.x.abs() <= h {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            // The ray stays in one cap region.
            let sign = a.x.signum();
            if let Some((lo, hi, uc, c, sc)) = quadratic(a - DVec3::X * (sign * h), b) {
                push(lo, hi, uc, c, sc);
            }
            return;
        };
        // Entering side first: for b.x > 0 the ray goes from the −half cap to the +half cap.
        let (first_cap, last_cap) = if b.x >= 0.0 { (-h, h) } else { (h, -h) };
        if let Some((lo, hi, uc, c, sc)) = quadratic(a - DVec3::X * first_cap, b) {
            push(lo, hi.min(minus), uc, c, sc);
        }
        let yz = |v: DVec3| DVec3::new(0.0, v.y, v.z);
        if let Some((lo, hi, uc, c, sc)) = quadratic(yz(a), yz(b)) {
            push(lo.max(minus), hi.min(plus), uc, c, sc);
        }
        if let Some((lo, hi, uc, c, sc)) = quadratic(a - DVec3::X * last_cap, b) {
            push(lo.max(plus), hi, uc, c, sc);
        }
    }

    /// Sweep the sub-intervals of the pieces from `scratch.cur` up to `limit` (every piece
    /// starting before `limit` is known): the first hit, or `None` with the sweep's state kept
    /// for the next call.
    fn advance(&self, scratch: &mut RayScratch, limit: f64) -> Option<f64> {
        let RayScratch { pieces, pending, active, cur, solve, .. } = scratch;
        loop {
            while let Some(&p) = pending.peek() {
                if p.s0 > *cur {
                    break;
                }
                active.push(p.index);
                pending.pop();
            }
            let next_start = pending.peek().map_or(f64::INFINITY, |p| p.s0);
            if active.is_empty() {
                if next_start < limit {
                    *cur = next_start;
                    continue;
                }
                return None;
            }
            let mut end = next_start.min(limit);
            for &i in active.iter() {
                end = end.min(pieces[i as usize].s1);
            }
            if end > *cur {
                if let Some(s) = self.solve(pieces, active, *cur, end, solve) {
                    return Some(s);
                }
                *cur = end;
            }
            active.retain(|&i| pieces[i as usize].s1 > end);
            if end >= limit {
                return None;
            }
        }
    }

    /// The first point of `[a, b]` where `F ≥ magic`, summing the `active` pieces.
    fn solve(&self, pieces: &[Piece], active: &[u32], a: f64, b: f64, state: &mut SolveState) -> Option<f64> {
        // F's maximum over [a, b] (exact per term): most sub-intervals end here.
        let mut upper = 0.0;
        for &i in active {
            let p = &pieces[i as usize];
            let (lo, hi) = p.u_range(a, b);
            upper += if p.strength > 0.0 {
                p.strength * p.kernel.value_sq(lo)
            } else {
                p.strength * p.kernel.value_sq(hi)
            };
        }
        if upper < self.magic {
            if let (Some((r0, r1)), false) = (state.near, state.near_miss) {
                state.near_miss = self.near_miss(pieces, active, a, b, r0 + r1 * a.abs().max(b.abs()));
            }
            return None;
        }
        // A bound on |F''| over [a, b], for the safe steps.
        let mut m2 = 0.0;
        for &i in active {
            let p = &pieces[i as usize];
            let (lo, hi) = p.u_range(a, b);
            let du = 2.0 * p.c * (a - p.sc).abs().max((b - p.sc).abs());
            let (k1, k2) = p.kernel.derivative_bounds(lo, hi);
            m2 += p.strength.abs() * (k2 * du * du + k1 * 2.0 * p.c);
        }
        let mut s = a;
        for _ in 0..MAX_STEPS {
            state.steps += 1;
            let (mut f, mut fp) = (0.0, 0.0);
            for &i in active {
                let p = &pieces[i as usize];
                let t = s - p.sc;
                let u = p.uc + p.c * t * t;
                if u < 1.0 {
                    let (k, ku) = p.kernel.value_deriv_sq(u);
                    f += p.strength * k;
                    fp += p.strength * ku * (2.0 * p.c * t);
                }
            }
            let gap = self.magic - f;
            if gap <= 0.0 {
                return Some(s);
            }
            // Largest h with gap = fp·h + m2·h²/2 (the stable root of each sign of fp).
            let disc = (fp * fp + 2.0 * m2 * gap).sqrt();
            let h = if fp >= 0.0 { 2.0 * gap / (fp + disc) } else { (disc - fp) / m2 };
            if h.is_nan() || s + h >= b {
                // Close enough to be worth a bound, not to the surface: a near miss.
                state.near_miss = true;
                return None;
            }
            let tol = 1e-12 * (s.abs() + self.scale);
            if h <= tol {
                return Some(s + h);
            }
            s += h;
        }
        state.step_limit_hits += 1;
        Some(s)
    }

    /// Whether the terms' upper bound over `[a, b]`, with each term's `u` range widened by a
    /// world distance `r` (`√u` moves by at most `r·inv_extent`), reaches `magic`.
    fn near_miss(&self, pieces: &[Piece], active: &[u32], a: f64, b: f64, r: f64) -> bool {
        let mut upper = 0.0;
        for &i in active {
            let p = &pieces[i as usize];
            let (lo, hi) = p.u_range(a, b);
            let rho = r * p.inv_extent;
            upper += if p.strength > 0.0 {
                let d = (lo.sqrt() - rho).max(0.0);
                p.strength * p.kernel.value_sq(d * d)
            } else {
                let d = hi.sqrt() + rho;
                p.strength * p.kernel.value_sq(d * d)
            };
        }
        upper >= self.magic
    }
}
