//! What to render, beyond the scene: [`RenderRequest`] (resolved: size, samples, renderer and
//! each renderer's settings), how a front end's options combine with a scene's `[render]`
//! table ([`RenderRequest::resolve`]), and why a render fails ([`RenderError`]).

use crate::mesh::{PolygonizeError, PolygonizeOptions};
use crate::model::ModelError;
use crate::scene::{image_size_ok, RendererKind, Scene, TextureFilter, MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE};

/// The ray tracer's default adaptive antialiasing threshold ([`RenderRequest::aa_threshold`]).
pub const DEFAULT_AA_THRESHOLD: f32 = 0.1;

/// A render, fully resolved: every field has its value (the defaults are documented on each).
///
/// Build one with [`RenderRequest::for_scene`] (the scene's own `[render]` settings) or
/// [`RenderRequest::resolve`] (a front end's options over them), then adjust it with the
/// `with_*` methods. [`RenderRequest::validate`] says whether it can be rendered;
/// [`render`](crate::render()) checks it again.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct RenderRequest {
    /// Image width, pixels. Default 640.
    pub width: u32,
    /// Image height, pixels. Default 480.
    pub height: u32,
    /// Sub-samples per pixel, one of [`RendererKind::supported_samples`]. Default 16.
    pub samples: u32,
    /// Which renderer. Default [`RendererKind::Raster`].
    pub renderer: RendererKind,
    /// Rasterizer: the polygonizer's cell size; `None` (default): from the pixel footprint at
    /// the surface and the smallest key's curvature (silhouettes within 0.1 pixel).
    pub cell: Option<f64>,
    /// Rasterizer: the polygonizer's triangle cap. Default 20 000 000.
    pub max_triangles: u64,
    /// Rasterizer: the polygonizer's cap on sampled lattice cells. Default 50 000 000.
    pub max_cells: u64,
    /// Rasterizer: mesh only the bricks of the surface that can reach the image (the view
    /// frustum, with a margin), instead of the whole surface. The image, the A-buffer and its
    /// planes are bitwise the same either way (hidden geometry cannot change a pixel); the
    /// mesh handed back ([`RasterOutput::mesh`](crate::RasterOutput::mesh)) and the triangle
    /// counts hold only what was meshed. Default true; false meshes everything (the reference
    /// the tests compare against).
    pub visibility_culling: bool,
    /// Rasterizer, with [`visibility_culling`](Self::visibility_culling): also skip bricks
    /// wholly behind solid parts of the surface already meshed (bricks taken nearest first;
    /// only with a perspective eye outside the surface's bounding box). Exact too, but not yet
    /// faster on the benchmark scenes (BENCHMARKS.md, "Animation"), so default false.
    pub occlusion_culling: bool,
    /// Ray tracer: hard shadows from every light. Default false.
    pub shadows: bool,
    /// Ray tracer: the adaptive antialiasing threshold (the sum of `|Δ|` over sRGB R, G, B
    /// and alpha between a pixel's centre sample and a 4-neighbour's; 0 supersamples every
    /// pixel). Default [`DEFAULT_AA_THRESHOLD`].
    pub aa_threshold: f32,
    /// Both renderers: how textures are filtered. Default [`TextureFilter::Box`].
    pub texture_filter: TextureFilter,
    /// Also return the A-buffer's planes ([`AovPlanes`](crate::AovPlanes)). Default false.
    pub aov: bool,
}

impl Default for RenderRequest {
    fn default() -> Self {
        let mesh = PolygonizeOptions::default();
        RenderRequest {
            width: 640,
            height: 480,
            samples: 16,
            renderer: RendererKind::Raster,
            cell: None,
            max_triangles: mesh.max_triangles,
            max_cells: mesh.max_cells,
            visibility_culling: true,
            occlusion_culling: false,
            shadows: false,
            aa_threshold: DEFAULT_AA_THRESHOLD,
            texture_filter: TextureFilter::Box,
            aov: false,
        }
    }
}

/// A front end's options over a scene's `[render]` settings (command-line flags, keyword
/// arguments): `None` keeps the scene's value. See [`RenderRequest::resolve`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[non_exhaustive]
pub struct RenderOverrides {
    /// Image size, pixels.
    pub size: Option<(u32, u32)>,
    /// Sub-samples per pixel.
    pub samples: Option<u32>,
    /// Which renderer.
    pub renderer: Option<RendererKind>,
    /// The rasterizer's cell size.
    pub cell: Option<f64>,
    /// The polygonizer's triangle cap.
    pub max_triangles: Option<u64>,
    /// The polygonizer's lattice-cell cap.
    pub max_cells: Option<u64>,
    /// Visibility culling (rasterizer; [`RenderRequest::visibility_culling`]).
    pub visibility_culling: Option<bool>,
    /// Occlusion culling (rasterizer; [`RenderRequest::occlusion_culling`]).
    pub occlusion_culling: Option<bool>,
    /// Hard shadows (ray tracer).
    pub shadows: Option<bool>,
    /// The ray tracer's antialiasing threshold.
    pub aa_threshold: Option<f32>,
    /// Texture filtering.
    pub texture_filter: Option<TextureFilter>,
    /// Return the AOV planes.
    pub aov: bool,
}

impl RenderOverrides {
    /// No overrides: the scene's settings.
    pub const NONE: RenderOverrides = RenderOverrides {
        size: None,
        samples: None,
        renderer: None,
        cell: None,
        max_triangles: None,
        max_cells: None,
        visibility_culling: None,
        occlusion_culling: None,
        shadows: None,
        aa_threshold: None,
        texture_filter: None,
        aov: false,
    };
}

/// A setting that belongs to one renderer (for [`RenderError::RaytraceOnly`] and
/// [`RenderError::RasterOnly`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RenderSetting {
    /// `shadows`.
    Shadows,
    /// `aa_threshold`.
    AaThreshold,
    /// `cell`.
    Cell,
}

impl RenderSetting {
    /// The setting's name in scene files and keyword arguments.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            RenderSetting::Shadows => "shadows",
            RenderSetting::AaThreshold => "aa_threshold",
            RenderSetting::Cell => "cell",
        }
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
    /// Unsupported sample count for the rasterizer.
    #[error("{0} samples per pixel is not supported by the rasterizer: use {list}", list = RendererKind::Raster.describe_samples())]
    Samples(u32),
    /// Unsupported sample count for the ray tracer.
    #[error(
        "{0} samples per pixel is not supported by the ray tracer: use a square, {list}",
        list = RendererKind::Raytrace.describe_samples()
    )]
    TraceSamples(u32),
    /// Adaptive antialiasing threshold out of range.
    #[error("the antialiasing threshold must be a finite number >= 0, got {0}")]
    AaThreshold(f32),
    /// A ray-tracer setting asked of the rasterizer.
    #[error("`{name}` needs the ray tracer (renderer raytrace)", name = .0.name())]
    RaytraceOnly(RenderSetting),
    /// A rasterizer setting asked of the ray tracer.
    #[error("`{name}` sets the rasterizer's mesh; the ray tracer uses none", name = .0.name())]
    RasterOnly(RenderSetting),
    /// The camera (the scene's, or the one framing the scene) cannot form an image: its
    /// position equals its `look_at`, `up` is along the view, or a value is out of range.
    #[error("the camera cannot form an image: {0}")]
    Camera(String),
    /// The model cannot be compiled (a value out of range).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A texture coordinate is not finite at a surface point (both renderers; the rasterizer
    /// finds it at a mesh vertex).
    #[error(transparent)]
    NonFiniteFhc(Box<crate::model::NonFiniteFhc>),
    /// The polygonizer refused (e.g. the cell size would exceed a cap).
    #[error(transparent)]
    Mesh(#[from] PolygonizeError),
    /// The caller's cancel flag was set ([`render_cancellable`](crate::render_cancellable)).
    #[error("cancelled")]
    Cancelled,
}

impl RenderRequest {
    /// The scene's own `[render]` settings (the ray tracer's default threshold where the scene
    /// gives none).
    #[must_use]
    pub fn for_scene(scene: &Scene) -> RenderRequest {
        let r = &scene.render;
        RenderRequest {
            width: r.width,
            height: r.height,
            samples: r.samples,
            renderer: r.renderer,
            cell: r.cell,
            shadows: r.shadows,
            aa_threshold: r.aa_threshold.unwrap_or(DEFAULT_AA_THRESHOLD),
            texture_filter: r.texture_filter,
            ..RenderRequest::default()
        }
    }

    /// A front end's options over the scene's settings, checked ([`RenderRequest::validate`]).
    ///
    /// The rules every front end shares: a value given in `overrides` wins; ray-tracer settings
    /// (`shadows = true`, `aa_threshold`) asked of the rasterizer, and a `cell` asked of the ray
    /// tracer, are errors; the scene's own ray-tracer settings apply only when the scene itself
    /// chose the ray tracer (so `renderer = raster` over a ray-traced scene drops its shadows).
    pub fn resolve(scene: &Scene, overrides: &RenderOverrides) -> Result<RenderRequest, RenderError> {
        let o = overrides;
        let renderer = o.renderer.unwrap_or(scene.render.renderer);
        let raytrace = renderer == RendererKind::Raytrace;
        if !raytrace {
            if o.shadows == Some(true) {
                return Err(RenderError::RaytraceOnly(RenderSetting::Shadows));
            }
            if o.aa_threshold.is_some() {
                return Err(RenderError::RaytraceOnly(RenderSetting::AaThreshold));
            }
        } else if o.cell.is_some() {
            return Err(RenderError::RasterOnly(RenderSetting::Cell));
        }
        let scene_trace = scene.render.renderer == RendererKind::Raytrace;
        let mut r = RenderRequest::for_scene(scene);
        if let Some((w, h)) = o.size {
            (r.width, r.height) = (w, h);
        }
        r.samples = o.samples.unwrap_or(r.samples);
        r.renderer = renderer;
        r.cell = o.cell.or(r.cell);
        r.max_triangles = o.max_triangles.unwrap_or(r.max_triangles);
        r.max_cells = o.max_cells.unwrap_or(r.max_cells);
        r.visibility_culling = o.visibility_culling.unwrap_or(r.visibility_culling);
        r.occlusion_culling = o.occlusion_culling.unwrap_or(r.occlusion_culling);
        r.shadows = raytrace && o.shadows.unwrap_or(scene_trace && scene.render.shadows);
        r.aa_threshold = o
            .aa_threshold
            .or(scene.render.aa_threshold.filter(|_| scene_trace))
            .unwrap_or(DEFAULT_AA_THRESHOLD);
        r.texture_filter = o.texture_filter.unwrap_or(r.texture_filter);
        r.aov = o.aov;
        r.validate()?;
        Ok(r)
    }

    /// Check the size, the sample count against the renderer, and the ray tracer's threshold.
    pub fn validate(&self) -> Result<(), RenderError> {
        if !image_size_ok(self.width, self.height) {
            return Err(RenderError::Size { width: self.width, height: self.height });
        }
        if !self.renderer.supports_samples(self.samples) {
            return Err(match self.renderer {
                RendererKind::Raster => RenderError::Samples(self.samples),
                RendererKind::Raytrace => RenderError::TraceSamples(self.samples),
            });
        }
        if self.renderer == RendererKind::Raytrace
            && !(self.aa_threshold >= 0.0 && self.aa_threshold.is_finite())
        {
            return Err(RenderError::AaThreshold(self.aa_threshold));
        }
        Ok(())
    }

    /// With this image size.
    #[must_use]
    pub fn with_size(mut self, width: u32, height: u32) -> RenderRequest {
        (self.width, self.height) = (width, height);
        self
    }

    /// With this many sub-samples per pixel.
    #[must_use]
    pub fn with_samples(mut self, samples: u32) -> RenderRequest {
        self.samples = samples;
        self
    }

    /// With this renderer.
    #[must_use]
    pub fn with_renderer(mut self, renderer: RendererKind) -> RenderRequest {
        self.renderer = renderer;
        self
    }

    /// With this polygonizer cell (rasterizer; `None`: automatic).
    #[must_use]
    pub fn with_cell(mut self, cell: Option<f64>) -> RenderRequest {
        self.cell = cell;
        self
    }

    /// With this triangle cap (rasterizer).
    #[must_use]
    pub fn with_max_triangles(mut self, max_triangles: u64) -> RenderRequest {
        self.max_triangles = max_triangles;
        self
    }

    /// With this lattice-cell cap (rasterizer).
    #[must_use]
    pub fn with_max_cells(mut self, max_cells: u64) -> RenderRequest {
        self.max_cells = max_cells;
        self
    }

    /// With or without visibility culling (rasterizer; see
    /// [`visibility_culling`](Self::visibility_culling)).
    #[must_use]
    pub fn with_visibility_culling(mut self, visibility_culling: bool) -> RenderRequest {
        self.visibility_culling = visibility_culling;
        self
    }

    /// With or without occlusion culling (rasterizer; see
    /// [`occlusion_culling`](Self::occlusion_culling)).
    #[must_use]
    pub fn with_occlusion_culling(mut self, occlusion_culling: bool) -> RenderRequest {
        self.occlusion_culling = occlusion_culling;
        self
    }

    /// With or without hard shadows (ray tracer).
    #[must_use]
    pub fn with_shadows(mut self, shadows: bool) -> RenderRequest {
        self.shadows = shadows;
        self
    }

    /// With this adaptive antialiasing threshold (ray tracer).
    #[must_use]
    pub fn with_aa_threshold(mut self, aa_threshold: f32) -> RenderRequest {
        self.aa_threshold = aa_threshold;
        self
    }

    /// With another texture filter.
    #[must_use]
    pub fn with_texture_filter(mut self, texture_filter: TextureFilter) -> RenderRequest {
        self.texture_filter = texture_filter;
        self
    }

    /// With or without the AOV planes.
    #[must_use]
    pub fn with_aov(mut self, aov: bool) -> RenderRequest {
        self.aov = aov;
        self
    }
}

/// The stages of a render, reported to a progress callback as they start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Building the mesh (rasterizer).
    Polygonize,
    /// Scanning triangles into the A-buffer (rasterizer).
    Rasterize,
    /// Texturing and lighting fragments (rasterizer).
    Shade,
    /// Ray tracing and shading (the ray tracer's one stage).
    Trace,
}

impl Stage {
    /// What the stage does, as a progress line says it (`polygonizing`).
    #[must_use]
    pub fn describe(self) -> &'static str {
        match self {
            Stage::Polygonize => "polygonizing",
            Stage::Rasterize => "rasterizing",
            Stage::Shade => "shading",
            Stage::Trace => "ray tracing",
        }
    }
}
