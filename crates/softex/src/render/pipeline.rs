//! The whole still-image pipeline: scene → mesh → A-buffer → deferred shading → image.

use std::time::{Duration, Instant};

use glam::{DMat3, DVec3, Vec3};

use super::surface::{Bump, SurfacePoint, TextureAt};
use super::{rasterize, shade_gbuffer, GBuffer, Image, RasterOptions, ShadePoint, SUPPORTED_SAMPLES};
use crate::mesh::{polygonize, Mesh, PolygonizeError, PolygonizeOptions, PolygonizeStats};
use crate::model::Field;
use crate::scene::{Scene, MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE};

/// What to render, beyond the scene: size, samples, mesh resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Sub-samples per pixel (rasterizer: 1, 4, 16 or 64).
    pub samples: u32,
    /// Polygonizer cell size (`None`: [`PolygonizeOptions::default_cell`]).
    pub cell: Option<f64>,
    /// Polygonizer triangle cap.
    pub max_triangles: u64,
    /// Polygonizer cap on sampled lattice cells.
    pub max_cells: u64,
}

impl RenderOptions {
    /// The scene's own settings.
    #[must_use]
    pub fn from_scene(scene: &Scene) -> RenderOptions {
        RenderOptions {
            width: scene.render.width,
            height: scene.render.height,
            samples: scene.render.samples,
            cell: scene.render.cell,
            max_triangles: PolygonizeOptions::default().max_triangles,
            max_cells: PolygonizeOptions::default().max_cells,
        }
    }

    /// Check sizes and sample counts.
    pub fn validate(&self) -> Result<(), RenderError> {
        if !crate::scene::image_size_ok(self.width, self.height) {
            return Err(RenderError::Size { width: self.width, height: self.height });
        }
        if !SUPPORTED_SAMPLES.contains(&self.samples) {
            return Err(RenderError::Samples(self.samples));
        }
        Ok(())
    }
}

/// Why a render failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// Image size out of range.
    #[error(
        "image size {width}×{height} is out of range: each side must be 1 to {MAX_IMAGE_SIDE} pixels, \
         and at most {MAX_IMAGE_PIXELS} pixels in all (8K UHD, 7680×4320, fits)"
    )]
    Size {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
    },
    /// Unsupported sample count.
    #[error("{0} samples per pixel is not supported by the rasterizer: use 1, 4, 16 or 64")]
    Samples(u32),
    /// The polygonizer refused (e.g. the cell size would exceed a cap).
    #[error(transparent)]
    Mesh(#[from] PolygonizeError),
    /// Unsupported sample count for the ray tracer.
    #[error(
        "{0} samples per pixel is not supported by the ray tracer: use a square, n×n for n = 1 to 8 (1, 4, 9, 16, 25, 36, 49 or 64)"
    )]
    TraceSamples(u32),
    /// Adaptive antialiasing threshold out of range.
    #[error("the antialiasing threshold must be a finite number >= 0, got {0}")]
    AaThreshold(f32),
}

/// A finished render and what it took.
#[derive(Debug, Clone)]
pub struct Rendered {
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

/// The pipeline's stages, reported to a progress callback as they start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Building the mesh.
    Polygonize,
    /// Scanning triangles into the A-buffer.
    Rasterize,
    /// Texturing and lighting fragments.
    Shade,
    /// Ray tracing and shading (the ray tracer's one stage).
    Trace,
}

/// Render `scene` with the rasterizer: polygonize (vertex colours when the surface asks for
/// them), rasterize into an A-buffer, then texture and light every fragment once.
pub fn render_raster(
    scene: &Scene,
    field: &Field,
    opts: &RenderOptions,
    progress: &(dyn Fn(Stage) + Sync),
) -> Result<Rendered, RenderError> {
    opts.validate()?;
    let surface = &scene.surface;
    progress(Stage::Polygonize);
    let t0 = Instant::now();
    let vertex_color = |fhc: DVec3, _p: DVec3| -> [u8; 3] {
        let c = surface.textures.color(surface.color, fhc);
        c.to_array().map(super::image::linear_to_srgb8)
    };
    let camera = scene.camera_for(opts.width, opts.height);
    let view = camera.view(opts.width, opts.height);
    let popts = PolygonizeOptions {
        cell: opts.cell.or_else(|| auto_cell(scene, field, &view)),
        max_triangles: opts.max_triangles,
        max_cells: opts.max_cells,
        color: (surface.texture_at == TextureAt::Vertex).then_some(&vertex_color as &crate::mesh::ColorFn),
        // Drawing needs no component count (a union-find over every triangle).
        count_components: false,
        ..PolygonizeOptions::default()
    };
    let (mesh, mesh_stats) = polygonize(field, &popts)?;
    let mesh_time = t0.elapsed();

    progress(Stage::Rasterize);
    let t1 = Instant::now();
    let gbuffer = rasterize(
        &mesh,
        &view,
        &RasterOptions { width: opts.width, height: opts.height, samples: opts.samples },
    );
    let raster_time = t1.elapsed();

    progress(Stage::Shade);
    let t2 = Instant::now();
    let bumps = surface.bump != Bump::None;
    let shade = |sp: &ShadePoint<'_>| -> Vec3 {
        let f = sp.fragment;
        let p = SurfacePoint {
            position: f.position.as_dvec3(),
            normal: f.normal.as_dvec3(),
            fhc: f.fhc.as_dvec3(),
            jacobian: if bumps { sp.jacobian() } else { DMat3::ZERO },
            to_eye: sp.to_eye,
            vertex_color: f.color.filter(|_| surface.texture_at == TextureAt::Vertex),
        };
        surface.shade(&p, &scene.lighting, |visit| per_key_fhc(scene, field, p.position, visit), |_, _| false)
    };
    let image = shade_gbuffer(&gbuffer, &mesh, &view, scene.background, &shade);
    let shade_time = t2.elapsed();
    Ok(Rendered { image, gbuffer, mesh, mesh_stats, mesh_time, raster_time, shade_time })
}

/// The cell size for rasterizing, from the pixel footprint at the surface's distance and the
/// curvature of the smallest key: a chord of length `c` across a sphere of radius `r` strays
/// `c²/8r` from it, and marching-cubes triangle edges span up to about 1.7 cells, so cells of
/// `√(8·r·0.1)/1.7` pixels keep silhouettes within 0.1 pixel of the true surface (`r` is the
/// smallest key's own sphere, `R·min(axes)/2`, in pixels). The cell is
/// kept between 1 and 6 pixels (6 keeps the linear interpolation of `<f,h,c>` across a triangle
/// invisible) and between 1/32 of the polygonizer's default and that default.
#[must_use]
pub fn auto_cell(scene: &Scene, field: &Field, view: &super::View) -> Option<f64> {
    let base = PolygonizeOptions::default_cell(field)?;
    let b = scene.model.surface_bounds();
    let distance = if view.ortho { 1.0 } else { (b.center() - view.eye).dot(view.forward).max(1e-9) };
    let pixel = 2.0 * view.half_h * distance / view.height;
    // The polygonizer's default is R·min(axes)/8; the key's own sphere has radius R·min(axes)/2.
    let radius_px = 4.0 * base / pixel;
    let cell_px = ((8.0 * radius_px * 0.1).sqrt() / 1.7).clamp(1.0, 6.0);
    Some((cell_px * pixel).clamp(base / 32.0, base))
}

/// Visit `(key, Q⁺, key's own <f,h,c>)` for the keys contributing positively at `p`, through
/// the field's index (the `colours` blend mode).
pub fn per_key_fhc(scene: &Scene, field: &Field, p: DVec3, visit: &mut dyn FnMut(usize, f64, DVec3)) {
    for &i in field.index().candidates(p) {
        let key = &scene.model.keys[i as usize];
        let q = key.contribution(p);
        if q > 0.0 {
            visit(i as usize, q, key.fhc.eval(key.texture_from_world(p)));
        }
    }
}

/// Render `scene` with the ray tracer ([`super::raytrace`]): rays against the exact
/// iso-surface, shaded at each hit by the same [`super::surface::Surface::shade`] as the
/// rasterizer, no mesh.
pub fn render_raytrace(
    scene: &Scene,
    field: &Field,
    opts: &super::raytrace::TraceOptions,
    progress: &(dyn Fn(Stage) + Sync),
) -> Result<super::raytrace::RayTraced, RenderError> {
    opts.validate()?;
    progress(Stage::Trace);
    Ok(super::raytrace::trace_image(scene, field, opts))
}
