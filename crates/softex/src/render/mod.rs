//! Layer 6: rendering a [`Scene`] — the one entry point [`render()`], its [`RenderRequest`],
//! and the two renderers behind it.
//!
//! - `raster/`: the paper's pipeline — polygonize, rasterize into an A-buffer, then texture
//!   and light every visible fragment once (deferred shading).
//! - `trace/`: rays against the exact iso-surface, no mesh; the same shading.
//!
//! Renderers see a [`Scene`] and a [`RenderRequest`], never a scene file. Both produce an
//! [`Image`] (linear RGB with coverage alpha) and, on request, [`AovPlanes`].

pub(crate) mod aov;
pub(crate) mod image;
mod raster;
mod request;
mod trace;

pub use aov::{write_exr, AovPlanes, EXR_BACKGROUND_DEPTH};
pub use image::{linear_to_srgb, linear_to_srgb8, srgb_to_linear, write_png, Image, PngDepth};
pub use raster::{
    auto_cell, rasterize, render_raster, shade_gbuffer, triangle_jacobian, Fragment, GBuffer, RasterOptions,
    RasterOutput, ShadePoint, Shader,
};
pub use request::{RenderError, RenderOverrides, RenderRequest, RenderSetting, Stage, DEFAULT_AA_THRESHOLD};
pub use trace::{jitter, render_trace, RayHit, RayQuery, RayScratch, TraceOutput, TraceStats, Tracer, Walk};

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use crate::mesh::{PolygonizeError, PolygonizeStats};
use crate::scene::{RendererKind, Scene};

/// A finished render: the image, its AOV planes when asked for, and what it took.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// The image: linear RGB, coverage alpha.
    pub image: Image,
    /// The A-buffer's planes (`<f,h,c>`, normal, depth, coverage), when
    /// [`RenderRequest::aov`] asked for them.
    pub aov: Option<AovPlanes>,
    /// Counts and timings.
    pub stats: RenderStats,
}

/// What a render did, for summaries: the request's figures, the renderer's counts, and the
/// time of each stage. Serializes (`serde`) with the times in seconds, the renderer by name,
/// and the absent renderer's figures as `null`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RenderStats {
    /// The renderer that drew the image.
    pub renderer: RendererKind,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Sub-samples per pixel.
    pub samples: u32,
    /// The polygonizer's figures (rasterizer only).
    pub mesh: Option<PolygonizeStats>,
    /// The ray tracer's counts (ray tracer only).
    pub trace: Option<TraceStats>,
    /// Mesh triangles that own a fragment of the A-buffer, i.e. show in the image (rasterizer
    /// only): against `mesh.triangles`, how much of what was meshed is seen.
    pub visible_triangles: Option<u64>,
    /// Polygonizing (rasterizer).
    #[serde(rename = "mesh_s", serialize_with = "seconds")]
    pub mesh_time: Duration,
    /// Rasterizing (rasterizer).
    #[serde(rename = "raster_s", serialize_with = "seconds")]
    pub raster_time: Duration,
    /// Texturing and lighting (rasterizer).
    #[serde(rename = "shade_s", serialize_with = "seconds")]
    pub shade_time: Duration,
    /// Tracing and shading (ray tracer).
    #[serde(rename = "trace_s", serialize_with = "seconds")]
    pub trace_time: Duration,
}

fn seconds<S: serde::Serializer>(d: &Duration, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(d.as_secs_f64())
}

/// Render `scene` as `request` says, reporting each [`Stage`] to `progress` as it starts.
///
/// The request is checked first ([`RenderRequest::validate`]); the scene's model is compiled
/// ([`Model::try_field`](crate::Model::try_field)); then the renderer the request names draws it.
pub fn render(
    scene: &Scene,
    request: &RenderRequest,
    progress: &(dyn Fn(Stage) + Sync),
) -> Result<Rendered, RenderError> {
    render_cancellable(scene, request, progress, &AtomicBool::new(false))
}

/// [`render`], stopping early with [`RenderError::Cancelled`] once `cancel` becomes true (set
/// by another thread: a Ctrl-C handler, a front end's stop button). The flag is read between
/// stages and while the slow ones run (each brick the polygonizer processes, each row of tiles
/// the ray tracer traces), so a render stops within a fraction of a second.
pub fn render_cancellable(
    scene: &Scene,
    request: &RenderRequest,
    progress: &(dyn Fn(Stage) + Sync),
    cancel: &AtomicBool,
) -> Result<Rendered, RenderError> {
    request.validate()?;
    let field = scene.model.try_field()?;
    let mut stats = RenderStats {
        renderer: request.renderer,
        width: request.width,
        height: request.height,
        samples: request.samples,
        mesh: None,
        trace: None,
        visible_triangles: None,
        mesh_time: Duration::ZERO,
        raster_time: Duration::ZERO,
        shade_time: Duration::ZERO,
        trace_time: Duration::ZERO,
    };
    match request.renderer {
        RendererKind::Raster => {
            let r =
                raster::render_raster_cancellable(scene, &field, request, progress, cancel).map_err(|e| {
                    match e {
                        // The same error as the ray tracer's, not a polygonizer's refusal.
                        RenderError::Mesh(PolygonizeError::NonFiniteFhc(e)) => {
                            RenderError::NonFiniteFhc(Box::new((*e).named(&scene.model)))
                        }
                        e => e,
                    }
                })?;
            stats.mesh = Some(r.mesh_stats);
            stats.visible_triangles = Some(r.gbuffer.visible_triangles(r.mesh.triangles.len()) as u64);
            (stats.mesh_time, stats.raster_time, stats.shade_time) =
                (r.mesh_time, r.raster_time, r.shade_time);
            let aov = request.aov.then(|| AovPlanes::from_gbuffer(&r.gbuffer, scene.background));
            Ok(Rendered { image: r.image, aov, stats })
        }
        RendererKind::Raytrace => {
            let r = trace::render_trace_cancellable(scene, &field, request, progress, cancel)?;
            stats.trace = Some(r.stats);
            stats.trace_time = r.trace_time;
            Ok(Rendered { image: r.image, aov: request.aov.then_some(r.aov), stats })
        }
    }
}
