//! The ray tracer: rays against the exact iso-surface `F = magic`, no mesh.
//!
//! It shares everything but visibility with the rasterizer: the scene, camera ([`View::ray`]),
//! lights, textures and the one shading function ([`Surface::shade`](crate::Surface::shade)), which it
//! calls at the exact hit with the analytic normal `−∇F/|∇F|`, `<f,h,c>` from
//! [`Field::sample`] and the tangential Jacobian `∂<f,h,c>/∂P` by central differences. Its
//! output (image with coverage alpha, and [`AovPlanes`]) is what the rasterizer is checked
//! against.
//!
//! # Finding the first hit of a ray `o + s·d`
//!
//! 1. **Culling.** A [`Bvh`] over the keys' support boxes lists the keys whose box the ray
//!    meets, nearest subtree first ([`Bvh::walk`]), with a *frontier*: no key not listed yet
//!    starts before it. The sweep below runs up to each new frontier, so a ray stops at its
//!    first hit without visiting (or even finding) the keys behind it.
//! 2. **Intervals.** For each listed key, the ray's exact entry and exit of its support: in the
//!    key's unit frame `q(s) = a + s·b`, a point key's `u(s) = |q(s)|²` is a quadratic, written
//!    `u = u_c + c·(s − s_c)²` about the ray's closest approach (no cancellation near the hit).
//!    A segment key's support (a capsule) is cut where `q_x = ±half` into up to three *pieces*
//!    (cap, cylinder, cap), each again `u_c + c·(s − s_c)²` over its own span, so on any piece
//!    `u` is one quadratic. The pieces' ends split the ray into sub-intervals on each of which
//!    the set of active pieces is fixed; a sweep visits them front to back (in order of the
//!    pieces' starts) and stops at the first hit. Outside every piece `F = 0 < magic`: nothing
//!    to search.
//! 3. **Rejection.** Every kernel decreases with `u`, so over a sub-interval `[a, b]` each
//!    term's range follows exactly from the range of its `u` (the quadratic's minimum and
//!    maximum on `[a, b]`): `F ≤ Σ_{strength>0} strength·K(u_min) + Σ_{strength<0}
//!    strength·K(u_max)`. When that bound is below `magic` the sub-interval holds no surface
//!    (most sub-intervals of most rays end here).
//! 4. **Safe stepping.** Otherwise, with `M` a bound on `|F''(s)|` over `[a, b]` (per term
//!    `|strength|·(max|K''|·max|u′|² + max|K′|·2c)`, with `max|K′|` and `max|K″|` taken over
//!    the term's `u` range — both are non-increasing in `u` for every kernel — and
//!    `max|u′| = 2c·max(|a − s_c|, |b − s_c|)`), Taylor's theorem gives
//!    `F(s + h) ≤ F(s) + F′(s)·h + M·h²/2`. From a point where `F < magic` the step
//!    `h` solving `F + F′h + Mh²/2 = magic` therefore cannot pass a point where `F ≥ magic`:
//!    no step can cross a thin part or skip a grazing hit. Near a transversal crossing the step
//!    tends to the Newton step from outside (quadratic convergence, no bracketing needed);
//!    at a near miss it shrinks to `√(2·gap/M)` only while the ray is near the surface. The
//!    sweep stops when a step is below `1e-12·(|s| + L)` (`L`: the size of the model): the
//!    hit is then on `F = magic` to full double precision. This works for all five kernels,
//!    including the non-polynomial Blinn and metaball kernels, which is why it was chosen over
//!    POV-Ray's per-interval polynomial (exact only for the polynomial kernels).
//!
//! Guarantees: a ray reports a hit exactly when `F ≥ magic` somewhere along it (up to rounding
//! of `F` itself), at the first such point, to about 1e-12 relative; a ray that grazes a
//! surface, even touching it over a span of 1e-9, is hit; a sub-interval is never skipped
//! unless a bound proves it empty. (A sub-interval that would take more than
//! [`MAX_STEPS`] steps, which no test has produced, is reported as hit rather than missed.)
//! A ray starting inside the surface (`F ≥ magic` at `s_min`) hits at `s_min`.
//!
//! # Images
//!
//! The image is cut into 16×16 tiles traced in parallel (rayon), each with its own scratch
//! buffers (no allocation per ray once they have grown). With one sample, a pixel is its
//! centre ray. With `samples = n²`, a supersampled pixel is the mean of `n × n` rays placed
//! by correlated multi-jittered sampling (one per cell of the `n × n` grid and one per row and
//! column of the fine `n² × n²` grid, jittered by a hash of the pixel and sample index), the
//! background standing in for the rays that miss; its alpha is the fraction that hit.
//!
//! Antialiasing is adaptive, as POV-Ray's: a first pass traces every pixel's centre ray; the
//! pixels whose centre sample differs from one of its four neighbours' by more than
//! [`RenderRequest::aa_threshold`] (silhouettes, texture edges, shadow edges; both pixels of
//! each such pair), and those whose centre ray missed by less than a pixel
//! ([`Tracer::first_hit_near`]: the pixels just outside a silhouette, thin parts and slivers
//! between pixel centres), get a second pass. It first traces the four corner samples of the
//! pixel's pattern: when they agree with its centre (all hit or all miss, within half the
//! threshold), the contrast belongs to a neighbour and those five samples are the pixel;
//! otherwise it gets all `n × n` (the four reused). The rays of one pixel share one walk of
//! the key hierarchy ([`Tracer::bundle`]: the centre ray's, against boxes grown by the
//! pixel's footprint), so a supersample costs only its own sweep. A threshold of 0
//! supersamples every pixel. What the adaptive pass can miss: a feature smaller than a pixel
//! that no centre ray comes near and that falls between the five probes (a whole key thinner
//! than a pixel between two centres), which `aa_threshold = 0` renders.
//! Each pass depends only on the scene, the options and pixel positions, so results do not
//! depend on the number of threads or the order of tiles.
//!
//! Hard shadows (optional) cast one ray from each shaded point towards each light, from a
//! point offset off the surface along the normal (`1e-6` of the thinnest key). AOVs per
//! pixel come from the hit sample nearest the pixel centre (the centre ray itself where it
//! hits).

use std::time::{Duration, Instant};

use glam::{DMat3, DVec3, Vec3};
use rayon::prelude::*;

use super::aov::AovPlanes;
use super::image::{linear_to_srgb, Image};
use super::request::{RenderError, RenderRequest, Stage};
use crate::camera::View;
use crate::math::hash::splitmix64 as splitmix;
use crate::math::Aabb;
use crate::model::{Field, Kernel, KeyShape, Model};
use crate::scene::RendererKind;
use crate::scene::Scene;
use crate::shading::{per_key_fhc, Bump, SurfacePoint};
pub use bvh::{Bvh, Walk};

mod bvh;

/// Most safe steps in one sub-interval before it is reported as hit (a safety net: steps
/// shrink only near the surface, so real rays take a few to a few tens).
pub const MAX_STEPS: u32 = 10_000;

/// Side of the square tiles the image is traced in, pixels.
pub const TILE: u32 = 16;

/// Side of the square blocks of pixels whose centre rays share one walk of the key hierarchy
/// (a divisor of [`TILE`]).
const CENTRE_BLOCK: u32 = 4;

/// A key prepared for ray intersection: its support is `u(q) < 1` for `q = m·(P − centre)`,
/// `u = |q less the clamped segment part along x|²` (as the field's own compiled keys).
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
struct Piece {
    s0: f64,
    s1: f64,
    uc: f64,
    c: f64,
    sc: f64,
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
    /// Pieces found: `pending[head..]` are not yet reached by the sweep.
    pending: Vec<u32>,
    head: usize,
    /// Pieces covering the sweep's current sub-interval.
    active: Vec<u32>,
    /// Where the sweep stands.
    cur: f64,
    /// Counters and the near-miss test of the ray being traced.
    solve: SolveState,
    /// The recorded walk of the pixel being supersampled (see [`Tracer::bundle`]).
    bundle: Vec<Walk>,
}

impl RayScratch {
    /// Empty the sweep for a new ray starting at `s_min`.
    fn begin(&mut self, s_min: f64) {
        self.pieces.clear();
        self.pending.clear();
        self.head = 0;
        self.active.clear();
        self.cur = s_min;
    }
}

/// What [`Tracer::solve`] keeps across sub-intervals and rays.
#[derive(Debug, Clone, Copy, Default)]
struct SolveState {
    steps: u64,
    step_limit_hits: u64,
    /// Footprint `r(s) = r0 + r1·s` of the near-miss test, if on.
    near: Option<(f64, f64)>,
    /// The ray passed near the surface (see [`Tracer::first_hit_near`]).
    near_miss: bool,
}

impl RayScratch {
    /// Safe root-finding steps taken with this scratch (statistics).
    #[must_use]
    pub fn steps(&self) -> u64 {
        self.solve.steps
    }

    /// Sub-intervals that ran out of steps and were reported as hit (statistics; expected 0).
    #[must_use]
    pub fn step_limit_hits(&self) -> u64 {
        self.solve.step_limit_hits
    }
}

/// The exact iso-surface of a [`Model`], prepared for ray intersection.
#[derive(Debug, Clone)]
pub struct Tracer {
    keys: Vec<RayKey>,
    bvh: Bvh,
    magic: f64,
    /// Size of the model (diagonal of the keys' supports), for tolerances.
    scale: f64,
    /// Smallest key extent `R·min(axes)`, for offsets.
    min_extent: f64,
    /// The union of the keys' support boxes.
    bounds: Aabb,
}

impl Tracer {
    /// Prepare `model` (assumed valid, see [`Model::validate`]).
    #[must_use]
    pub fn new(model: &Model) -> Tracer {
        let keys: Vec<RayKey> = model
            .keys
            .iter()
            .map(|k| {
                let scale = k.axes * k.radius;
                // As the field compiles it: diag(1/(R·axes)) · key_from_world.
                let m = DMat3::from_diagonal(scale.recip()) * k.world_from_key().transpose();
                let half = match k.shape {
                    KeyShape::Point => 0.0,
                    KeyShape::Segment { length } => 0.5 * length / scale.x,
                };
                let off = [m.x_axis.y, m.x_axis.z, m.y_axis.x, m.y_axis.z, m.z_axis.x, m.z_axis.y];
                RayKey {
                    center: k.position,
                    m,
                    diag: off
                        .iter()
                        .all(|&v| v == 0.0)
                        .then(|| DVec3::new(m.x_axis.x, m.y_axis.y, m.z_axis.z)),
                    half,
                    strength: k.strength,
                    kernel: k.kernel,
                    inv_extent: 1.0 / scale.min_element(),
                }
            })
            .collect();
        let boxes: Vec<Aabb> = model
            .keys
            .iter()
            .map(|k| {
                let b = k.support_bounds();
                // A little slack, so that rounding in the box test never drops a support.
                b.expanded(1e-9 * b.size().max_element() + 1e-300)
            })
            .collect();
        let bounds = boxes.iter().fold(Aabb::EMPTY, |a, b| a.union(b));
        let scale = if bounds.is_empty() { 1.0 } else { bounds.size().length() };
        let min_extent =
            model.keys.iter().map(|k| k.radius * k.axes.min_element()).fold(f64::INFINITY, f64::min);
        Tracer {
            bvh: Bvh::new(&boxes),
            keys,
            magic: model.magic,
            scale,
            min_extent: if min_extent.is_finite() { min_extent } else { 1.0 },
            bounds,
        }
    }

    /// The iso-value.
    #[must_use]
    pub fn magic(&self) -> f64 {
        self.magic
    }

    /// The first `s ∈ [s_min, s_max]` where the ray `origin + s·dir` reaches `F ≥ magic`, to
    /// about `1e-12·(|s| + model size)`, or `None` if it never does. `dir` should be unit
    /// length (tolerances are in its units).
    pub fn first_hit(
        &self,
        origin: DVec3,
        dir: DVec3,
        s_min: f64,
        s_max: f64,
        scratch: &mut RayScratch,
    ) -> Option<f64> {
        scratch.begin(s_min);
        let mut hit = None;
        // Nearest subtrees first: sweep as far as the walk's frontier allows after each leaf,
        // so that a ray stops at its first hit without visiting the keys behind it.
        self.bvh.walk(origin, dir, s_min, s_max, |event| {
            hit = self.on_walk(event, origin, dir, s_min, s_max, scratch);
            hit.is_some()
        });
        hit
    }

    /// Record in `out` the walk of a bundle of rays: every key whose support a ray staying
    /// within `grow` of `origin + s·dir` (at equal `s`, for `s ∈ [s_min, s_max]`) may enter,
    /// with frontiers valid for each such ray. [`Tracer::first_hit_bundled`] then traces any
    /// of them without walking the hierarchy again.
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

    /// [`Tracer::first_hit`] for a ray of the bundle `bundle` (from [`Tracer::bundle`]): the
    /// same hit, to the same precision, from the recorded walk.
    pub fn first_hit_bundled(
        &self,
        bundle: &[Walk],
        origin: DVec3,
        dir: DVec3,
        s_min: f64,
        s_max: f64,
        scratch: &mut RayScratch,
    ) -> Option<f64> {
        scratch.begin(s_min);
        for &event in bundle {
            if let Some(s) = self.on_walk(event, origin, dir, s_min, s_max, scratch) {
                return Some(s);
            }
        }
        None
    }

    /// One step of a walk along the ray: a key's pieces, or the sweep up to a frontier.
    #[inline]
    fn on_walk(
        &self,
        event: Walk,
        origin: DVec3,
        dir: DVec3,
        s_min: f64,
        s_max: f64,
        scratch: &mut RayScratch,
    ) -> Option<f64> {
        match event {
            Walk::Item(k) => {
                let before = scratch.pieces.len();
                self.key_pieces(&self.keys[k as usize], origin, dir, s_min, s_max, &mut scratch.pieces);
                scratch.pending.extend(before as u32..scratch.pieces.len() as u32);
                None
            }
            Walk::Frontier(limit) => {
                if scratch.head == scratch.pending.len() && scratch.active.is_empty() {
                    return None;
                }
                self.advance(scratch, limit)
            }
        }
    }

    /// [`Tracer::first_hit`], and whether a ray that misses passed near the surface: within
    /// the world distance `footprint.0 + footprint.1·s` of a point where a key's term alone
    /// (its exact range over the ray's span, widened by that distance) could reach `magic`.
    /// Conservative for features the ray's own keys make (thin parts, sub-pixel slivers);
    /// keys whose support the ray does not enter are not considered. Adaptive antialiasing
    /// supersamples the pixels whose centre ray is a near miss.
    pub fn first_hit_near(
        &self,
        origin: DVec3,
        dir: DVec3,
        s_min: f64,
        s_max: f64,
        footprint: (f64, f64),
        scratch: &mut RayScratch,
    ) -> (Option<f64>, bool) {
        scratch.solve.near = Some(footprint);
        scratch.solve.near_miss = false;
        let hit = self.first_hit(origin, dir, s_min, s_max, scratch);
        scratch.solve.near = None;
        (hit, hit.is_none() && scratch.solve.near_miss)
    }

    /// [`Tracer::first_hit_near`] for a ray of the bundle `bundle` (from [`Tracer::bundle`]).
    #[allow(clippy::too_many_arguments)]
    pub fn first_hit_bundled_near(
        &self,
        bundle: &[Walk],
        origin: DVec3,
        dir: DVec3,
        s_min: f64,
        s_max: f64,
        footprint: (f64, f64),
        scratch: &mut RayScratch,
    ) -> (Option<f64>, bool) {
        scratch.solve.near = Some(footprint);
        scratch.solve.near_miss = false;
        let hit = self.first_hit_bundled(bundle, origin, dir, s_min, s_max, scratch);
        scratch.solve.near = None;
        (hit, hit.is_none() && scratch.solve.near_miss)
    }

    /// Whether anything blocks the segment from `origin` along unit `dir` up to `distance`.
    pub fn occluded(&self, origin: DVec3, dir: DVec3, distance: f64, scratch: &mut RayScratch) -> bool {
        self.first_hit(origin, dir, 0.0, distance, scratch).is_some()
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
        let RayScratch { pieces, pending, head, active, cur, solve, .. } = scratch;
        // Pending pieces by start. They arrive nearly in order (nearest subtrees first), which
        // the small-slice insertion sort handles in about linear time; the order depends on
        // the pieces only, so the sweep is deterministic.
        pending[*head..].sort_unstable_by(|&a, &b| pieces[a as usize].s0.total_cmp(&pieces[b as usize].s0));
        loop {
            while let Some(&i) = pending.get(*head) {
                if pieces[i as usize].s0 > *cur {
                    break;
                }
                active.push(i);
                *head += 1;
            }
            let next_start = pending.get(*head).map_or(f64::INFINITY, |&i| pieces[i as usize].s0);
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

/// Counts from one ray-traced image.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct TraceStats {
    /// Camera rays.
    pub primary_rays: u64,
    /// Camera rays that hit the surface.
    pub hits: u64,
    /// Shadow rays.
    pub shadow_rays: u64,
    /// Pixels that got their full `n × n` samples (adaptive antialiasing).
    pub supersampled_pixels: u64,
    /// Safe root-finding steps, all rays together.
    pub steps: u64,
    /// Sub-intervals reported as hit after [`MAX_STEPS`] steps (expected 0).
    pub step_limit_hits: u64,
}

impl TraceStats {
    fn add(&mut self, o: &TraceStats) {
        self.primary_rays += o.primary_rays;
        self.hits += o.hits;
        self.shadow_rays += o.shadow_rays;
        self.supersampled_pixels += o.supersampled_pixels;
        self.steps += o.steps;
        self.step_limit_hits += o.step_limit_hits;
    }
}

/// A finished ray-traced image and what it took.
#[derive(Debug, Clone)]
pub struct TraceOutput {
    /// The image (linear RGB, coverage alpha: the fraction of samples that hit).
    pub image: Image,
    /// Per-pixel attributes of the hit sample nearest each pixel centre (for `--aov`).
    pub aov: AovPlanes,
    /// Counts.
    pub stats: TraceStats,
    /// Time spent tracing and shading.
    pub trace_time: Duration,
}

/// What a camera sample found, for the AOVs.
#[derive(Debug, Clone, Copy)]
struct HitAttributes {
    fhc: [f32; 3],
    normal: [f32; 3],
    depth: f32,
}

/// One finished pixel.
#[derive(Debug, Clone, Copy)]
struct Pixel {
    color: Vec3,
    alpha: f32,
    aov: Option<HitAttributes>,
    /// Its centre ray missed, but passed within a pixel of the surface.
    near_miss: bool,
}

/// Everything a tile needs to trace and shade.
struct Context<'a> {
    scene: &'a Scene,
    field: &'a Field,
    tracer: &'a Tracer,
    view: View,
    n: u32,
    shadows: bool,
    bump: bool,
    /// Central-difference step for the Jacobian.
    jac_eps: f64,
    /// Shadow rays start this far off the surface.
    shadow_offset: f64,
    /// A pixel's spacing at distance `s` along a camera ray: `r0 + r1·s` (world units).
    footprint: (f64, f64),
}

/// The jitter of sample `k` of pixel `(x, y)` inside its grid cell, in `[0, 1)²`: a hash of the
/// three numbers only.
#[must_use]
pub fn jitter(x: u32, y: u32, k: u32) -> (f64, f64) {
    let h1 = splitmix(u64::from(x) | (u64::from(y) << 32));
    let h2 = splitmix(h1 ^ u64::from(k).wrapping_mul(0xD6E8_FEB8_6659_FD93));
    let h3 = splitmix(h2);
    let unit = |h: u64| (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    (unit(h2), unit(h3))
}

/// Two permutations of `0..n` for pixel `(x, y)` (Fisher–Yates driven by a hash of the pixel),
/// shared by all its samples: the sub-cell orders of [`sample_offset`].
fn pixel_permutations(x: u32, y: u32, n: u32) -> ([u8; 8], [u8; 8]) {
    let mut px = [0, 1, 2, 3, 4, 5, 6, 7];
    let mut py = px;
    let mut h = splitmix((u64::from(x) | (u64::from(y) << 32)) ^ 0x5851_F42D_4C95_7F2D);
    for perm in [&mut px, &mut py] {
        for k in (1..n as usize).rev() {
            h = splitmix(h);
            perm.swap(k, (h % (k as u64 + 1)) as usize);
        }
    }
    (px, py)
}

/// Where sample `(i, j)` of the `n × n` pattern of pixel `(x, y)` lies in the pixel, `[0, 1)²`:
/// correlated multi-jittered (Kensler 2013). Each of the `n × n` grid cells holds one sample,
/// and so does each of the `n²` columns and `n²` rows of the fine grid (`x` sub-cell
/// `i·n + px[j]`, `y` sub-cell `j·n + py[i]`), jittered inside its fine cell. Against plain
/// jitter this makes a near-axis edge's coverage `n²`-stratified instead of `n`-stratified,
/// cutting the edge error at equal ray counts.
fn sample_offset(x: u32, y: u32, n: u32, i: u32, j: u32, px: &[u8; 8], py: &[u8; 8]) -> (f64, f64) {
    let (jx, jy) = jitter(x, y, j * n + i);
    let nf = f64::from(n);
    let fx = (f64::from(i) + (f64::from(px[j as usize]) + jx) / nf) / nf;
    let fy = (f64::from(j) + (f64::from(py[i as usize]) + jy) / nf) / nf;
    (fx, fy)
}

/// `n` with `n² = samples` (samples one of the ray tracer's [`RendererKind::supported_samples`]).
fn grid_side(samples: u32) -> u32 {
    (1..=8).find(|n| n * n == samples).unwrap_or(1)
}

/// The tiles of a `width × height` image: `(x0, y0, w, h)`, row by row.
fn tiles(width: u32, height: u32) -> Vec<(u32, u32, u32, u32)> {
    let mut out = Vec::new();
    for y0 in (0..height).step_by(TILE as usize) {
        for x0 in (0..width).step_by(TILE as usize) {
            out.push((x0, y0, TILE.min(width - x0), TILE.min(height - y0)));
        }
    }
    out
}

impl Context<'_> {
    /// Trace and shade the camera ray through screen point `(sx, sy)`, from a recorded walk
    /// when given; with `near`, a miss also says whether the ray passed within a pixel of the
    /// surface.
    fn sample_in(
        &self,
        sx: f64,
        sy: f64,
        near: bool,
        bundle: Option<&[Walk]>,
        scratch: &mut RayScratch,
        stats: &mut TraceStats,
    ) -> Result<(Vec3, HitAttributes), bool> {
        let (o, d) = self.view.ray(sx, sy);
        stats.primary_rays += 1;
        let (hit, near_miss) = if let Some(b) = bundle {
            if near {
                self.tracer.first_hit_bundled_near(b, o, d, 0.0, f64::INFINITY, self.footprint, scratch)
            } else {
                (self.tracer.first_hit_bundled(b, o, d, 0.0, f64::INFINITY, scratch), false)
            }
        } else if near {
            self.tracer.first_hit_near(o, d, 0.0, f64::INFINITY, self.footprint, scratch)
        } else {
            (self.tracer.first_hit(o, d, 0.0, f64::INFINITY, scratch), false)
        };
        let s = hit.ok_or(near_miss)?;
        stats.hits += 1;
        Ok(self.shade(o, d, s, scratch, stats))
    }

    /// Shade the hit at `s` along `(o, d)`: colour and attributes.
    fn shade(
        &self,
        o: DVec3,
        d: DVec3,
        s: f64,
        scratch: &mut RayScratch,
        stats: &mut TraceStats,
    ) -> (Vec3, HitAttributes) {
        let scene = self.scene;
        let field = self.field;
        let p = o + d * s;
        let sample = field.sample(p);
        let normal = (-sample.gradient).try_normalize().unwrap_or(-d);
        let fhc = sample.fhc.unwrap_or(DVec3::ZERO);
        let jacobian = if self.bump { self.jacobian(p, normal, fhc) } else { DMat3::ZERO };
        let sp = SurfacePoint { position: p, normal, fhc, jacobian, to_eye: -d, vertex_color: None };
        let start = p + normal * self.shadow_offset;
        let tracer = self.tracer;
        let shadows = self.shadows;
        let mut shadow_rays = 0u64;
        let color = scene.surface.shade(
            &sp,
            &scene.lighting,
            |visit| per_key_fhc(&scene.model.keys, field, p, visit),
            |l, dist| {
                if !shadows {
                    return false;
                }
                shadow_rays += 1;
                tracer.occluded(start, l, dist, scratch)
            },
        );
        stats.shadow_rays += shadow_rays;
        let depth = (p - self.view.eye).dot(self.view.forward);
        let attrs = HitAttributes {
            fhc: fhc.as_vec3().to_array(),
            normal: normal.as_vec3().to_array(),
            depth: depth as f32,
        };
        (color, attrs)
    }

    /// `∂<f,h,c>/∂P` along the surface: central differences along two tangents, zero along `n`.
    fn jacobian(&self, p: DVec3, n: DVec3, centre: DVec3) -> DMat3 {
        let (t1, t2) = n.any_orthonormal_pair();
        let e = self.jac_eps;
        let diff = |t: DVec3| -> DVec3 {
            match (self.field.fhc(p + t * e), self.field.fhc(p - t * e)) {
                (Some(a), Some(b)) => (a - b) / (2.0 * e),
                (Some(a), None) => (a - centre) / e,
                (None, Some(b)) => (centre - b) / e,
                (None, None) => DVec3::ZERO,
            }
        };
        let (d1, d2) = (diff(t1), diff(t2));
        // J·v = d1 (t1·v) + d2 (t2·v).
        DMat3::from_cols(d1 * t1.x + d2 * t2.x, d1 * t1.y + d2 * t2.y, d1 * t1.z + d2 * t2.z)
    }

    /// Record in `out` the walk shared by every camera ray through pixel `(x, y)` (see
    /// [`Context::rect_bundle`]).
    fn pixel_bundle(&self, x: u32, y: u32, out: &mut Vec<Walk>) {
        let (fx, fy) = (f64::from(x), f64::from(y));
        self.rect_bundle((fx, fy), (fx + 1.0, fy + 1.0), out);
    }

    /// Record in `out` the walk shared by every camera ray through the screen rectangle
    /// `lo..=hi`: that of the ray through its centre against boxes grown by the farthest any
    /// ray through it strays from that one inside the keys' bounds (largest at a corner of the
    /// rectangle: the angle to the centre direction is quasi-convex over the image plane).
    fn rect_bundle(&self, lo: (f64, f64), hi: (f64, f64), out: &mut Vec<Walk>) {
        let (o, d) = self.view.ray(0.5 * (lo.0 + hi.0), 0.5 * (lo.1 + hi.1));
        let (mut g0, mut g1) = (0.0f64, 0.0f64);
        for (cx, cy) in [(lo.0, lo.1), (hi.0, lo.1), (lo.0, hi.1), (hi.0, hi.1)] {
            let (oc, dc) = self.view.ray(cx, cy);
            g0 = g0.max((oc - o).length());
            g1 = g1.max((dc - d).length());
        }
        let b = &self.tracer.bounds;
        let far = (0..8)
            .map(|i| {
                let c = DVec3::new(
                    if i & 1 == 0 { b.min.x } else { b.max.x },
                    if i & 2 == 0 { b.min.y } else { b.max.y },
                    if i & 4 == 0 { b.min.z } else { b.max.z },
                );
                (c - o).length()
            })
            .fold(0.0, f64::max)
            + g0;
        // Slack far beyond the rounding of the slab tests.
        let grow = (g0 + g1 * far) * (1.0 + 1e-6) + 1e-9 * self.tracer.scale;
        self.tracer.bundle(o, d, 0.0, f64::INFINITY, grow, out);
    }

    /// The centre samples of the `w × h` pixels from `(x0, y0)` (`CENTRE_BLOCK` at most on a
    /// side), in raster order, from one recorded walk (with `near`: noting near misses).
    #[allow(clippy::too_many_arguments)]
    fn centre_block(
        &self,
        (x0, y0): (u32, u32),
        (w, h): (u32, u32),
        near: bool,
        scratch: &mut RayScratch,
        stats: &mut TraceStats,
        out: &mut [Pixel],
    ) {
        let mut bundle = std::mem::take(&mut scratch.bundle);
        let (fx, fy) = (f64::from(x0), f64::from(y0));
        self.rect_bundle(
            (fx + 0.5, fy + 0.5),
            (fx + f64::from(w) - 0.5, fy + f64::from(h) - 0.5),
            &mut bundle,
        );
        for j in 0..h {
            for i in 0..w {
                let (sx, sy) = (f64::from(x0 + i) + 0.5, f64::from(y0 + j) + 0.5);
                out[(i + w * j) as usize] = match self.sample_in(sx, sy, near, Some(&bundle), scratch, stats)
                {
                    Ok((color, aov)) => Pixel { color, alpha: 1.0, aov: Some(aov), near_miss: false },
                    Err(near_miss) => {
                        Pixel { color: self.scene.background, alpha: 0.0, aov: None, near_miss }
                    }
                };
            }
        }
        scratch.bundle = bundle;
    }

    /// Pixel `(x, y)` flagged by its neighbourhood's contrast, whose centre sample is `centre`:
    /// first the four corner samples of its `n × n` pattern (one near each corner of the
    /// pixel). If they and the centre all hit or all miss and differ from the centre by at
    /// most half of `threshold` (the same sRGB + alpha measure), the contrast lies in a
    /// neighbour and the pixel is the mean of those five; otherwise it is supersampled
    /// adaptively (see [`Context::supersampled_with`]; the four reused). Near misses come here
    /// too: centre and probes all missing means the surface stays outside the pixel or clips it
    /// by less than a probe spacing. `bundle` is a recorded walk covering the pixel.
    #[allow(clippy::too_many_arguments)]
    fn refined(
        &self,
        x: u32,
        y: u32,
        centre: &Pixel,
        threshold: f32,
        bundle: &[Walk],
        scratch: &mut RayScratch,
        stats: &mut TraceStats,
    ) -> Pixel {
        let n = self.n;
        let (px, py) = pixel_permutations(x, y, n);
        let corners = [(0, 0), (n - 1, 0), (0, n - 1), (n - 1, n - 1)];
        let me = encoded(centre);
        let mut probes: [TracedSample; 4] = [(0.0, 0.0, None); 4];
        let mut uniform = true;
        let mut sum = centre.color;
        for (k, &(i, j)) in corners.iter().enumerate() {
            let (fx, fy) = sample_offset(x, y, n, i, j, &px, &py);
            let r = self
                .sample_in(f64::from(x) + fx, f64::from(y) + fy, false, Some(bundle), scratch, stats)
                .ok();
            let p = match &r {
                Some((c, _)) => Pixel { color: *c, alpha: 1.0, aov: None, near_miss: false },
                None => Pixel { color: self.scene.background, alpha: 0.0, aov: None, near_miss: false },
            };
            let e = encoded(&p);
            let d: f32 = (0..4).map(|c| (me[c] - e[c]).abs()).sum();
            uniform &= p.alpha == centre.alpha && d <= 0.5 * threshold;
            sum += p.color;
            probes[k] = (fx, fy, r);
        }
        if uniform {
            Pixel { color: sum / 5.0, alpha: centre.alpha, aov: centre.aov, near_miss: false }
        } else {
            self.supersampled_with(x, y, &probes, Some(centre), bundle, Some(threshold), scratch, stats)
        }
    }

    /// Pixel `(x, y)` from its `n × n` samples (see [`sample_offset`]): the mean colour
    /// (background for the samples that miss), the fraction that hit, the attributes of the hit
    /// nearest the centre.
    fn supersampled(&self, x: u32, y: u32, scratch: &mut RayScratch, stats: &mut TraceStats) -> Pixel {
        let mut bundle = std::mem::take(&mut scratch.bundle);
        self.pixel_bundle(x, y, &mut bundle);
        let pixel = self.supersampled_with(x, y, &[], None, &bundle, None, scratch, stats);
        scratch.bundle = bundle;
        pixel
    }

    /// As [`Context::supersampled`], with the four corner samples already traced (`known`,
    /// in the order (0, 0), (n − 1, 0), (0, n − 1), (n − 1, n − 1); empty: none), the centre
    /// sample if traced (for odd `n`, the sample of the middle stratum) and a recorded walk
    /// covering the pixel ([`Context::pixel_bundle`]).
    ///
    /// With `refine = Some(threshold)` (and `n ≥ 3`), adaptively, as POV-Ray's method 2 does
    /// on its corner grid: the samples of the strata on rows and columns 0, n/2 and n − 1 are
    /// traced first; each of the four quadrants they bound whose four corner samples all hit
    /// or all miss and differ from the first by at most half of `threshold` (sRGB + alpha) is
    /// uniform, and its other strata take the mean of those corners; the rest are traced.
    #[allow(clippy::too_many_arguments)]
    fn supersampled_with(
        &self,
        x: u32,
        y: u32,
        known: &[TracedSample],
        centre: Option<&Pixel>,
        bundle: &[Walk],
        refine: Option<f32>,
        scratch: &mut RayScratch,
        stats: &mut TraceStats,
    ) -> Pixel {
        let n = self.n as usize;
        let (px, py) = pixel_permutations(x, y, self.n);
        // Per stratum `i + n·j`: its traced sample, or the colour it takes from a uniform quadrant.
        let mut traced: [Option<TracedSample>; 64] = [None; 64];
        let mut filled: [Option<Option<Vec3>>; 64] = [None; 64];
        for (k, &(i, j)) in [(0, 0), (n - 1, 0), (0, n - 1), (n - 1, n - 1)].iter().enumerate() {
            if let Some(&t) = known.get(k) {
                traced[i + n * j] = Some(t);
            }
        }
        // For odd n the pixel's centre lies in the middle stratum: its centre sample serves.
        if let (Some(c), 1) = (centre, n % 2) {
            let m = n / 2;
            traced[m + n * m] = Some((0.5, 0.5, c.aov.filter(|_| c.alpha == 1.0).map(|a| (c.color, a))));
        }
        let trace = |i: usize, j: usize, scratch: &mut RayScratch, stats: &mut TraceStats| -> TracedSample {
            let (fx, fy) = sample_offset(x, y, self.n, i as u32, j as u32, &px, &py);
            let r = self
                .sample_in(f64::from(x) + fx, f64::from(y) + fy, false, Some(bundle), scratch, stats)
                .ok();
            (fx, fy, r)
        };
        if let (Some(threshold), true) = (refine, n >= 3) {
            let m = n / 2;
            let lines = [0, m, n - 1];
            for &j in &lines {
                for &i in &lines {
                    if traced[i + n * j].is_none() {
                        traced[i + n * j] = Some(trace(i, j, scratch, stats));
                    }
                }
            }
            let mut must = [false; 64];
            for (i0, i1) in [(0, m), (m, n - 1)] {
                for (j0, j1) in [(0, m), (m, n - 1)] {
                    let corners = [(i0, j0), (i1, j0), (i0, j1), (i1, j1)]
                        .map(|(i, j)| traced[i + n * j].expect("lines traced").2.map(|h| h.0));
                    let pixel = |c: Option<Vec3>| Pixel {
                        color: c.unwrap_or(self.scene.background),
                        alpha: if c.is_some() { 1.0 } else { 0.0 },
                        aov: None,
                        near_miss: false,
                    };
                    let first = encoded(&pixel(corners[0]));
                    let uniform = corners.iter().all(|&c| {
                        let e = encoded(&pixel(c));
                        c.is_some() == corners[0].is_some()
                            && (0..4).map(|k| (first[k] - e[k]).abs()).sum::<f32>() <= 0.5 * threshold
                    });
                    let mean = corners[0]
                        .map(|_| corners.iter().map(|c| c.unwrap_or(Vec3::ZERO)).sum::<Vec3>() / 4.0);
                    for j in j0..=j1 {
                        for i in i0..=i1 {
                            if uniform {
                                filled[i + n * j].get_or_insert(mean);
                            } else {
                                must[i + n * j] = true;
                            }
                        }
                    }
                }
            }
            for k in 0..n * n {
                if traced[k].is_none() && must[k] {
                    traced[k] = Some(trace(k % n, k / n, scratch, stats));
                }
            }
        } else {
            for j in 0..n {
                for i in 0..n {
                    if traced[i + n * j].is_none() {
                        traced[i + n * j] = Some(trace(i, j, scratch, stats));
                    }
                }
            }
        }
        let mut sum = Vec3::ZERO;
        let mut hits = 0u32;
        let mut best: Option<(f64, HitAttributes)> = None;
        for k in 0..n * n {
            match (traced[k], filled[k]) {
                (Some((fx, fy, Some((c, attrs)))), _) => {
                    sum += c;
                    hits += 1;
                    let r2 = (fx - 0.5).powi(2) + (fy - 0.5).powi(2);
                    if best.is_none_or(|(b, _)| r2 < b) {
                        best = Some((r2, attrs));
                    }
                }
                (Some((_, _, None)), _) | (None, Some(None)) => {}
                (None, Some(Some(c))) => {
                    sum += c;
                    hits += 1;
                }
                (None, None) => unreachable!("every stratum is traced or filled"),
            }
        }
        let total = (n * n) as f32;
        let alpha = hits as f32 / total;
        Pixel {
            color: sum / total + self.scene.background * (1.0 - alpha),
            alpha,
            aov: best.map(|b| b.1),
            near_miss: false,
        }
    }
}

/// A sample already traced: its offset in the pixel and its colour and attributes if it hit.
type TracedSample = (f64, f64, Option<(Vec3, HitAttributes)>);

/// The sRGB-encoded colour and alpha of a pixel, for contrast tests.
fn encoded(p: &Pixel) -> [f32; 4] {
    let c = p.color.to_array().map(linear_to_srgb);
    [c[0], c[1], c[2], p.alpha]
}

/// Ray-trace `scene` (assumes `opts` is valid, see [`RenderRequest::validate`]; `field` is the
/// scene model's field, used for shading).
///
/// Two passes over 16×16 tiles in parallel: every pixel's centre sample (4×4 blocks of pixels
/// sharing one recorded walk of the key hierarchy), then (with more than one sample) the `n × n` jittered samples of the pixels picked by
/// [`RenderRequest::aa_threshold`] from the first pass. Each pixel depends only on the scene,
/// the options and its position, never on threads or the order of tiles.
#[must_use]
pub fn trace_image(scene: &Scene, field: &Field, opts: &RenderRequest) -> TraceOutput {
    let started = Instant::now();
    let (width, height) = (opts.width, opts.height);
    let view = scene.camera_for(width, height).view(width, height);
    let tracer = Tracer::new(&scene.model);
    let ctx = Context {
        scene,
        field,
        tracer: &tracer,
        view,
        n: grid_side(opts.samples),
        shadows: opts.shadows && !scene.lighting.lights.is_empty(),
        bump: scene.surface.bump != Bump::None,
        jac_eps: 1e-5 * tracer.min_extent,
        shadow_offset: 1e-6 * tracer.min_extent,
        footprint: {
            let spacing = 2.0 * view.half_h / view.height;
            if view.ortho {
                (spacing, 0.0)
            } else {
                (0.0, spacing)
            }
        },
    };
    let w = width as usize;
    let all = ctx.n > 1 && opts.aa_threshold == 0.0;
    let blank = Pixel { color: scene.background, alpha: 0.0, aov: None, near_miss: false };

    // Pass 1: the centre sample of every pixel (or, with a zero threshold, straight to the
    // full grid), a row of tiles per task, written in place.
    let mut pixels = vec![blank; w * height as usize];
    let band = w * TILE as usize;
    let mut stats = pixels
        .par_chunks_mut(band)
        .enumerate()
        .map_init(RayScratch::default, |scratch, (row, out)| {
            let (steps, limit) = (scratch.steps(), scratch.step_limit_hits());
            let mut st = TraceStats::default();
            let y0 = row as u32 * TILE;
            let th = (out.len() / w) as u32;
            let mut block = [blank; (CENTRE_BLOCK * CENTRE_BLOCK) as usize];
            for x0 in (0..width).step_by(TILE as usize) {
                let tw = TILE.min(width - x0);
                if all {
                    for y in y0..y0 + th {
                        for x in x0..x0 + tw {
                            st.supersampled_pixels += 1;
                            out[x as usize + w * (y - y0) as usize] =
                                ctx.supersampled(x, y, scratch, &mut st);
                        }
                    }
                    continue;
                }
                // Blocks of pixels share one walk of the hierarchy.
                for by in (y0..y0 + th).step_by(CENTRE_BLOCK as usize) {
                    for bx in (x0..x0 + tw).step_by(CENTRE_BLOCK as usize) {
                        let (bw, bh) = (CENTRE_BLOCK.min(x0 + tw - bx), CENTRE_BLOCK.min(y0 + th - by));
                        ctx.centre_block((bx, by), (bw, bh), ctx.n > 1, scratch, &mut st, &mut block);
                        for j in 0..bh {
                            for i in 0..bw {
                                out[(bx + i) as usize + w * (by - y0 + j) as usize] =
                                    block[(i + bw * j) as usize];
                            }
                        }
                    }
                }
            }
            st.steps = scratch.steps() - steps;
            st.step_limit_hits = scratch.step_limit_hits() - limit;
            st
        })
        .reduce(TraceStats::default, |mut a, b| {
            a.add(&b);
            a
        });

    // Pass 2: supersample where a 4-neighbour's centre sample differs, and
    // where a centre ray missed by less than a pixel.
    if ctx.n > 1 && !all {
        let background = encoded(&blank);
        let encoded: Vec<[f32; 4]> = pixels
            .par_iter()
            .map(|p| if p.alpha == 0.0 && p.color == blank.color { background } else { encoded(p) })
            .collect();
        let contrast = |x: u32, y: u32| -> bool {
            if pixels[x as usize + w * y as usize].near_miss {
                return true;
            }
            let me = encoded[x as usize + w * y as usize];
            let differs = |nx: u32, ny: u32| {
                let o = encoded[nx as usize + w * ny as usize];
                let d: f32 = (0..4).map(|k| (me[k] - o[k]).abs()).sum();
                d > opts.aa_threshold
            };
            (x > 0 && differs(x - 1, y))
                || (x + 1 < width && differs(x + 1, y))
                || (y > 0 && differs(x, y - 1))
                || (y + 1 < height && differs(x, y + 1))
        };
        let second: Vec<(Vec<(usize, Pixel)>, TraceStats)> = tiles(width, height)
            .par_iter()
            .map_init(RayScratch::default, |scratch, &(x0, y0, tw, th)| {
                let (steps, limit) = (scratch.steps(), scratch.step_limit_hits());
                let mut st = TraceStats::default();
                let mut px = Vec::new();
                // The flagged pixels of each block share one walk (over the whole block).
                let mut bundle = std::mem::take(&mut scratch.bundle);
                for by in (y0..y0 + th).step_by(CENTRE_BLOCK as usize) {
                    for bx in (x0..x0 + tw).step_by(CENTRE_BLOCK as usize) {
                        let (bw, bh) = (CENTRE_BLOCK.min(x0 + tw - bx), CENTRE_BLOCK.min(y0 + th - by));
                        let mut walked = false;
                        for y in by..by + bh {
                            for x in bx..bx + bw {
                                if !contrast(x, y) {
                                    continue;
                                }
                                if !walked {
                                    let (fx, fy) = (f64::from(bx), f64::from(by));
                                    ctx.rect_bundle(
                                        (fx, fy),
                                        (fx + f64::from(bw), fy + f64::from(bh)),
                                        &mut bundle,
                                    );
                                    walked = true;
                                }
                                let i = x as usize + w * y as usize;
                                let p = ctx.refined(
                                    x,
                                    y,
                                    &pixels[i],
                                    opts.aa_threshold,
                                    &bundle,
                                    scratch,
                                    &mut st,
                                );
                                st.supersampled_pixels += 1;
                                px.push((i, p));
                            }
                        }
                    }
                }
                scratch.bundle = bundle;
                st.steps = scratch.steps() - steps;
                st.step_limit_hits = scratch.step_limit_hits() - limit;
                (px, st)
            })
            .collect();
        for (px, st) in &second {
            stats.add(st);
            for &(i, p) in px {
                pixels[i] = p;
            }
        }
    }

    let image = Image {
        width,
        height,
        pixels: pixels.par_iter().map(|p| p.color).collect(),
        alpha: pixels.par_iter().map(|p| p.alpha).collect(),
    };
    let aov = AovPlanes {
        fhc: pixels.par_iter().map(|p| p.aov.map_or([0.0; 3], |a| a.fhc)).collect(),
        normal: pixels.par_iter().map(|p| p.aov.map_or([0.0; 3], |a| a.normal)).collect(),
        depth: pixels.par_iter().map(|p| p.aov.map_or(f32::INFINITY, |a| a.depth)).collect(),
        coverage: image.alpha.clone(),
    };
    TraceOutput { image, aov, stats, trace_time: started.elapsed() }
}

/// Render `scene` with the ray tracer: rays against the exact iso-surface, shaded at each hit
/// by the same [`Surface::shade`](crate::Surface::shade) as the rasterizer, no mesh.
pub fn render_trace(
    scene: &Scene,
    field: &Field,
    req: &RenderRequest,
    progress: &(dyn Fn(Stage) + Sync),
) -> Result<TraceOutput, RenderError> {
    let req = RenderRequest { renderer: RendererKind::Raytrace, ..*req };
    req.validate()?;
    progress(Stage::Trace);
    Ok(trace_image(scene, field, &req))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_pattern_is_stratified_on_the_coarse_and_the_fine_grid() {
        for n in 1..=8u32 {
            for (x, y) in [(0, 0), (17, 3), (639, 479)] {
                let (px, py) = pixel_permutations(x, y, n);
                let mut coarse = std::collections::HashSet::new();
                let (mut fine_x, mut fine_y) =
                    (std::collections::HashSet::new(), std::collections::HashSet::new());
                for j in 0..n {
                    for i in 0..n {
                        let (fx, fy) = sample_offset(x, y, n, i, j, &px, &py);
                        assert!((0.0..1.0).contains(&fx) && (0.0..1.0).contains(&fy));
                        let nf = f64::from(n);
                        coarse.insert(((fx * nf) as u32, (fy * nf) as u32));
                        fine_x.insert((fx * nf * nf) as u32);
                        fine_y.insert((fy * nf * nf) as u32);
                    }
                }
                let n2 = (n * n) as usize;
                assert_eq!((coarse.len(), fine_x.len(), fine_y.len()), (n2, n2, n2), "n = {n}");
            }
        }
    }
    use crate::model::Key;

    /// The first crossing of `F ≥ magic` by dense sampling and bisection (the reference).
    fn reference(field: &Field, o: DVec3, d: DVec3, s1: f64) -> Option<f64> {
        let n = 200_000;
        let mut prev = 0.0;
        for i in 1..=n {
            let s = s1 * f64::from(i) / f64::from(n);
            if field.value(o + d * s) >= field.magic() {
                let (mut lo, mut hi) = (prev, s);
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    if field.value(o + d * mid) >= field.magic() {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return Some(hi);
            }
            prev = s;
        }
        None
    }

    fn random_model(seed: u64, kernel: Kernel) -> Model {
        let mut s = seed;
        let mut r = move || {
            s = splitmix(s);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let keys = (0..12)
            .map(|i| {
                let p = DVec3::new(r(), r(), r()) * 3.0 - 1.5;
                let mut k = Key::new(p, 0.5 + r())
                    .with_kernel(kernel)
                    .with_axes(DVec3::new(0.3 + r(), 0.3 + r(), 0.1 + r()))
                    .with_rotation(DVec3::new(r(), r(), r()) * 360.0)
                    .with_strength(if i % 5 == 4 { -0.7 } else { 0.6 + r() });
                if i % 3 == 0 {
                    k = k.with_shape(KeyShape::Segment { length: 0.2 + r() });
                }
                k
            })
            .collect();
        Model::new(keys)
    }

    #[test]
    fn hits_agree_with_dense_sampling_for_every_kernel() {
        let mut scratch = RayScratch::default();
        for (ki, kernel) in Kernel::ALL.into_iter().enumerate() {
            let model = random_model(17 + ki as u64, kernel);
            let field = model.field();
            let tracer = Tracer::new(&model);
            let mut hits = 0;
            for r in 0..120u32 {
                let (a, b) = jitter(r, ki as u32, 7);
                let o = DVec3::new(
                    6.0 * (a * std::f64::consts::TAU).cos(),
                    4.0 * b - 2.0,
                    6.0 * (a * std::f64::consts::TAU).sin(),
                );
                let target = DVec3::new(b - 0.5, a - 0.5, 0.3 * (a - b)) * 2.0;
                let d = (target - o).normalize();
                let got = tracer.first_hit(o, d, 0.0, 14.0, &mut scratch);
                let want = reference(&field, o, d, 14.0);
                match (got, want) {
                    (Some(g), Some(w)) => {
                        hits += 1;
                        assert!(g <= w + 1e-9, "{kernel:?} ray {r}: hit at {g}, reference {w}");
                        assert!(
                            (g - w).abs() < 1e-6,
                            "{kernel:?} ray {r}: hit at {g}, reference {w} (a thinner part missed by sampling?)"
                        );
                        let v = field.value(o + d * g);
                        assert!((v - field.magic()).abs() < 1e-9, "{kernel:?} ray {r}: F = {v} at the hit");
                    }
                    (None, Some(w)) => panic!("{kernel:?} ray {r}: missed, reference hit at {w}"),
                    (Some(g), None) => {
                        // Sampling can step over a thin part; the hit must be genuine.
                        let v = field.value(o + d * g);
                        assert!(v >= field.magic() - 1e-9, "{kernel:?} ray {r}: false hit, F = {v}");
                    }
                    (None, None) => {}
                }
            }
            assert!(hits > 20, "{kernel:?}: only {hits} rays hit");
        }
    }

    #[test]
    fn segment_pieces_cover_the_capsule_exactly() {
        let model = Model::new(vec![Key::new(DVec3::ZERO, 1.0)
            .with_shape(KeyShape::Segment { length: 2.0 })
            .with_rotation(DVec3::new(10.0, 20.0, 30.0))
            .with_axes(DVec3::new(1.0, 0.5, 0.8))]);
        let field = model.field();
        let tracer = Tracer::new(&model);
        let mut pieces = Vec::new();
        for r in 0..200u32 {
            let (a, b) = jitter(r, 1, 2);
            let o = DVec3::new(
                3.0 * (a * std::f64::consts::TAU).cos(),
                2.0 * b - 1.0,
                3.0 * (a * std::f64::consts::TAU).sin(),
            );
            let d = (DVec3::new(b - 0.5, 0.4 * (a - 0.5), 0.0) - o).normalize();
            pieces.clear();
            tracer.key_pieces(&tracer.keys[0], o, d, 0.0, 10.0, &mut pieces);
            for p in &pieces {
                for t in 0..=10 {
                    let s = p.s0 + (p.s1 - p.s0) * f64::from(t) / 10.0;
                    let q = model.keys[0].key_from_world(o + d * s);
                    let want = model.keys[0].normalised_distance_sq(q);
                    let tt = s - p.sc;
                    let got = p.uc + p.c * tt * tt;
                    assert!((got - want).abs() < 1e-9, "ray {r}: u {got} vs {want}");
                }
            }
            // Pieces abut and their union is where the field is non-zero.
            for w in pieces.windows(2) {
                assert!((w[0].s1 - w[1].s0).abs() < 1e-12, "ray {r}: gap between pieces");
            }
            for t in 0..400 {
                let s = 10.0 * f64::from(t) / 400.0;
                let inside = field.value(o + d * s) > 0.0;
                let covered = pieces.iter().any(|p| p.s0 <= s && s <= p.s1);
                assert!(!inside || covered, "ray {r}: s = {s} in the support but in no piece");
            }
        }
    }
}
