//! Layer 5: a scene as plain data — what to draw, not how it was written or how it is drawn.
//!
//! A [`Scene`] is built by the scene-file layer (`spec`, through [`Animation`](crate::Animation))
//! or by hand, and read by the renderers. The renderers' capabilities ([`RendererKind`]:
//! names, sample counts) and the image limits are defined here once, so that the scene-file
//! checks and the renderers cannot disagree.

use std::collections::BTreeMap;

use glam::Vec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::camera::Camera;
use crate::math::Aabb;
use crate::model::{KeyShape, Model};
use crate::shading::{Lighting, Surface};
use crate::texture::TextureDef;

/// A validated scene: the soft object, how it looks, and how to frame and render it.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The soft object.
    pub model: Model,
    /// The scene's camera; `None` means "frame the surface" ([`Scene::camera_for`]).
    pub camera: Option<Camera>,
    /// Lights and ambient term.
    pub lighting: Lighting,
    /// Background colour, linear RGB.
    pub background: Vec3,
    /// Textures, bumps, finish.
    pub surface: Surface,
    /// Render settings from the scene file.
    pub render: RenderSettings,
    /// The texture definitions of `[textures]` as they are at this scene's time (after
    /// texture in-betweening).
    pub texture_defs: BTreeMap<String, TextureDef>,
    /// The box the default camera frames, when it is not this scene's own surface: an
    /// animation frames the surfaces of all its frames so that the camera does not jump.
    pub framing: Option<Aabb>,
}

impl Scene {
    /// The scene's camera, or one framing the surface for an image of `width / height`.
    #[must_use]
    pub fn camera_for(&self, width: u32, height: u32) -> Camera {
        self.camera.unwrap_or_else(|| {
            let bounds = self.framing.unwrap_or_else(|| self.model.surface_bounds());
            Camera::framing(&bounds, f64::from(width) / f64::from(height.max(1)))
        })
    }

    /// One line describing the scene, e.g. `2 keys (2 point, 0 segment, 0 negative), magic 0.5,
    /// texture space keys, bounds […]`.
    #[must_use]
    pub fn summary(&self) -> String {
        let m = &self.model;
        let segments = m.keys.iter().filter(|k| matches!(k.shape, KeyShape::Segment { .. })).count();
        let negative = m.keys.iter().filter(|k| k.strength < 0.0).count();
        let b = m.bounds();
        format!(
            "{} key{} ({} point, {} segment, {} negative), magic {}, texture space {}, bounds [{:.3}, {:.3}, {:.3}]..[{:.3}, {:.3}, {:.3}]",
            m.keys.len(),
            if m.keys.len() == 1 { "" } else { "s" },
            m.keys.len() - segments,
            segments,
            negative,
            m.magic,
            m.texture_space.name(),
            b.min.x,
            b.min.y,
            b.min.z,
            b.max.x,
            b.max.y,
            b.max.z
        )
    }
}

/// Render settings a scene may give (`[render]`); a front end's options override them
/// ([`RenderRequest::resolve`](crate::RenderRequest::resolve)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Image width, pixels. Default 640.
    pub width: u32,
    /// Image height, pixels. Default 480.
    pub height: u32,
    /// Sub-samples per pixel. Default 16.
    pub samples: u32,
    /// Polygonizer cell size; `None`: the renderer's automatic cell.
    pub cell: Option<f64>,
    /// Which renderer. Default raster.
    pub renderer: RendererKind,
    /// Hard shadows (ray tracer). Default false.
    pub shadows: bool,
    /// The ray tracer's antialiasing threshold; `None`: its default.
    pub aa_threshold: Option<f32>,
    /// Texture filtering. Default [`TextureFilter::Box`].
    pub texture_filter: TextureFilter,
}

impl RenderSettings {
    /// The defaults: 640×480, 16 samples, the raster renderer, no shadows.
    pub const DEFAULT: RenderSettings = RenderSettings {
        width: 640,
        height: 480,
        samples: 16,
        cell: None,
        renderer: RendererKind::Raster,
        shadows: false,
        aa_threshold: None,
        texture_filter: TextureFilter::Box,
    };
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings::DEFAULT
    }
}

/// How textures are looked up at a shaded point (`[render] texture_filter`), in both renderers.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum TextureFilter {
    /// Antialiased: every node averaged over the pixel's footprint in `<f,h,c>` (box-filtered
    /// bands and checks, noise octaves faded to their mean as the footprint averages them out; see
    /// `docs/textures.md`), and bumps from the filtered heights.
    #[default]
    Box,
    /// The paper's exact look: each texture read at the one `<f,h,c>` of the point.
    None,
}

impl TextureFilter {
    /// Every filter, in the order front ends list them.
    pub const ALL: [TextureFilter; 2] = [TextureFilter::Box, TextureFilter::None];

    /// The name used in scene files and on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            TextureFilter::Box => "box",
            TextureFilter::None => "none",
        }
    }
}

// The closed set of renderers. To add one: a variant here (its name, sample counts and
// description), a folder under `render/` with its entry function, and one arm in `render()`.
/// Which renderer draws the image, with what each accepts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum RendererKind {
    /// The paper's pipeline: polygonize, rasterize into an A-buffer, then texture and shade
    /// each visible fragment once.
    #[default]
    Raster,
    /// Rays against the exact iso-surface, no mesh; the same shading.
    Raytrace,
}

impl RendererKind {
    /// Every renderer, in the order front ends list them.
    pub const ALL: [RendererKind; 2] = [RendererKind::Raster, RendererKind::Raytrace];

    /// The name used in scene files, on the command line and in Python.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            RendererKind::Raster => "raster",
            RendererKind::Raytrace => "raytrace",
        }
    }

    /// The renderer called `name` ([`RendererKind::name`]).
    #[must_use]
    pub fn from_name(name: &str) -> Option<RendererKind> {
        RendererKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// What the renderer is, in a phrase (for help texts).
    #[must_use]
    pub fn describe(self) -> &'static str {
        match self {
            RendererKind::Raster => "the paper's pipeline: mesh, A-buffer, deferred shading",
            RendererKind::Raytrace => "rays against the exact iso-surface, no mesh; the same shading",
        }
    }

    /// Sub-samples per pixel the renderer accepts: the rasterizer's regular `n × n` grids for
    /// n = 1, 2, 4, 8; the ray tracer's jittered `n × n` for n = 1 to 8.
    #[must_use]
    pub fn supported_samples(self) -> &'static [u32] {
        match self {
            RendererKind::Raster => &[1, 4, 16, 64],
            RendererKind::Raytrace => &[1, 4, 9, 16, 25, 36, 49, 64],
        }
    }

    /// Whether the renderer accepts `samples` sub-samples per pixel.
    #[must_use]
    pub fn supports_samples(self, samples: u32) -> bool {
        self.supported_samples().contains(&samples)
    }

    /// [`RendererKind::supported_samples`] in words, for messages: `1, 4, 16 or 64`, or
    /// `n×n for n = 1 to 8 (1, 4, 9, 16, 25, 36, 49 or 64)`.
    #[must_use]
    pub fn describe_samples(self) -> String {
        let list = self.supported_samples();
        let (last, rest) = list.split_last().expect("every renderer takes some sample count");
        let words = format!("{} or {last}", rest.iter().map(u32::to_string).collect::<Vec<_>>().join(", "));
        match self {
            RendererKind::Raster => words,
            RendererKind::Raytrace => format!("n×n for n = 1 to 8 ({words})"),
        }
    }
}

/// Largest image side accepted, pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// Most pixels an image may have in all: 2²⁵ (8K UHD, 7680×4320, fits). A render keeps its image
/// and A-buffer in memory, tens of bytes a pixel and more where surfaces overlap, so a 16384² image
/// could need tens of gigabytes.
pub const MAX_IMAGE_PIXELS: u64 = 1 << 25;

/// Whether `width × height` is a size a render accepts (each side 1..=[`MAX_IMAGE_SIDE`], at most
/// [`MAX_IMAGE_PIXELS`] in all).
#[must_use]
pub fn image_size_ok(width: u32, height: u32) -> bool {
    (1..=MAX_IMAGE_SIDE).contains(&width)
        && (1..=MAX_IMAGE_SIDE).contains(&height)
        && u64::from(width) * u64::from(height) <= MAX_IMAGE_PIXELS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renderer_names_and_samples() {
        for k in RendererKind::ALL {
            assert_eq!(RendererKind::from_name(k.name()), Some(k));
        }
        assert_eq!(RendererKind::Raster.describe_samples(), "1, 4, 16 or 64");
        assert_eq!(
            RendererKind::Raytrace.describe_samples(),
            "n×n for n = 1 to 8 (1, 4, 9, 16, 25, 36, 49 or 64)"
        );
        assert!(RendererKind::Raytrace.supports_samples(9) && !RendererKind::Raster.supports_samples(9));
        assert!(image_size_ok(7680, 4320) && !image_size_ok(16384, 16384) && !image_size_ok(0, 1));
    }
}
