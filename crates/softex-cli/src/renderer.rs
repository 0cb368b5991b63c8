//! [`Renderer`]: a front end's render options ([`RenderOverrides`]) resolved against a scene's
//! `[render]` table, rendering any number of scenes (the frames of an animation) with the same
//! size, samples and renderer, its errors worded with the command line's flags.
//!
//! The rules themselves are the core's ([`RenderRequest::resolve`]); this adds only the words.

use softex::{RenderError, RenderOverrides, RenderRequest, RenderSetting, Rendered, Scene, Stage};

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
        softex::render(scene, &self.request.with_aov(aov), progress).map_err(|e| match e {
            RenderError::Mesh(m) => {
                format!("{m} (raise --max-cells or --max-triangles, or use a larger --cell)")
            }
            other => other.to_string(),
        })
    }
}

/// The command-line flag of a render setting.
fn flag(setting: RenderSetting) -> &'static str {
    match setting {
        RenderSetting::Shadows => "--shadows",
        RenderSetting::AaThreshold => "--aa-threshold",
        RenderSetting::Cell => "--cell",
    }
}
