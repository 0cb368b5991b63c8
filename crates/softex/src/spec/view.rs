//! Scene-file tables for rendering: `[camera]`, `[[light]]`, `ambient`, `background`, `[render]`.

use schemars::JsonSchema;
use serde::Deserialize;

use crate::camera::{Camera, Projection, DEFAULT_FOV_Y};
use crate::de::{Finite, NonNegative, Positive, Vec3};
use crate::scene::{RendererKind, TextureFilter};
use crate::shading::{BlendMode, Light, Lighting, TextureAt};
use crate::texture::{Color, TextureRef};

/// `[camera]`. Without it, a camera frames every key's surface (see `Camera::framing`).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Eye position.
    pub position: Vec3,
    /// Point at the image centre. Default `[0, 0, 0]`.
    #[serde(default)]
    pub look_at: Vec3,
    /// Up direction. Default `[0, 1, 0]`.
    #[serde(default = "up")]
    pub up: Vec3,
    /// `"perspective"` (default) or `"orthographic"`.
    #[serde(default)]
    pub projection: ProjectionName,
    /// Vertical field of view in degrees, perspective only. Default 35.
    #[serde(default)]
    pub fov: Option<Positive>,
    /// World units from the bottom to the top of the image, orthographic only (required there).
    #[serde(default)]
    pub height: Option<Positive>,
}

fn up() -> Vec3 {
    Vec3(glam::DVec3::Y)
}

/// Camera projection names.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum ProjectionName {
    /// Perspective (uses `fov`).
    #[default]
    Perspective,
    /// Orthographic (uses `height`).
    Orthographic,
}

impl CameraSpec {
    /// The camera, or what is wrong with it.
    pub fn to_camera(&self) -> Result<Camera, String> {
        let projection = match (self.projection, self.fov, self.height) {
            (ProjectionName::Perspective, fov, None) => {
                Projection::Perspective { fov_y: fov.map_or(DEFAULT_FOV_Y, |f| f.0) }
            }
            (ProjectionName::Orthographic, None, Some(h)) => Projection::Orthographic { height: h.0 },
            (ProjectionName::Perspective, _, Some(_)) => {
                return Err(
                    "`height` is for `projection = \"orthographic\"`; a perspective camera uses `fov`".into(),
                )
            }
            (ProjectionName::Orthographic, Some(_), _) => {
                return Err("`fov` is for perspective cameras; an orthographic camera uses `height`".into())
            }
            (ProjectionName::Orthographic, None, None) => {
                return Err("an orthographic camera needs `height` (world units from bottom to top)".into())
            }
        };
        let cam = Camera { position: self.position.0, look_at: self.look_at.0, up: self.up.0, projection };
        cam.validate()?;
        Ok(cam)
    }
}

/// One `[[light]]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LightSpec {
    /// `"directional"` (default) or `"point"`.
    #[serde(default, rename = "type")]
    pub kind: LightKind,
    /// Direction the light travels, directional lights only (required there).
    #[serde(default)]
    pub direction: Option<Vec3>,
    /// Position, point lights only (required there).
    #[serde(default)]
    pub position: Option<Vec3>,
    /// Colour: `"#rrggbb"` (sRGB) or `[r, g, b]` (linear). Default white.
    #[serde(default = "white")]
    pub color: Color,
    /// Multiplier on the colour. Default 1.
    #[serde(default = "one")]
    pub intensity: Finite,
}

fn white() -> Color {
    Color::WHITE
}

fn one() -> Finite {
    Finite(1.0)
}

/// Light types.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum LightKind {
    /// Parallel light (the sun).
    #[default]
    Directional,
    /// Light from a point, no distance fall-off.
    Point,
}

impl LightSpec {
    /// The light, or what is wrong with it.
    pub fn to_light(&self) -> Result<Light, String> {
        let color = self.color.to_dvec3().as_vec3();
        let intensity = self.intensity.0 as f32;
        match (self.kind, self.direction, self.position) {
            (LightKind::Directional, Some(d), None) => {
                if d.0.length_squared() == 0.0 {
                    return Err("`direction` must not be [0, 0, 0]".into());
                }
                Ok(Light::Directional { direction: d.0, color, intensity })
            }
            (LightKind::Point, None, Some(p)) => Ok(Light::Point { position: p.0, color, intensity }),
            (LightKind::Directional, _, Some(_)) => {
                Err("`position` is for `type = \"point\"` lights; a directional light has `direction`".into())
            }
            (LightKind::Directional, None, None) => Err("a directional light needs `direction`".into()),
            (LightKind::Point, Some(_), _) => {
                Err("`direction` is for directional lights; a `type = \"point\"` light has `position`".into())
            }
            (LightKind::Point, None, None) => Err("a point light needs `position`".into()),
        }
    }
}

/// `[render]`: defaults for `softex render` (command-line flags override them).
#[derive(Debug, Default, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RenderSpec {
    /// Image width in pixels. Default 640.
    #[serde(default)]
    pub width: Option<u32>,
    /// Image height in pixels. Default 480.
    #[serde(default)]
    pub height: Option<u32>,
    /// Sub-samples per pixel: the rasterizer takes 1, 4, 16 or 64 (n×n for n = 1, 2, 4, 8), the
    /// ray tracer n×n for n = 1 to 8. Default 16 (4×4).
    #[serde(default)]
    pub samples: Option<u32>,
    /// Polygonizer cell size for the rasterizer. Default: chosen from the smallest key.
    #[serde(default)]
    pub cell: Option<Positive>,
    /// `"raster"` (default: the paper's pipeline) or `"raytrace"` (rays against the exact
    /// iso-surface).
    #[serde(default)]
    pub renderer: Option<RendererKind>,
    /// Hard shadows from every light (ray tracer only). Default false.
    #[serde(default)]
    pub shadows: Option<bool>,
    /// The ray tracer's adaptive antialiasing threshold (>= 0; 0 supersamples every pixel).
    /// Default 0.1.
    #[serde(default)]
    pub aa_threshold: Option<NonNegative>,
    /// `"box"` (default: textures antialiased, averaged over each pixel's footprint) or
    /// `"none"` (the paper's exact look: each texture read at one point). Both renderers.
    #[serde(default)]
    pub texture_filter: Option<TextureFilter>,
}

/// Lighting from the scene's lights and ambient term, or the documented defaults.
pub fn lighting(lights: Option<&[Light]>, ambient: Option<Color>) -> Lighting {
    let default = Lighting::default();
    Lighting {
        ambient: ambient.map_or(default.ambient, |c| c.to_dvec3().as_vec3()),
        lights: lights.map_or(default.lights, <[Light]>::to_vec),
    }
}

/// `[surface]`.
#[derive(Debug, Default, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSpec {
    /// The colour texture: a name from `[textures]`, an inline node, or a number (grey).
    /// Default: a plain warm grey.
    #[serde(default)]
    pub color: Option<TextureRef>,
    /// A bump map: `{ texture = T, strength = s }` (Blinn), or `{ alpha = A, beta = B,
    /// strength = s }` (the paper's angles, radians × strength).
    #[serde(default)]
    pub bump: Option<BumpSpec>,
    /// Diffuse reflectance multiplier. Default 1.
    #[serde(default)]
    pub diffuse: Option<NonNegative>,
    /// Specular reflectance (white highlights). Default 0.35.
    #[serde(default)]
    pub specular: Option<NonNegative>,
    /// Blinn–Phong exponent. Default 40.
    #[serde(default)]
    pub shininess: Option<Positive>,
    /// `"coordinates"` (default: blend `<f,h,c>`, look up once) or `"colours"` (look up each
    /// key's texture in its own space, blend the colours).
    #[serde(default)]
    pub blend: BlendMode,
    /// `"pixel"` (default: texture every fragment) or `"vertex"` (Gouraud vertex colours).
    #[serde(default)]
    pub texture_at: TextureAt,
}

/// `[surface] bump`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BumpSpec {
    /// Height texture (Blinn bumps).
    #[serde(default)]
    pub texture: Option<TextureRef>,
    /// Texture A of the angular form (radians, times `strength`).
    #[serde(default)]
    pub alpha: Option<TextureRef>,
    /// Texture B of the angular form.
    #[serde(default)]
    pub beta: Option<TextureRef>,
    /// Multiplier. Default 1.
    #[serde(default = "one")]
    pub strength: Finite,
}
