//! One image's pixels: the per-image [`Context`] that traces and shades camera samples
//! (`sample`, `shade`, the `<f,h,c>` `jacobian`), records the walks shared by a pixel or a
//! block of pixels (`pixel_bundle`, `rect_bundle`), and makes [`Pixel`]s: a block's centre
//! samples (`centre_block`), a flagged pixel's probes (`refined`) and its full `n × n`
//! pattern (`supersampled`).

use glam::{DMat3, DVec3, Vec3};

use super::intersect::{LazyWalk, RayQuery, RayScratch, Tracer};
use super::sampling::{grid_side, pixel_permutations, sample_offset};
use super::TraceStats;
use crate::camera::View;
use crate::model::Field;
use crate::render::image::linear_to_srgb;
use crate::render::request::RenderRequest;
use crate::scene::{Scene, TextureFilter};
use crate::shading::{per_key_fhc, Bump, SurfacePoint};
use crate::texture::Footprint;

/// What a camera sample found, for the AOVs.
#[derive(Debug, Clone, Copy)]
pub(super) struct HitAttributes {
    pub(super) fhc: [f32; 3],
    pub(super) normal: [f32; 3],
    pub(super) depth: f32,
}

/// One finished pixel.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pixel {
    pub(super) color: Vec3,
    pub(super) alpha: f32,
    pub(super) aov: Option<HitAttributes>,
    /// Its centre ray missed, but passed within a pixel of the surface.
    pub(super) near_miss: bool,
}

impl Pixel {
    /// A pixel all of whose samples hit, of colour `color` (with the attributes `aov`, if
    /// kept).
    fn hit(color: Vec3, aov: Option<HitAttributes>) -> Pixel {
        Pixel { color, alpha: 1.0, aov, near_miss: false }
    }

    /// A pixel all of whose samples missed: the `background` (with `near_miss`: its centre
    /// ray passed within a pixel of the surface).
    pub(super) fn miss(background: Vec3, near_miss: bool) -> Pixel {
        Pixel { color: background, alpha: 0.0, aov: None, near_miss }
    }

    /// Its sRGB-encoded colour and alpha, for contrast tests.
    pub(super) fn encoded(&self) -> [f32; 4] {
        let c = self.color.to_array().map(linear_to_srgb);
        [c[0], c[1], c[2], self.alpha]
    }
}

/// Everything the image passes need to trace and shade a pixel.
pub(super) struct Context<'a> {
    scene: &'a Scene,
    field: &'a Field,
    tracer: &'a Tracer,
    view: View,
    /// The side of a pixel's `n × n` sample pattern.
    pub(super) n: u32,
    shadows: bool,
    bump: bool,
    /// Textures filtered over each sample's footprint.
    filtered: bool,
    /// Central-difference step for the Jacobian.
    jac_eps: f64,
    /// Shadow rays start this far off the surface.
    shadow_offset: f64,
    /// A pixel's spacing at distance `s` along a camera ray: `r0 + r1·s` (world units).
    footprint: (f64, f64),
    /// The first hit point found whose `<f,h,c>` is not finite: the image is refused
    /// ([`NonFiniteFhc`](crate::model::NonFiniteFhc)) and tracing stops early.
    pub(super) non_finite: std::sync::OnceLock<DVec3>,
}

impl<'a> Context<'a> {
    /// The context of one image of `scene` (`field`: its model's field, `tracer`: its ray
    /// tracer) for the request `opts`.
    pub(super) fn new(scene: &'a Scene, field: &'a Field, tracer: &'a Tracer, opts: &RenderRequest) -> Self {
        let view = scene.camera_for(opts.width, opts.height).view(opts.width, opts.height);
        Context {
            scene,
            field,
            tracer,
            view,
            n: grid_side(opts.samples),
            shadows: opts.shadows && !scene.lighting.lights.is_empty(),
            bump: scene.surface.bump != Bump::None,
            // A uniform surface looks the same unfiltered: no Jacobian (four `<f,h,c>` lookups
            // per hit) and no footprint for it.
            filtered: opts.texture_filter == TextureFilter::Box && !scene.surface.ignores_fhc(),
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
            non_finite: std::sync::OnceLock::new(),
        }
    }

    /// A pixel with no sample traced yet: the background, nothing hit.
    pub(super) fn blank(&self) -> Pixel {
        Pixel::miss(self.scene.background, false)
    }

    /// Trace and shade the camera ray through screen point `(sx, sy)` from the recorded walk
    /// `walk`; with `near`, a miss also says whether the ray passed within a pixel of the
    /// surface. `share` is the sample's side as a fraction of the pixel's: its texture
    /// footprint (1 for a sample that stands for the whole pixel, `1/n` for one of `n × n`).
    #[allow(clippy::too_many_arguments)]
    fn sample(
        &self,
        sx: f64,
        sy: f64,
        share: f64,
        near: bool,
        walk: &mut LazyWalk,
        scratch: &mut RayScratch,
        stats: &mut TraceStats,
    ) -> Result<(Vec3, HitAttributes), bool> {
        let (o, d) = self.view.ray(sx, sy);
        stats.primary_rays += 1;
        let ray = RayQuery { near: near.then_some(self.footprint), ..RayQuery::new(o, d) };
        let hit = self.tracer.first_hit_lazy(&ray, walk, scratch);
        let s = hit.at.ok_or(hit.near_miss)?;
        stats.hits += 1;
        Ok(self.shade(o, d, s, share, scratch, stats))
    }

    /// Shade the hit at `s` along `(o, d)` (footprint `share` of a pixel): colour and
    /// attributes.
    #[allow(clippy::too_many_arguments)]
    fn shade(
        &self,
        o: DVec3,
        d: DVec3,
        s: f64,
        share: f64,
        scratch: &mut RayScratch,
        stats: &mut TraceStats,
    ) -> (Vec3, HitAttributes) {
        let scene = self.scene;
        let field = self.field;
        let p = o + d * s;
        let sample = field.sample(p);
        let normal = (-sample.gradient).try_normalize().unwrap_or(-d);
        let fhc = sample.fhc.unwrap_or(DVec3::ZERO);
        if !fhc.is_finite() {
            let _ = self.non_finite.set(p);
        }
        let jacobian = if self.bump || self.filtered { self.jacobian(p, normal, fhc) } else { DMat3::ZERO };
        let footprint = self.filtered.then(|| {
            let (dx, dy) = self.view.pixel_axes(p, normal);
            Footprint::from_world(jacobian, dx, dy).scaled(share)
        });
        let sp =
            SurfacePoint { position: p, normal, fhc, jacobian, to_eye: -d, vertex_color: None, footprint };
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
    fn pixel_bundle(&self, x: u32, y: u32, out: &mut LazyWalk) {
        let (fx, fy) = (f64::from(x), f64::from(y));
        self.rect_bundle((fx, fy), (fx + 1.0, fy + 1.0), out);
    }

    /// Record in `out` the walk shared by every camera ray through the screen rectangle
    /// `lo..=hi`: that of the ray through its centre against boxes grown by the farthest any
    /// ray through it strays from that one inside the keys' bounds (largest at a corner of the
    /// rectangle: the angle to the centre direction is quasi-convex over the image plane).
    pub(super) fn rect_bundle(&self, lo: (f64, f64), hi: (f64, f64), out: &mut LazyWalk) {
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
        self.tracer.start_bundle(o, d, grow, out);
    }

    /// The centre samples of the `w × h` pixels from `(x0, y0)` (`CENTRE_BLOCK` at most on a
    /// side), in raster order, from one recorded walk (with `near`: noting near misses).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn centre_block(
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
                out[(i + w * j) as usize] = match self.sample(sx, sy, 1.0, near, &mut bundle, scratch, stats)
                {
                    Ok((color, aov)) => Pixel::hit(color, Some(aov)),
                    Err(near_miss) => Pixel::miss(self.scene.background, near_miss),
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
    pub(super) fn refined(
        &self,
        x: u32,
        y: u32,
        centre: &Pixel,
        threshold: f32,
        bundle: &mut LazyWalk,
        scratch: &mut RayScratch,
        stats: &mut TraceStats,
    ) -> Pixel {
        let n = self.n;
        let (px, py) = pixel_permutations(x, y, n);
        let corners = [(0, 0), (n - 1, 0), (0, n - 1), (n - 1, n - 1)];
        let me = centre.encoded();
        let mut probes: [TracedSample; 4] = [(0.0, 0.0, None); 4];
        let mut uniform = true;
        let mut sum = centre.color;
        for (k, &(i, j)) in corners.iter().enumerate() {
            let (fx, fy) = sample_offset(x, y, n, i, j, &px, &py);
            let r =
                self.sample(f64::from(x) + fx, f64::from(y) + fy, 1.0, false, bundle, scratch, stats).ok();
            let p = match &r {
                Some((c, _)) => Pixel::hit(*c, None),
                None => Pixel::miss(self.scene.background, false),
            };
            let e = p.encoded();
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
    pub(super) fn supersampled(
        &self,
        x: u32,
        y: u32,
        scratch: &mut RayScratch,
        stats: &mut TraceStats,
    ) -> Pixel {
        let mut bundle = std::mem::take(&mut scratch.bundle);
        self.pixel_bundle(x, y, &mut bundle);
        let pixel = self.supersampled_with(x, y, &[], None, &mut bundle, None, scratch, stats);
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
        bundle: &mut LazyWalk,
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
        let mut trace =
            |i: usize, j: usize, scratch: &mut RayScratch, stats: &mut TraceStats| -> TracedSample {
                let (fx, fy) = sample_offset(x, y, self.n, i as u32, j as u32, &px, &py);
                let share = 1.0 / f64::from(self.n);
                let r = self
                    .sample(f64::from(x) + fx, f64::from(y) + fy, share, false, bundle, scratch, stats)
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
                    let pixel = |c: Option<Vec3>| {
                        c.map_or(Pixel::miss(self.scene.background, false), |c| Pixel::hit(c, None))
                    };
                    let first = pixel(corners[0]).encoded();
                    let uniform = corners.iter().all(|&c| {
                        let e = pixel(c).encoded();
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
