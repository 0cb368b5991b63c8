//! The ray tracer: rays against the exact iso-surface `F = magic`, no mesh.
//! The algorithm and its guarantees are documented on [`render_trace`], the public face of
//! this module.
//!
//! # Where things are
//!
//! `intersect`: the [`Tracer`] and its one query, [`Tracer::first_hit`] of a [`RayQuery`]
//! (pieces, sweep, safe steps, near misses); `bvh`: the key hierarchy and its walks;
//! `sampling`: where a pixel's samples lie; `pixel`: tracing and shading the samples of one
//! pixel and combining them; here: the passes over the image ([`trace_image`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

// std's `Instant::now` panics in the browser (wasm32-unknown-unknown); this is std's elsewhere.
use web_time::Instant;

use glam::Vec3;
use rayon::prelude::*;

use super::aov::AovPlanes;
use super::image::Image;
use super::request::{RenderError, RenderRequest, Stage};
use crate::model::Field;
use crate::scene::{RendererKind, Scene};
use pixel::{Context, Pixel};

pub use bvh::Walk;
pub use intersect::{RayHit, RayQuery, RayScratch, Tracer};
pub use sampling::jitter;

mod bvh;
mod intersect;
mod pixel;
mod sampling;
#[cfg(test)]
mod tests;

/// Side of the square tiles the image is traced in, pixels.
pub const TILE: u32 = 16;

/// Side of the square blocks of pixels whose centre rays share one walk of the key hierarchy
/// (a divisor of [`TILE`]).
const CENTRE_BLOCK: u32 = 4;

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
    /// Keys the walks of the key hierarchy reached, all rays together (a walk shared by a
    /// block of pixels counted once, as far as its rays needed it): with the steps, what
    /// tracing cost.
    pub key_visits: u64,
    /// Sub-intervals reported as hit after the safety cap of 10 000 steps (expected 0).
    pub step_limit_hits: u64,
}

impl TraceStats {
    fn add(&mut self, o: &TraceStats) {
        self.primary_rays += o.primary_rays;
        self.hits += o.hits;
        self.shadow_rays += o.shadow_rays;
        self.supersampled_pixels += o.supersampled_pixels;
        self.steps += o.steps;
        self.key_visits += o.key_visits;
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

/// Ray-trace `scene` (assumes `opts` is valid, see [`RenderRequest::validate`]; `field` is the
/// scene model's field: the tracer takes the keys' frames from it, and shading its values).
///
/// Two passes over 16×16 tiles in parallel: every pixel's centre sample (4×4 blocks of pixels
/// sharing one recorded walk of the key hierarchy), then (with more than one sample) the
/// `n × n` jittered samples of the pixels picked by [`RenderRequest::aa_threshold`] from the
/// first pass. Each pixel depends only on the scene, the options and its position, never on
/// threads or the order of tiles.
///
/// [`RenderError::Cancelled`] when `cancel` was set before the image was finished (read at
/// every tile); [`RenderError::NonFiniteFhc`] at a hit whose `<f,h,c>` is not finite.
pub fn trace_image(
    scene: &Scene,
    field: &Field,
    opts: &RenderRequest,
    cancel: &AtomicBool,
) -> Result<TraceOutput, RenderError> {
    let started = Instant::now();
    let tracer = Tracer::from_field(field);
    let ctx = Context::new(scene, field, &tracer, opts);
    let size = (opts.width, opts.height);
    // A non-finite `<f,h,c>` stops the image as a cancel does.
    let cancelled = || cancel.load(Ordering::Relaxed) || ctx.non_finite.get().is_some();
    // With a zero threshold every pixel gets its full pattern in the first pass.
    let all = ctx.n > 1 && opts.aa_threshold == 0.0;
    let (mut pixels, mut stats) = centre_pass(&ctx, size, all, &cancelled);
    if ctx.n > 1 && !all && !cancelled() {
        stats.add(&refine_pass(&ctx, size, opts.aa_threshold, &mut pixels, &cancelled));
    }
    if let Some(&p) = ctx.non_finite.get() {
        return Err(RenderError::NonFiniteFhc(Box::new(field.non_finite_fhc(p).named(&scene.model))));
    }
    if cancelled() {
        return Err(RenderError::Cancelled);
    }
    let (image, aov) = planes(&pixels, size, scene.background);
    Ok(TraceOutput { image, aov, stats, trace_time: started.elapsed() })
}

/// Pass 1: the centre sample of every pixel, in blocks sharing one walk of the hierarchy
/// (with `all`: every pixel's full pattern instead), a row of tiles per task, written in place.
fn centre_pass(
    ctx: &Context,
    (width, height): (u32, u32),
    all: bool,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> (Vec<Pixel>, TraceStats) {
    let w = width as usize;
    let blank = ctx.blank();
    let mut pixels = vec![blank; w * height as usize];
    let stats = pixels
        .par_chunks_mut(w * TILE as usize)
        .enumerate()
        .map_init(RayScratch::default, |scratch, (row, out)| {
            counted(scratch, |scratch, st| {
                let y0 = row as u32 * TILE;
                let th = (out.len() / w) as u32;
                let mut block = [blank; (CENTRE_BLOCK * CENTRE_BLOCK) as usize];
                for x0 in (0..width).step_by(TILE as usize) {
                    if cancelled() {
                        break;
                    }
                    let tw = TILE.min(width - x0);
                    if all {
                        for y in y0..y0 + th {
                            for x in x0..x0 + tw {
                                st.supersampled_pixels += 1;
                                out[x as usize + w * (y - y0) as usize] = ctx.supersampled(x, y, scratch, st);
                            }
                        }
                        continue;
                    }
                    for (bx, by, bw, bh) in blocks((x0, y0), (tw, th)) {
                        ctx.centre_block((bx, by), (bw, bh), ctx.n > 1, scratch, st, &mut block);
                        for j in 0..bh {
                            for i in 0..bw {
                                out[(bx + i) as usize + w * (by - y0 + j) as usize] =
                                    block[(i + bw * j) as usize];
                            }
                        }
                    }
                }
            })
            .1
        })
        .reduce(TraceStats::default, |mut a, b| {
            a.add(&b);
            a
        });
    (pixels, stats)
}

/// Pass 2: supersample (see [`Context::refined`]) the pixels whose centre sample differs from
/// a 4-neighbour's by more than `threshold`, and those whose centre ray missed by less than a
/// pixel; the flagged pixels of a block share one walk (over the whole block).
fn refine_pass(
    ctx: &Context,
    (width, height): (u32, u32),
    threshold: f32,
    pixels: &mut [Pixel],
    cancelled: &(dyn Fn() -> bool + Sync),
) -> TraceStats {
    let w = width as usize;
    let blank = ctx.blank();
    let background = blank.encoded();
    let encoded: Vec<[f32; 4]> = pixels
        .par_iter()
        .map(|p| if p.alpha == 0.0 && p.color == blank.color { background } else { p.encoded() })
        .collect();
    let centres: &[Pixel] = pixels;
    let contrast = |x: u32, y: u32| -> bool {
        if centres[x as usize + w * y as usize].near_miss {
            return true;
        }
        let me = encoded[x as usize + w * y as usize];
        let differs = |nx: u32, ny: u32| {
            let o = encoded[nx as usize + w * ny as usize];
            let d: f32 = (0..4).map(|k| (me[k] - o[k]).abs()).sum();
            d > threshold
        };
        (x > 0 && differs(x - 1, y))
            || (x + 1 < width && differs(x + 1, y))
            || (y > 0 && differs(x, y - 1))
            || (y + 1 < height && differs(x, y + 1))
    };
    let refined: Vec<(Vec<(usize, Pixel)>, TraceStats)> = tiles(width, height)
        .par_iter()
        .map_init(RayScratch::default, |scratch, &(x0, y0, tw, th)| {
            counted(scratch, |scratch, st| {
                let mut px = Vec::new();
                if cancelled() {
                    return px;
                }
                let mut bundle = std::mem::take(&mut scratch.bundle);
                for (bx, by, bw, bh) in blocks((x0, y0), (tw, th)) {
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
                            let p = ctx.refined(x, y, &centres[i], threshold, &mut bundle, scratch, st);
                            st.supersampled_pixels += 1;
                            px.push((i, p));
                        }
                    }
                }
                scratch.bundle = bundle;
                px
            })
        })
        .collect();
    let mut stats = TraceStats::default();
    for (px, st) in &refined {
        stats.add(st);
        for &(i, p) in px {
            pixels[i] = p;
        }
    }
    stats
}

/// The image and the AOV planes of the finished pixels.
fn planes(pixels: &[Pixel], (width, height): (u32, u32), background: Vec3) -> (Image, AovPlanes) {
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
        background: background.to_array(),
    };
    (image, aov)
}

/// Run `work` with `scratch` and fresh counts, then add to those the root finder's steps it
/// took (the scratch's counters run on across the tasks of its thread): its result and counts.
fn counted<T>(
    scratch: &mut RayScratch,
    work: impl FnOnce(&mut RayScratch, &mut TraceStats) -> T,
) -> (T, TraceStats) {
    let (steps, keys, limit) = (scratch.steps(), scratch.key_visits(), scratch.step_limit_hits());
    let mut st = TraceStats::default();
    let out = work(scratch, &mut st);
    st.steps = scratch.steps() - steps;
    st.key_visits = scratch.key_visits() - keys;
    st.step_limit_hits = scratch.step_limit_hits() - limit;
    (out, st)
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

/// The [`CENTRE_BLOCK`]-sided blocks of the `tw × th` tile at `(x0, y0)`: `(x, y, w, h)`, row
/// by row.
fn blocks((x0, y0): (u32, u32), (tw, th): (u32, u32)) -> impl Iterator<Item = (u32, u32, u32, u32)> {
    (y0..y0 + th).step_by(CENTRE_BLOCK as usize).flat_map(move |by| {
        (x0..x0 + tw)
            .step_by(CENTRE_BLOCK as usize)
            .map(move |bx| (bx, by, CENTRE_BLOCK.min(x0 + tw - bx), CENTRE_BLOCK.min(y0 + th - by)))
    })
}

/// Render `scene` with the ray tracer: rays against the exact iso-surface, shaded at each hit
/// by the same [`Surface::shade`](crate::Surface::shade) as the rasterizer, no mesh.
///
/// It shares everything but visibility with the rasterizer: the scene, camera ([`View::ray`](crate::View::ray)),
/// lights, textures and the one shading function ([`Surface::shade`](crate::Surface::shade)), which it
/// calls at the exact hit with the analytic normal `−∇F/|∇F|`, `<f,h,c>` from
/// [`Field::sample`] and the tangential Jacobian `∂<f,h,c>/∂P` by central differences. Its
/// output (image with coverage alpha, and [`AovPlanes`]) is what the rasterizer is checked
/// against.
///
/// # Finding the first hit of a ray `o + s·d`
///
/// 1. **Culling.** A bounding-volume hierarchy over the keys' support boxes lists the keys whose box the ray
///    meets, nearest subtree first (a [`Walk`](crate::Walk)), with a *frontier*: no key not listed yet
///    starts before it. The sweep below runs up to each new frontier, so a ray stops at its
///    first hit without visiting (or even finding) the keys behind it.
/// 2. **Intervals.** For each listed key, the ray's exact entry and exit of its support: in the
///    key's unit frame `q(s) = a + s·b`, a point key's `u(s) = |q(s)|²` is a quadratic, written
///    `u = u_c + c·(s − s_c)²` about the ray's closest approach (no cancellation near the hit).
///    A segment key's support (a capsule) is cut where `q_x = ±half` into up to three *pieces*
///    (cap, cylinder, cap), each again `u_c + c·(s − s_c)²` over its own span, so on any piece
///    `u` is one quadratic. The pieces' ends split the ray into sub-intervals on each of which
///    the set of active pieces is fixed; a sweep visits them front to back (in order of the
///    pieces' starts) and stops at the first hit. Outside every piece `F = 0 < magic`: nothing
///    to search.
/// 3. **Rejection.** Every kernel decreases with `u`, so over a sub-interval `[a, b]` each
///    term's range follows exactly from the range of its `u` (the quadratic's minimum and
///    maximum on `[a, b]`): `F ≤ Σ_{strength>0} strength·K(u_min) + Σ_{strength<0}
///    strength·K(u_max)`. When that bound is below `magic` the sub-interval holds no surface
///    (most sub-intervals of most rays end here).
/// 4. **Safe stepping.** Otherwise, with `M` a bound on `|F''(s)|` over `[a, b]` (per term
///    `|strength|·(max|K''|·max|u′|² + max|K′|·2c)`, with `max|K′|` and `max|K″|` taken over
///    the term's `u` range — both are non-increasing in `u` for every kernel — and
///    `max|u′| = 2c·max(|a − s_c|, |b − s_c|)`), Taylor's theorem gives
///    `F(s + h) ≤ F(s) + F′(s)·h + M·h²/2`. From a point where `F < magic` the step
///    `h` solving `F + F′h + Mh²/2 = magic` therefore cannot pass a point where `F ≥ magic`:
///    no step can cross a thin part or skip a grazing hit. Near a transversal crossing the step
///    tends to the Newton step from outside (quadratic convergence, no bracketing needed);
///    at a near miss it shrinks to `√(2·gap/M)` only while the ray is near the surface. The
///    sweep stops when a step is below `1e-12·(|s| + L)` (`L`: the size of the model): the
///    hit is then on `F = magic` to full double precision. This works for all five kernels,
///    including the non-polynomial Blinn and metaball kernels, which is why it was chosen over
///    POV-Ray's per-interval polynomial (exact only for the polynomial kernels).
///
/// Guarantees: a ray reports a hit exactly when `F ≥ magic` somewhere along it (up to rounding
/// of `F` itself), at the first such point, to about 1e-12 relative; a ray that grazes a
/// surface, even touching it over a span of 1e-9, is hit; a sub-interval is never skipped
/// unless a bound proves it empty. (A sub-interval that would take more than
/// 10 000 steps (a safety cap), which no test has produced, is reported as hit
/// rather than missed.) A ray starting inside the surface (`F ≥ magic` at `s_min`) hits at
/// `s_min`.
///
/// # Images
///
/// The image is cut into 16×16 tiles traced in parallel (rayon), each with its own scratch
/// buffers (no allocation per ray once they have grown). With one sample, a pixel is its
/// centre ray. With `samples = n²`, a supersampled pixel is the mean of `n × n` rays placed
/// by correlated multi-jittered sampling (one per cell of the `n × n` grid and one per row and
/// column of the fine `n² × n²` grid, jittered by a hash of the pixel and sample index), the
/// background standing in for the rays that miss; its alpha is the fraction that hit.
///
/// Antialiasing is adaptive, as POV-Ray's: a first pass traces every pixel's centre ray; the
/// pixels whose centre sample differs from one of its four neighbours' by more than
/// [`RenderRequest::aa_threshold`] (silhouettes, texture edges, shadow edges; both pixels of
/// each such pair), and those whose centre ray missed by less than a pixel
/// ([`RayQuery::near`]: the pixels just outside a silhouette, thin parts and slivers
/// between pixel centres), get a second pass. It first traces the four corner samples of the
/// pixel's pattern: when they agree with its centre (all hit or all miss, within half the
/// threshold), the contrast belongs to a neighbour and those five samples are the pixel;
/// otherwise it gets all `n × n` (the four reused). The rays of one pixel share one walk of
/// the key hierarchy ([`Tracer::bundle`]: the centre ray's, against boxes grown by the
/// pixel's footprint), so a supersample costs only its own sweep. A threshold of 0
/// supersamples every pixel. What the adaptive pass can miss: a feature smaller than a pixel
/// that no centre ray comes near and that falls between the five probes (a whole key thinner
/// than a pixel between two centres), which `aa_threshold = 0` renders.
/// Each pass depends only on the scene, the options and pixel positions, so results do not
/// depend on the number of threads or the order of tiles.
///
/// Hard shadows (optional) cast one ray from each shaded point towards each light, from a
/// point offset off the surface along the normal (`1e-6` of the thinnest key). AOVs per
/// pixel come from the hit sample nearest the pixel centre (the centre ray itself where it
/// hits).
pub fn render_trace(
    scene: &Scene,
    field: &Field,
    req: &RenderRequest,
    progress: &(dyn Fn(Stage) + Sync),
) -> Result<TraceOutput, RenderError> {
    render_trace_cancellable(scene, field, req, progress, &AtomicBool::new(false))
}

/// [`render_trace`], stopping with [`RenderError::Cancelled`] once `cancel` is set (read at
/// every tile).
pub(crate) fn render_trace_cancellable(
    scene: &Scene,
    field: &Field,
    req: &RenderRequest,
    progress: &(dyn Fn(Stage) + Sync),
    cancel: &AtomicBool,
) -> Result<TraceOutput, RenderError> {
    let req = RenderRequest { renderer: RendererKind::Raytrace, ..*req };
    req.validate()?;
    scene.camera_for(req.width, req.height).try_view(req.width, req.height).map_err(RenderError::Camera)?;
    progress(Stage::Trace);
    trace_image(scene, field, &req, cancel)
}
