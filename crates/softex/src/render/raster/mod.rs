//! The paper's pipeline: scene → polygonize → A-buffer → deferred shading → image.
//!
//! [`rasterize`] scans a mesh into a [`GBuffer`] of antialiased fragments (module
//! `rasterize`: the algorithm); [`shade_gbuffer`] then textures and lights every visible
//! fragment once, compositing fragments by coverage over the background (module `gbuffer`).

mod cull;
mod gbuffer;
mod rasterize;

pub use gbuffer::{shade_gbuffer, triangle_jacobian, Fragment, GBuffer, ShadePoint, Shader};

use gbuffer::{edge_frame_inverse, jacobian_in_frame, world};
pub use rasterize::{rasterize, RasterOptions};

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use glam::{DMat3, DVec3, Vec3};
use rayon::prelude::*;
// std's `Instant::now` panics in the browser (wasm32-unknown-unknown); this is std's elsewhere.
use web_time::Instant;

use super::image::{linear_to_srgb, linear_to_srgb8, Image};
use super::request::{RenderError, RenderRequest, Stage};
use crate::camera::View;
use crate::math::Aabb;
use crate::mesh::{
    polygonize, ColorFn, Mesh, PolygonizeError, PolygonizeOptions, PolygonizeStats, VisibleFn,
};
use crate::model::Field;
use crate::scene::{RendererKind, Scene, TextureFilter};
use crate::shading::{per_key_fhc, Bump, SurfacePoint, TextureAt};
use crate::texture::Footprint;

/// A finished raster render and what it took: the image with the A-buffer it was shaded from
/// and the mesh that was rasterized.
#[derive(Debug, Clone)]
pub struct RasterOutput {
    /// The image (linear RGB, coverage alpha).
    pub image: Image,
    /// The A-buffer it was shaded from (for AOVs).
    pub gbuffer: GBuffer,
    /// The mesh that was rasterized.
    pub mesh: Mesh,
    /// Polygonizer statistics.
    pub mesh_stats: PolygonizeStats,
    /// Time spent polygonizing.
    pub mesh_time: Duration,
    /// Time spent rasterizing.
    pub raster_time: Duration,
    /// Time spent shading.
    pub shade_time: Duration,
}

/// Render `scene` with the rasterizer: polygonize (vertex colours when the surface asks for
/// them), rasterize into an A-buffer, then texture and light every fragment once.
pub fn render_raster(
    scene: &Scene,
    field: &Field,
    req: &RenderRequest,
    progress: &(dyn Fn(Stage) + Sync),
) -> Result<RasterOutput, RenderError> {
    render_raster_cancellable(scene, field, req, progress, &AtomicBool::new(false))
}

/// [`render_raster`], stopping with [`RenderError::Cancelled`] once `cancel` is set (read by
/// the polygonizer at every brick, and between stages).
pub(crate) fn render_raster_cancellable(
    scene: &Scene,
    field: &Field,
    req: &RenderRequest,
    progress: &(dyn Fn(Stage) + Sync),
    cancel: &AtomicBool,
) -> Result<RasterOutput, RenderError> {
    let req = RenderRequest { renderer: RendererKind::Raster, ..*req };
    req.validate()?;
    let opts = &req;
    let surface = &scene.surface;
    progress(Stage::Polygonize);
    let t0 = Instant::now();
    let vertex_color = |fhc: DVec3, _p: DVec3| -> [u8; 3] {
        let c = surface.textures.color(surface.color, fhc);
        c.to_array().map(linear_to_srgb8)
    };
    let camera = scene.camera_for(opts.width, opts.height);
    let view = camera.try_view(opts.width, opts.height).map_err(RenderError::Camera)?;
    let mut popts = PolygonizeOptions::DEFAULT
        .with_max_triangles(opts.max_triangles)
        .with_max_cells(opts.max_cells)
        // Drawing needs no component count (a union-find over every triangle).
        .with_count_components(false)
        .with_cancel(cancel);
    popts.cell = opts.cell.or_else(|| auto_cell(scene, field, &view));
    if surface.texture_at == TextureAt::Vertex {
        popts = popts.with_color(&vertex_color as &ColorFn);
    }
    let frustum = cull::Frustum::new(&view);
    let keeps = |b: &Aabb| frustum.keeps(b);
    // The polygonizer's clip box: the field's bounds grown by a cell.
    let clip = field.bounds().expanded(popts.cell.unwrap_or(0.0));
    let occluder = (req.visibility_culling && req.occlusion_culling)
        .then(|| cull::Occluder::new(&view, opts.samples, &clip))
        .flatten();
    if req.visibility_culling {
        popts = popts.with_visible(&keeps as &VisibleFn);
    }
    if let Some(o) = &occluder {
        popts = popts.with_occlusion(o);
    }
    // The near plane from the surface's bounds, not from the mesh: the same for a part of the
    // mesh as for the whole.
    let scale = cull::near_scale(&view, &clip);
    let (mesh, mesh_stats) = polygonize(field, &popts).map_err(|e| match e {
        PolygonizeError::Cancelled => RenderError::Cancelled,
        e => RenderError::Mesh(e),
    })?;
    let mesh_time = t0.elapsed();

    check(cancel)?;
    progress(Stage::Rasterize);
    let t1 = Instant::now();
    let gbuffer = rasterize::rasterize_at_scale(
        &mesh,
        &view,
        &RasterOptions { width: opts.width, height: opts.height, samples: opts.samples },
        scale,
    );
    let raster_time = t1.elapsed();

    check(cancel)?;
    progress(Stage::Shade);
    let t2 = Instant::now();
    let bumps = surface.bump != Bump::None;
    // Vertex colours are looked up at the vertices: nothing to filter per fragment.
    let side = (1..=8u32).find(|n| n * n >= opts.samples).unwrap_or(8);
    // A surface whose textures are all constant looks the same filtered or not: skip the work
    // (a third of a solid-coloured animation frame's time; the same bytes).
    let filtered = req.texture_filter == TextureFilter::Box
        && surface.texture_at == TextureAt::Pixel
        && !surface.ignores_fhc();
    // Filtering needs, per visible triangle, its `∂<f,h,c>/∂P` and the bulge of the true
    // `<f,h,c>` over the linear interpolant: computed once per triangle (in parallel), not per
    // fragment. Where the visible triangles are so small that their three edge midpoints cost
    // more than one Newton step per fragment, each fragment computes its own instead. The test
    // counts only what the A-buffer holds, so a mesh culled to what the camera sees takes the
    // same path, with the same bits, as the whole mesh.
    let triangles = if filtered {
        let mut visible = vec![false; mesh.triangles.len()];
        let mut fragments = 0usize;
        for f in gbuffer.fragments() {
            visible[f.triangle as usize] = true;
            fragments += 1;
        }
        let seen = visible.iter().filter(|&&v| v).count();
        // A mesh in a local frame (far from the world's origin) always takes the table:
        // its vertices' `f32` `<f,h,c>` are too coarse there (the default is the world
        // position), so the table holds the true ones, in `f64`.
        let far = mesh.has_origin();
        if 3 * seen <= fragments || far {
            FilterTable::new(&mesh, field, &view, &visible)
        } else {
            FilterTable::default()
        }
    } else {
        FilterTable::default()
    };
    // Where a texture the surface reads does not filter exactly (a `mix` weighted by a texture
    // over textures, stones without mortar), the fragment is also shaded at sub-positions
    // inside its footprint ([`supersampled`]).
    let supersample = filtered && !surface.filters_exactly();
    let shade = |sp: &ShadePoint<'_>| -> Vec3 {
        let f = sp.fragment;
        // World position (f64), and the mesh-relative one the triangle table works in.
        let (position, local, normal) = (sp.position(), f.position.as_dvec3(), f.normal.as_dvec3());
        let triangle = triangles.get(f.triangle as usize);
        let jacobian = match triangle {
            Some(t) => t.jacobian,
            None if bumps || filtered => sp.jacobian(),
            None => DMat3::ZERO,
        };
        // The footprint of the part of the pixel the fragment covers (the bounding box of its
        // sub-samples; its position is their centroid): the pixel's extent on the fragment's
        // tangent plane, through the triangle's `∂<f,h,c>/∂P`, scaled to that box.
        let axes = filtered.then(|| {
            let (dx, dy) = view.pixel_axes(position, normal);
            let (sx, sy) = mask_extent(f.mask, side);
            (dx * sx, dy * sy)
        });
        let footprint = axes.map(|(ax, ay)| Footprint::from_world(jacobian, ax, ay));
        // With filtering, `<f,h,c>` is the true one on the surface, not the linear interpolation
        // across the triangle (that shifts texture edges by a fraction of a pixel, as much as
        // the filter's own width): quadratic across the triangle through the true values above
        // its edges' midpoints (2.78 → 1.47 on tests/texture_filter.rs; one Newton step per
        // fragment gave 1.46 at twice to three times the cost).
        let fhc = match triangle {
            Some(t) => Some(t.fhc_at(f.fhc, local)),
            None if filtered => on_surface(field, &view, position),
            None => None,
        };
        let fhc = fhc.unwrap_or(f.fhc.as_dvec3());
        // The fragment shaded at `offset` (world, on its tangent plane) from its centre, over
        // its footprint scaled by `share`.
        let shade_at = |offset: DVec3, share: f64| -> Vec3 {
            // The centre as it always was, bit for bit (no `+ 0`: it turns −0 into +0).
            let (position, fhc) = if offset == DVec3::ZERO {
                (position, fhc)
            } else {
                let fhc = match triangle {
                    Some(t) => t.fhc_at(f.fhc + (jacobian * offset).as_vec3(), local + offset),
                    None => fhc + jacobian * offset,
                };
                (position + offset, fhc)
            };
            let p = SurfacePoint {
                position,
                normal,
                fhc,
                jacobian,
                to_eye: sp.to_eye,
                vertex_color: f.color.filter(|_| surface.texture_at == TextureAt::Vertex),
                footprint: footprint.map(|fp| if share == 1.0 { fp } else { fp.scaled(share) }),
            };
            surface.shade(
                &p,
                &scene.lighting,
                |visit| per_key_fhc(&scene.model.keys, field, p.position, visit),
                |_, _| false,
            )
        };
        let centre = shade_at(DVec3::ZERO, 1.0);
        match axes {
            Some(axes) if supersample => supersampled(centre, axes, &shade_at),
            _ => centre,
        }
    };
    let image = shade_gbuffer(&gbuffer, &mesh, &view, scene.background, &shade);
    let shade_time = t2.elapsed();
    Ok(RasterOutput { image, gbuffer, mesh, mesh_stats, mesh_time, raster_time, shade_time })
}

/// Adaptive supersampling of a fragment's shading where its textures do not filter exactly
/// (the rule in `docs/textures.md`, "Where filtering is not exact"): probes at the centres of
/// the four quadrants of the fragment's box, each filtered over its quadrant (half the
/// footprint's sides). If every probe is within half of [`SUPERSAMPLE_THRESHOLD`] of the
/// centre's filtered colour (the sum of `|Δ|` over sRGB R, G, B, as the ray tracer tests its
/// corner probes), the centre stands; otherwise the fragment is the mean of a 4 × 4 grid over
/// its box, each filtered over its cell. `axes` are the box's sides (world, on the tangent
/// plane); `shade_at(offset, share)` shades at `offset` from the centre over the footprint
/// scaled by `share` (of its sides).
fn supersampled(centre: Vec3, (ax, ay): (DVec3, DVec3), shade_at: &dyn Fn(DVec3, f64) -> Vec3) -> Vec3 {
    let encoded = |c: Vec3| c.to_array().map(linear_to_srgb);
    let me = encoded(centre);
    let agrees = |c: Vec3| {
        let e = encoded(c);
        (0..3).map(|k| (me[k] - e[k]).abs()).sum::<f32>() <= 0.5 * SUPERSAMPLE_THRESHOLD
    };
    let probes = [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)];
    if probes.iter().all(|&(i, j)| agrees(shade_at(0.25 * (i * ax + j * ay), 0.5))) {
        return centre;
    }
    let grid = SUPERSAMPLE_GRID;
    let mut sum = Vec3::ZERO;
    for j in 0..grid {
        for i in 0..grid {
            let at = |k: u32| (f64::from(k) + 0.5) / f64::from(grid) - 0.5;
            sum += shade_at(at(i) * ax + at(j) * ay, 1.0 / f64::from(grid));
        }
    }
    sum / (grid * grid) as f32
}

/// The threshold of [`supersampled`]'s probes: the ray tracer's default
/// [`aa_threshold`](RenderRequest::aa_threshold) (the rasterizer takes no `aa_threshold`).
const SUPERSAMPLE_THRESHOLD: f32 = super::request::DEFAULT_AA_THRESHOLD;

/// The side of [`supersampled`]'s grid where its probes disagree.
const SUPERSAMPLE_GRID: u32 = 4;

/// The cell size for rasterizing, from the pixel footprint at the surface's distance and the
/// curvature of the smallest key: a chord of length `c` across a sphere of radius `r` strays
/// `c²/8r` from it, and marching-cubes triangle edges span up to about 1.7 cells, so cells of
/// `√(8·r·0.1)/1.7` pixels keep silhouettes within 0.1 pixel of the true surface (`r` is the
/// smallest key's own sphere, `R·min(axes)/2`, in pixels). The cell is
/// kept between 1 and 6 pixels (6 keeps the linear interpolation of `<f,h,c>` across a triangle
/// invisible) and between 1/32 of the polygonizer's default and that default.
#[must_use]
pub fn auto_cell(scene: &Scene, field: &Field, view: &View) -> Option<f64> {
    let base = PolygonizeOptions::default_cell(field)?;
    let b = scene.model.surface_bounds();
    let distance = if view.ortho { 1.0 } else { (b.center() - view.eye).dot(view.forward).max(1e-9 * base) };
    let pixel = 2.0 * view.half_h * distance / view.height;
    // The polygonizer's default is R·min(axes)/8; the key's own sphere has radius R·min(axes)/2.
    let radius_px = 4.0 * base / pixel;
    let cell_px = ((8.0 * radius_px * 0.1).sqrt() / 1.7).clamp(1.0, 6.0);
    Some((cell_px * pixel).clamp(base / 32.0, base))
}

/// What filtering needs of one triangle of the mesh, computed once for all its fragments.
/// Positions are relative to the mesh's origin ([`Mesh::origin`]), as the fragments' are.
#[derive(Debug, Clone, Copy, Default)]
struct TriangleFilter {
    /// `∂<f,h,c>/∂P` of the linear interpolation (tangential).
    jacobian: DMat3,
    /// The first vertex.
    origin: DVec3,
    /// Barycentric coordinates `λ₁ = to_bary[0]·(p − origin)`, `λ₂ = to_bary[1]·(p − origin)`.
    to_bary: [DVec3; 2],
    /// The true `<f,h,c>` above the midpoint of the edge opposite vertex `i` (on the surface,
    /// along the eye ray), less the mean of the edge's two vertices' (zero where undefined).
    bulge: [DVec3; 3],
    /// For a mesh in a local frame: the first vertex's true `<f,h,c>` in `f64`, from which the
    /// linear part is `fhc0 + jacobian·(p − origin)` (the fragment's `f32` one is too coarse).
    fhc0: Option<DVec3>,
}

/// The [`TriangleFilter`]s of the visible triangles only (a mesh's hidden triangles, often
/// half of them, cost no table and no memory), and their edges' midpoints computed once per
/// edge, not once per triangle beside it.
#[derive(Debug, Default)]
struct FilterTable {
    /// Per mesh triangle, its entry in `filters` (`u32::MAX` for a hidden one).
    slot: Vec<u32>,
    /// The visible triangles' tables.
    filters: Vec<TriangleFilter>,
}

impl FilterTable {
    /// The table of the `visible` triangles of `mesh`.
    fn new(mesh: &Mesh, field: &Field, view: &View, visible: &[bool]) -> FilterTable {
        let fhc = mesh.has_origin().then(|| true_vertex_fhc(mesh, field, visible));
        let fhc = fhc.as_deref();
        let mut slot = vec![u32::MAX; mesh.triangles.len()];
        let mut ids = Vec::new();
        for (t, _) in visible.iter().enumerate().filter(|(_, &v)| v) {
            slot[t] = ids.len() as u32;
            ids.push(t);
        }
        let mut filters: Vec<TriangleFilter> =
            ids.par_iter().map(|&t| TriangleFilter::linear(mesh, t, fhc)).collect();
        // The edges (opposite vertex 0, 1, 2) of every curved triangle, each edge once (the
        // midpoint and the vertices' mean do not depend on the edge's direction, so both
        // triangles beside it get the same bits): bucketed by their lower vertex.
        let curved = |s: usize| filters[s].jacobian != DMat3::ZERO;
        let ends = |t: usize| {
            let [a, b, c] = mesh.triangles[t];
            [(b, c), (c, a), (a, b)]
        };
        let mut start = vec![0u32; mesh.positions.len() + 1];
        for (_, &t) in ids.iter().enumerate().filter(|&(s, _)| curved(s)) {
            for (a, b) in ends(t) {
                start[a.min(b) as usize + 1] += 1;
            }
        }
        for i in 1..start.len() {
            start[i] += start[i - 1];
        }
        let mut fill = start.clone();
        let mut bucket = vec![(0u32, 0u32); start[start.len() - 1] as usize];
        let mut edges: Vec<(u32, u32)> = Vec::new();
        let mut edge_of = vec![[0u32; 3]; ids.len()];
        for (s, &t) in ids.iter().enumerate().filter(|&(s, _)| curved(s)) {
            for (e, (a, b)) in ends(t).into_iter().enumerate() {
                let (lo, hi) = (a.min(b) as usize, a.max(b));
                let found = bucket[start[lo] as usize..fill[lo] as usize].iter().find(|x| x.0 == hi);
                edge_of[s][e] = match found {
                    Some(&(_, id)) => id,
                    None => {
                        let id = edges.len() as u32;
                        edges.push((a, b));
                        bucket[fill[lo] as usize] = (hi, id);
                        fill[lo] += 1;
                        id
                    }
                };
            }
        }
        let position = |i: u32| DVec3::from_array(mesh.positions[i as usize].map(f64::from));
        let vertex_fhc = |i: u32| match fhc {
            Some(fhc) => fhc[i as usize],
            None => DVec3::from_array(mesh.fhc[i as usize].map(f64::from)),
        };
        let mids: Vec<Option<DVec3>> = edges
            .par_iter()
            .map(|&(a, b)| on_surface(field, view, world(mesh, 0.5 * (position(a) + position(b)))))
            .collect();
        filters.par_iter_mut().zip(&edge_of).zip(&ids).for_each(|((f, edge), &t)| {
            if f.jacobian == DMat3::ZERO {
                return;
            }
            for (e, (a, b)) in ends(t).into_iter().enumerate() {
                let mid = 0.5 * (vertex_fhc(a) + vertex_fhc(b));
                f.bulge[e] = mids[edge[e] as usize].map_or(DVec3::ZERO, |t| t - mid);
            }
        });
        FilterTable { slot, filters }
    }

    /// The table of mesh triangle `t`: `None` without a table (and for a hidden triangle).
    fn get(&self, t: usize) -> Option<&TriangleFilter> {
        self.slot.get(t).and_then(|&s| self.filters.get(s as usize))
    }
}

impl TriangleFilter {
    /// The table for triangle `t` less its edges' bulges (zero; [`FilterTable::new`] fills
    /// them in where the Jacobian is not zero); `fhc` holds the vertices' true `<f,h,c>` (in
    /// `f64`) for a mesh in a local frame, `None` to take the mesh's own.
    fn linear(mesh: &Mesh, t: usize, fhc: Option<&[DVec3]>) -> TriangleFilter {
        let v = mesh.triangles[t].map(|i| i as usize);
        let p = v.map(|i| DVec3::from_array(mesh.positions[i].map(f64::from)));
        let c = match fhc {
            Some(fhc) => v.map(|i| fhc[i]),
            None => v.map(|i| DVec3::from_array(mesh.fhc[i].map(f64::from))),
        };
        let fhc0 = fhc.map(|_| c[0]);
        let Some(inv) = edge_frame_inverse(p) else {
            return TriangleFilter { fhc0, ..TriangleFilter::default() };
        };
        let jacobian = jacobian_in_frame(inv, c);
        if jacobian == DMat3::ZERO {
            return TriangleFilter { jacobian, origin: p[0], fhc0, ..TriangleFilter::default() };
        }
        let inv = inv.transpose();
        TriangleFilter {
            jacobian,
            origin: p[0],
            to_bary: [inv.x_axis, inv.y_axis],
            bulge: [DVec3::ZERO; 3],
            fhc0,
        }
    }

    /// `<f,h,c>` at `p` (relative to the mesh's origin) on the triangle, for a fragment there
    /// whose linearly interpolated one is `linear`: quadratic through the true values.
    fn fhc_at(&self, linear: Vec3, p: DVec3) -> DVec3 {
        match self.fhc0 {
            None => linear.as_dvec3() + self.bulge_at(p),
            Some(c0) => c0 + self.jacobian * (p - self.origin) + self.bulge_at(p),
        }
    }

    /// The quadratic (six-node) interpolant's excess over the linear one at `p` on the
    /// triangle: `Σ 4·λᵢ·λⱼ·bulge` over the edges. The same along an edge from both of its
    /// triangles, so the corrected `<f,h,c>` stays continuous across edges.
    fn bulge_at(&self, p: DVec3) -> DVec3 {
        let d = p - self.origin;
        let (l1, l2) = (self.to_bary[0].dot(d), self.to_bary[1].dot(d));
        let l0 = 1.0 - l1 - l2;
        4.0 * (l1 * l2 * self.bulge[0] + l2 * l0 * self.bulge[1] + l0 * l1 * self.bulge[2])
    }
}

/// The true `<f,h,c>` (in `f64`) at the vertices of the `visible` triangles of a mesh in a
/// local frame (the mesh's own, rounded to `f32`, elsewhere and where it is undefined).
fn true_vertex_fhc(mesh: &Mesh, field: &Field, visible: &[bool]) -> Vec<DVec3> {
    let mut wanted = vec![false; mesh.positions.len()];
    for (t, _) in visible.iter().enumerate().filter(|(_, &v)| v) {
        for i in mesh.triangles[t] {
            wanted[i as usize] = true;
        }
    }
    wanted
        .par_iter()
        .enumerate()
        .map(|(i, &w)| {
            let own = DVec3::from_array(mesh.fhc[i].map(f64::from));
            if w {
                field.fhc(mesh.world_position(i)).unwrap_or(own)
            } else {
                own
            }
        })
        .collect()
}

/// `<f,h,c>` where the eye ray through `p` meets the iso-surface, after one Newton step from
/// `p` (`p`'s own where the step is not trustworthy: grazing, or not defined).
///
/// A non-finite `<f,h,c>` counts as undefined here (issue 18): the mesh's vertices are checked
/// finite, but an expression can be NaN or ∞ in a sliver between them (`sqrt(y*y - 1e-6)`),
/// and an edge midpoint or a fragment's Newton step may land there. The fragment then keeps
/// the linear interpolation of its vertices, so no NaN reaches a pixel.
fn on_surface(field: &Field, view: &View, p: DVec3) -> Option<DVec3> {
    let finite = |c: Option<DVec3>| c.filter(|c| c.is_finite());
    let to_eye = if view.ortho { -view.forward } else { (view.eye - p).normalize_or_zero() };
    let s = field.sample(p);
    let slope = s.gradient.dot(to_eye);
    if slope.abs() < 0.2 * s.gradient.length() {
        return finite(s.fhc);
    }
    let t = (field.magic() - s.value) / slope;
    finite(field.fhc(p + to_eye * t)).or(finite(s.fhc))
}

/// The bounding box of the sub-samples set in `mask` (an `n × n` grid, bit `i + n·j`), as
/// fractions `(width, height)` of the pixel.
fn mask_extent(mask: u64, n: u32) -> (f64, f64) {
    // No mask, one sample, or every sample (most fragments): the whole pixel.
    if mask == 0 || n <= 1 || (n < 8 && mask == (1u64 << (n * n)) - 1) || (n == 8 && mask == u64::MAX) {
        return (1.0, 1.0);
    }
    let (mut cols, mut rows) = (0u32, 0u32);
    for j in 0..n {
        let row = (mask >> (n * j)) & ((1u64 << n) - 1);
        if row != 0 {
            rows |= 1 << j;
            cols |= row as u32;
        }
    }
    let span = |bits: u32| f64::from(32 - bits.leading_zeros() - bits.trailing_zeros());
    (span(cols) / f64::from(n), span(rows) / f64::from(n))
}

/// [`RenderError::Cancelled`] once `cancel` is set.
fn check(cancel: &AtomicBool) -> Result<(), RenderError> {
    if cancel.load(Ordering::Relaxed) {
        Err(RenderError::Cancelled)
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Projection};
    use crate::model::{Key, Model, DEFAULT_MAGIC};
    use crate::texspace::FhcMap;

    /// The issue-18 guard: an `<f,h,c>` expression that is NaN on a sliver (`y = 0` here) must
    /// not reach the filter table through a midpoint or a fragment's Newton step.
    #[test]
    fn on_surface_treats_a_non_finite_fhc_as_undefined() {
        let mut key = Key::new(DVec3::ZERO, 1.0);
        key.fhc = FhcMap::parse(["sqrt(y*y - 1e-6)", "y", "z"], &[]).unwrap();
        let field =
            Model { keys: vec![key], magic: DEFAULT_MAGIC, texture_space: Default::default() }.field();
        // The eye on the x axis, so the Newton step along the eye ray stays at y = 0.
        let view = Camera {
            position: DVec3::new(5.0, 0.0, 0.0),
            look_at: DVec3::ZERO,
            up: DVec3::Y,
            projection: Projection::Perspective { fov_y: 40.0 },
        }
        .view(64, 48);
        // Find the surface along +x by bisection.
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if field.sample(DVec3::new(mid, 0.0, 0.0)).value > field.magic() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let p = DVec3::new(0.5 * (lo + hi), 0.0, 0.0);
        assert!(field.sample(p).fhc.is_some_and(|c| c.x.is_nan()), "the test needs a NaN at p");
        assert_eq!(on_surface(&field, &view, p), None);
        // Off the sliver the true value comes back, finite.
        let q = DVec3::new(0.5 * (lo + hi), 0.3, 0.0);
        let c = on_surface(&field, &view, q).expect("defined off the sliver");
        assert!(c.is_finite(), "{c}");
    }
}
