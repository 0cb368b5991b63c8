//! [`Renderer`]: a front end's render options ([`RenderOverrides`]) resolved against a scene's
//! `[render]` table, rendering any number of scenes (the frames of an animation) with the same
//! size, samples and renderer, its errors worded with the command line's flags.
//!
//! The rules themselves are the core's ([`RenderRequest::resolve`]); this adds only the words.

use std::sync::atomic::AtomicBool;

use softex::{
    PolygonizeError, RenderError, RenderOverrides, RenderRequest, RenderSetting, Rendered, Scene, Stage,
};

use crate::error::CliError;

/// Render options checked and resolved against a scene.
#[derive(Debug, Clone, Copy)]
pub struct Renderer {
    request: RenderRequest,
}

impl Renderer {
    /// Check `overrides` and resolve the defaults from `scene` (size, samples and cell from its
    /// `[render]` table). Errors are about `name` (the output).
    pub fn resolve(scene: &Scene, overrides: &RenderOverrides, name: &str) -> Result<Renderer, CliError> {
        let request = RenderRequest::resolve(scene, overrides).map_err(|e| {
            let message = match e {
                RenderError::RaytraceOnly(setting) => {
                    format!("{} needs the ray tracer (--renderer raytrace)", flag(setting))
                }
                RenderError::RasterOnly(setting) => {
                    format!("{} sets the rasterizer's mesh; the ray tracer uses none", flag(setting))
                }
                other => other.to_string(),
            };
            CliError::new(name, message)
        })?;
        Ok(Renderer { request })
    }

    /// The resolved request (without AOVs).
    #[must_use]
    pub fn request(&self) -> &RenderRequest {
        &self.request
    }

    /// Image width and height, pixels.
    #[must_use]
    pub fn size(&self) -> (u32, u32) {
        (self.request.width, self.request.height)
    }

    /// Samples per pixel.
    #[must_use]
    pub fn samples(&self) -> u32 {
        self.request.samples
    }

    /// Render `scene` (with its A-buffer planes when `aov`), reporting stages to `progress`.
    /// The error is the reason alone, without a file name or `error:`.
    pub fn render(
        &self,
        scene: &Scene,
        aov: bool,
        progress: &(dyn Fn(Stage) + Sync),
    ) -> Result<Rendered, String> {
        self.render_cancellable(scene, aov, progress, &AtomicBool::new(false))
    }

    /// [`Renderer::render`], stopping early (with the error `cancelled`) once `cancel` is set:
    /// the core reads it between and within the slow stages.
    pub fn render_cancellable(
        &self,
        scene: &Scene,
        aov: bool,
        progress: &(dyn Fn(Stage) + Sync),
        cancel: &AtomicBool,
    ) -> Result<Rendered, String> {
        softex::render_cancellable(scene, &self.request.with_aov(aov), progress, cancel).map_err(
            |e| match e {
                RenderError::Mesh(m) => format!("cannot polygonize: {}", polygonize_problem(&m)),
                other => other.to_string(),
            },
        )
    }
}

/// The polygonizer's error with its caps named as the command line's options (`--max-cells`,
/// `--max-triangles`, `--cell`), once; `softex mesh` and `softex render` word it the same.
#[must_use]
pub fn polygonize_problem(e: &PolygonizeError) -> String {
    match e {
        PolygonizeError::TooManyCells { cell, limit, estimate } => format!(
            "cell size {cell} needs more than {limit} lattice cells (at least {estimate}); raise \
             --max-cells or use a larger --cell"
        ),
        PolygonizeError::TooManyTriangles { cell, limit, estimate } => format!(
            "cell size {cell} gives more than {limit} triangles (about {estimate}); raise \
             --max-triangles or use a larger --cell"
        ),
        PolygonizeError::BelowPrecision { cell, coordinate } => format!(
            "cell size {cell} is below f32 resolution at {coordinate} from the mesh's centre \
             (vertices would merge: the mesh spans more than about 28 000 cells each way); use a \
             larger --cell (see docs/limits.md)"
        ),
        other => other.to_string(),
    }
}

/// A warning for an image that shows no surface at all (every pixel background), with the
/// likely reason; `None` when some pixel is covered.
#[must_use]
pub fn blank_image_warning(rendered: &Rendered) -> Option<String> {
    if rendered.image.alpha.iter().any(|&a| a > 0.0) {
        return None;
    }
    Some(match rendered.stats.mesh {
        Some(m) if m.triangles == 0 => format!(
            "the image is empty: the mesh has no triangles at cell {} (keys too small for the cell \
             size? use a smaller --cell)",
            m.cell
        ),
        _ => "the image is empty: no surface is in view (check the camera, or the keys' sizes and \
              positions)"
            .to_string(),
    })
}

/// The command-line flag of a render setting.
fn flag(setting: RenderSetting) -> &'static str {
    match setting {
        RenderSetting::Shadows => "--shadows",
        RenderSetting::AaThreshold => "--aa-threshold",
        RenderSetting::Cell => "--cell",
    }
}
