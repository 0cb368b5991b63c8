//! The scene file's serde types: what a TOML or JSON scene may say, validated while it is read
//! so that every error carries the position of the offending value.

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::Deserialize;

use super::anim::{GroupSpec, MorphSpec, TextureMorphSpec, TrackSpec};
use super::key::Keys;
use super::particles::ParticlesSpec;
use super::view::{CameraSpec, LightSpec, RenderSpec, SurfaceSpec};
use crate::de::{Finite, Positive};
use crate::model::{Kernel, DEFAULT_MAGIC};
use crate::texspace::TextureSpaceMode;
use crate::texture::{Color, TextureDef};

/// The top level of a scene file.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "softex scene")]
pub struct SceneFile {
    /// Iso-value of the surface `F = magic`; inside is `F > magic`. Default 0.5.
    #[serde(default = "default_magic")]
    #[schemars(extend("default" = 0.5))]
    pub magic: Positive,
    /// Kernel of every key that does not name its own. Default `"wyvill"`.
    #[serde(default)]
    pub kernel: Kernel,
    /// Where `<f,h,c>` comes from: `"keys"` (default), `"world"` or `"centroid"`.
    #[serde(default)]
    pub texture_space: TextureSpaceMode,
    /// The keys (`[[key]]` tables in TOML, an array `"key"` in JSON). At least one, unless
    /// the scene has `[[particles]]`.
    #[serde(rename = "key", default)]
    pub keys: Keys,
    /// Keys read from particle files (`[[particles]]`, see docs/scene-format.md).
    #[serde(default)]
    pub particles: Vec<ParticlesSpec>,
    /// The camera; default: one that frames every key's surface.
    #[serde(default)]
    pub camera: Option<CameraSpec>,
    /// Lights (`[[light]]`); default: a warm key light and a cool fill light.
    #[serde(default, rename = "light")]
    pub lights: Option<Vec<LightSpec>>,
    /// Ambient light colour. Default `[0.12, 0.12, 0.12]`.
    #[serde(default)]
    pub ambient: Option<Color>,
    /// Background colour. Default `"#1d2330"`.
    #[serde(default)]
    pub background: Option<Color>,
    /// Named solid textures of `<f,h,c>` (see docs/textures.md).
    #[serde(default)]
    pub textures: BTreeMap<String, TextureDef>,
    /// The surface's colour texture, bumps, finish and blend mode.
    #[serde(default)]
    pub surface: SurfaceSpec,
    /// Render settings (overridden by command-line flags).
    #[serde(default)]
    pub render: RenderSpec,
    /// Length of the animation in seconds (see docs/animation.md). Default: 2 s when the scene
    /// animates anything, else a still.
    #[serde(default)]
    pub duration: Option<Positive>,
    /// Frames per second of `softex animate`. Default 24.
    #[serde(default)]
    pub fps: Option<Positive>,
    /// The scene time whose key poses define `fhc = "rest"` texture spaces. Default 0.
    #[serde(default)]
    pub rest_time: Option<Finite>,
    /// Named numbers that `fhc` expressions may use (and tracks may animate: `params.NAME`).
    // Read here to be checked; their values reach expressions from the scene document
    // (`anim`'s first, lenient read), which is why no code reads this field.
    #[serde(default)]
    #[allow(dead_code)]
    pub params: BTreeMap<String, Finite>,
    /// Animated properties (`[[track]]`, see docs/animation.md).
    #[serde(default, rename = "track")]
    pub tracks: Vec<TrackSpec>,
    /// Rigid bodies of keys (`[[group]]`).
    #[serde(default, rename = "group")]
    pub groups: Vec<GroupSpec>,
    /// Shape in-betweening (`[[morph]]`), in time order.
    #[serde(default, rename = "morph")]
    pub morphs: Vec<MorphSpec>,
    /// Texture in-betweening (`[[texture_morph]]`).
    #[serde(default, rename = "texture_morph")]
    pub texture_morphs: Vec<TextureMorphSpec>,
}

fn default_magic() -> Positive {
    Positive(DEFAULT_MAGIC)
}
