//! Scene files: TOML (or the same schema as JSON) describing a soft object.
//!
//! Reading is strict: unknown fields are rejected with the nearest valid name, numbers must be
//! finite and in range, and `fhc` expressions must compile; every error names the file, line,
//! column and field. See `docs/scene-format.md` for the format and [`json_schema`] for the
//! machine-readable schema.

mod error;
pub(crate) mod file;
mod locate;
mod view;

pub use error::SceneError;
pub use file::SceneFile;
pub use view::{BumpSpec, CameraSpec, LightSpec, RenderSpec, RendererName, SurfaceSpec};

use glam::Vec3;

use crate::model::Model;
use crate::render::surface::{Bump, Surface};
use crate::render::{Camera, Finish, Lighting, SUPPORTED_SAMPLES};
use crate::texture::{Color, TextureDef, TextureError, TextureLibrary, TextureRef};
use error::{json_value_start, Spot};

/// Which syntax a scene is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// TOML (the usual form).
    Toml,
    /// JSON with the same schema.
    Json,
}

impl Format {
    /// JSON for names ending in `.json` (any case), TOML otherwise.
    #[must_use]
    pub fn from_name(name: &str) -> Format {
        if name.to_ascii_lowercase().ends_with(".json") {
            Format::Json
        } else {
            Format::Toml
        }
    }
}

/// A validated scene.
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
    pub texture_defs: std::collections::BTreeMap<String, TextureDef>,
    /// The box the default camera frames, when it is not this scene's own surface: an
    /// animation frames the surfaces of all its frames so that the camera does not jump.
    pub framing: Option<crate::math::Aabb>,
}

/// Render settings a scene may give (`[render]`); command-line flags override them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Image width, pixels. Default 640.
    pub width: u32,
    /// Image height, pixels. Default 480.
    pub height: u32,
    /// Sub-samples per pixel. Default 16.
    pub samples: u32,
    /// Polygonizer cell size; `None`: the polygonizer's default.
    pub cell: Option<f64>,
    /// Which renderer. Default raster.
    pub renderer: RendererName,
    /// Hard shadows (ray tracer). Default false.
    pub shadows: bool,
    /// The ray tracer's antialiasing threshold; `None`: its default.
    pub aa_threshold: Option<f32>,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 640,
            height: 480,
            samples: 16,
            cell: None,
            renderer: RendererName::Raster,
            shadows: false,
            aa_threshold: None,
        }
    }
}

/// Largest image side accepted.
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

/// Default background colour (sRGB `#1d2330`, a dark blue-grey).
pub const DEFAULT_BACKGROUND: &str = "#1d2330";

/// Default surface colour (sRGB `#d9c7ab`, a warm light grey).
pub const DEFAULT_SURFACE_COLOR: &str = "#d9c7ab";

/// The built-in default scene: two droplets about to merge, sliced texture (the paper's Figure 3).
pub const DEFAULT_SCENE_TOML: &str = include_str!("default.toml");

/// Name reported for errors in [`DEFAULT_SCENE_TOML`].
pub const DEFAULT_SCENE_NAME: &str = "<default scene>";

impl Scene {
    /// Parse and validate `src`; `origin` names it in error messages (usually the file name).
    ///
    /// An animated scene is returned as it is at time 0; see [`crate::anim::Animation`] for
    /// other times.
    pub fn parse(src: &str, origin: &str, format: Format) -> Result<Scene, SceneError> {
        crate::anim::Animation::parse(src, origin, format)?.scene_at(0.0)
    }

    /// Read `src` into its serde form; every error is located in `src`.
    pub(crate) fn parse_file(src: &str, origin: &str, format: Format) -> Result<SceneFile, SceneError> {
        match format {
            Format::Toml => parse_toml(src, origin),
            Format::Json => parse_json(src, origin),
        }
    }

    /// An error at field `path` of `src`, located by the path.
    pub(crate) fn error_at(src: &str, origin: &str, format: Format, path: &str, message: &str) -> SceneError {
        SceneError::at(origin, src, path.to_string(), message, locate::locate(src, format, path))
    }

    /// Parse TOML.
    pub fn from_toml_str(src: &str, origin: &str) -> Result<Scene, SceneError> {
        Scene::parse(src, origin, Format::Toml)
    }

    /// Parse JSON.
    pub fn from_json_str(src: &str, origin: &str) -> Result<Scene, SceneError> {
        Scene::parse(src, origin, Format::Json)
    }

    /// The built-in default scene.
    #[must_use]
    pub fn default_scene() -> Scene {
        Scene::from_toml_str(DEFAULT_SCENE_TOML, DEFAULT_SCENE_NAME).expect("the default scene is valid")
    }

    /// Build the scene from its serde form; `at` turns a field path and message into an error.
    ///
    /// `rest` holds the keys' poses at the rest time for `fhc = "rest"` maps; `None` means
    /// this is the rest time (each such key's own pose is its rest pose).
    pub(crate) fn from_file(
        file: SceneFile,
        at: &dyn Fn(&str, String) -> SceneError,
        rest: Option<&crate::anim::RestPoses>,
    ) -> Result<Scene, SceneError> {
        let kernel = file.kernel;
        let mut keys = Vec::with_capacity(file.keys.0.len());
        let mut key_textures = Vec::with_capacity(file.keys.0.len());
        let mut rest_keys = Vec::new();
        for (i, d) in file.keys.0.into_iter().enumerate() {
            let mut k = d.key;
            k.kernel = d.kernel.unwrap_or(kernel);
            if d.rest {
                rest_keys.push(i);
            }
            keys.push(k);
            key_textures.push(d.texture);
        }
        apply_groups(&mut keys, &file.groups, at)?;
        for i in rest_keys {
            let k = &keys[i];
            let (position, world_from_texture) = match rest {
                None => (k.position, k.world_from_texture()),
                Some(poses) => *poses.get(&crate::anim::key_id(k, i)).ok_or_else(|| {
                    at(
                        &format!("key[{i}].fhc"),
                        format!(
                            "key `{}` has fhc = \"rest\" but does not exist at the rest time; set `rest_time` to a time when it does",
                            crate::anim::key_id(k, i)
                        ),
                    )
                })?,
            };
            // At rest, fhc = W·Wᵀ·(P − c) + c = P: the key shows the world-space solid texture.
            keys[i].fhc = crate::texspace::FhcMap::from_affine(world_from_texture, position);
        }
        let camera = match &file.camera {
            Some(c) => Some(c.to_camera().map_err(|m| at("camera", m))?),
            None => None,
        };
        let lights = match &file.lights {
            Some(ls) => Some(
                ls.iter()
                    .enumerate()
                    .map(|(i, l)| l.to_light().map_err(|m| at(&format!("light[{i}]"), m)))
                    .collect::<Result<Vec<_>, _>>()?,
            ),
            None => None,
        };
        let lighting = view::lighting(lights.as_deref(), file.ambient);
        let background = file
            .background
            .unwrap_or_else(|| Color::from_hex(DEFAULT_BACKGROUND).expect("valid"))
            .to_dvec3()
            .as_vec3();
        let surface = compile_surface(&file.textures, &file.surface, &key_textures, at)?;
        let texture_defs = file.textures;
        let r = &file.render;
        let mut render = RenderSettings::default();
        for (name, v, slot) in
            [("width", r.width, &mut render.width), ("height", r.height, &mut render.height)]
        {
            if let Some(v) = v {
                if v == 0 || v > MAX_IMAGE_SIDE {
                    return Err(at(
                        &format!("render.{name}"),
                        format!("expected 1 to {MAX_IMAGE_SIDE} pixels, found {v}"),
                    ));
                }
                *slot = v;
            }
        }
        let pixels = u64::from(render.width) * u64::from(render.height);
        if pixels > MAX_IMAGE_PIXELS {
            return Err(at(
                if r.height.is_some() { "render.height" } else { "render.width" },
                format!(
                    "{}×{} is {pixels} pixels, more than the {MAX_IMAGE_PIXELS} an image may have \
                     (8K UHD, 7680×4320, fits)",
                    render.width, render.height
                ),
            ));
        }
        render.renderer = r.renderer.unwrap_or_default();
        let raytrace = render.renderer == RendererName::Raytrace;
        if let Some(n) = r.samples {
            let ok = if raytrace {
                crate::render::raytrace::SUPPORTED_TRACE_SAMPLES.contains(&n)
            } else {
                SUPPORTED_SAMPLES.contains(&n)
            };
            if !ok {
                return Err(at(
                    "render.samples",
                    if raytrace {
                        format!("expected n×n sub-samples per pixel for n = 1 to 8 (1, 4, 9, 16, 25, 36, 49 or 64), found {n}")
                    } else {
                        format!("expected one of 1, 4, 16, 64 sub-samples per pixel (the ray tracer, `renderer = \"raytrace\"`, also takes 9, 25, 36 and 49), found {n}")
                    },
                ));
            }
            render.samples = n;
        }
        for (name, set) in [("shadows", r.shadows.is_some()), ("aa_threshold", r.aa_threshold.is_some())] {
            if set && !raytrace {
                return Err(at(
                    &format!("render.{name}"),
                    format!("`{name}` is a ray-tracer setting; add `renderer = \"raytrace\"` to [render]"),
                ));
            }
        }
        if r.cell.is_some() && raytrace {
            return Err(at(
                "render.cell",
                "`cell` sets the rasterizer's mesh; the ray tracer uses none".into(),
            ));
        }
        render.shadows = r.shadows.unwrap_or(false);
        render.aa_threshold = r.aa_threshold.map(|a| a.0 as f32);
        render.cell = r.cell.map(|c| c.0);
        Ok(Scene {
            model: Model { keys, magic: file.magic.0, texture_space: file.texture_space },
            camera,
            lighting,
            background,
            surface,
            render,
            texture_defs,
            framing: None,
        })
    }

    /// The scene's camera, or one framing the surface for an image of `width / height`.
    #[must_use]
    pub fn camera_for(&self, width: u32, height: u32) -> Camera {
        self.camera.unwrap_or_else(|| {
            let bounds = self.framing.unwrap_or_else(|| self.model.surface_bounds());
            Camera::framing(&bounds, f64::from(width) / f64::from(height.max(1)))
        })
    }

    /// One line describing the scene, e.g. `2 keys (2 point), magic 0.5, texture space keys`.
    #[must_use]
    pub fn summary(&self) -> String {
        let m = &self.model;
        let segments =
            m.keys.iter().filter(|k| matches!(k.shape, crate::model::KeyShape::Segment { .. })).count();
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

fn parse_toml(src: &str, origin: &str) -> Result<SceneFile, SceneError> {
    let located = |e: &toml::de::Error, path: String| {
        let spot = e.span().map(|s| Spot {
            start: s.start,
            len_chars: src.get(s.clone()).map_or(1, |t| t.lines().next().unwrap_or("").chars().count()),
        });
        SceneError::at(origin, src, path, e.message(), spot)
    };
    let de = toml::de::Deserializer::parse(src).map_err(|e| located(&e, String::new()))?;
    serde_path_to_error::deserialize(de).map_err(|e| located(e.inner(), e.path().to_string()))
}

fn parse_json(src: &str, origin: &str) -> Result<SceneFile, SceneError> {
    let mut de = serde_json::Deserializer::from_str(src);
    let file: SceneFile = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let inner = e.inner();
        let spot = (inner.line() > 0).then(|| {
            let line_start: usize = src.split_inclusive('\n').take(inner.line() - 1).map(str::len).sum();
            let end = line_start + inner.column();
            if inner.is_syntax() || inner.is_eof() {
                Spot { start: end.saturating_sub(1), len_chars: 1 }
            } else {
                json_value_start(src, end)
            }
        });
        // serde_json appends " at line L column C"; the location is reported separately.
        let msg = inner.to_string();
        let msg = msg.rsplit_once(" at line ").map_or(msg.as_str(), |(m, _)| m).to_string();
        SceneError::at(origin, src, e.path().to_string(), &msg, spot)
    })?;
    de.end().map_err(|e| {
        let line_start: usize =
            src.split_inclusive('\n').take(e.line().saturating_sub(1)).map(str::len).sum();
        SceneError::at(
            origin,
            src,
            String::new(),
            "unexpected text after the scene's closing `}`",
            Some(Spot { start: (line_start + e.column()).saturating_sub(1), len_chars: 1 }),
        )
    })?;
    Ok(file)
}

/// The JSON Schema of scene files (draft 2020-12), for editors and validators.
#[must_use]
pub fn json_schema() -> serde_json::Value {
    let schema = schemars::schema_for!(SceneFile);
    serde_json::to_value(schema).expect("schema serialises")
}

/// `, did you mean `x`?` for the known name nearest to `bad`, or nothing.
pub(crate) fn nearest_name(bad: &str, known: &[String]) -> String {
    crate::math::suggest::did_you_mean(bad, known.iter().map(String::as_str))
}

/// Move the keys of each `[[group]]` as one rigid body: `P' = pivot + translation +
/// R·(P − pivot)`, the body rotation `R` composed after each key's own.
fn apply_groups(
    keys: &mut [crate::model::Key],
    groups: &[crate::anim::spec::GroupSpec],
    at: &dyn Fn(&str, String) -> SceneError,
) -> Result<(), SceneError> {
    use crate::anim::spec::GroupTexture;
    use crate::model::TextureFrame;
    let mut owner: Vec<Option<usize>> = vec![None; keys.len()];
    for (gi, g) in groups.iter().enumerate() {
        let members: Vec<usize> = match &g.keys {
            None => (0..keys.len()).collect(),
            // Names absent at this time (a morph's keys) are skipped; unknown ones were
            // reported when the file was read.
            Some(names) => names
                .iter()
                .filter_map(|n| keys.iter().position(|k| k.name.as_deref() == Some(n.as_str())))
                .collect(),
        };
        let r = crate::model::euler_xyz_degrees(g.rotation.0);
        for i in members {
            if let Some(other) = owner[i] {
                return Err(at(
                    &format!("group[{gi}].keys"),
                    format!(
                        "key `{}` is already in group[{other}]; a key belongs to at most one group",
                        crate::anim::key_id(&keys[i], i)
                    ),
                ));
            }
            owner[i] = Some(gi);
            let k = &mut keys[i];
            k.position = g.pivot.0 + g.translation.0 + r * (k.position - g.pivot.0);
            k.body = r;
            k.texture_frame = match g.texture {
                GroupTexture::Follows => TextureFrame::Key,
                GroupTexture::Stays => TextureFrame::Unrotated,
            };
        }
    }
    Ok(())
}

/// Compile `[textures]` and `[surface]` into a [`Surface`].
fn compile_surface(
    defs: &std::collections::BTreeMap<String, TextureDef>,
    spec: &SurfaceSpec,
    key_textures: &[Option<TextureRef>],
    at: &dyn Fn(&str, String) -> SceneError,
) -> Result<Surface, SceneError> {
    let texture_error = |prefix: &str, e: TextureError| at(&format!("{prefix}{}", e.path), e.message);
    let mut lib = TextureLibrary::compile(defs).map_err(|e| texture_error("textures.", e))?;
    let default_color = TextureRef::inline(
        toml::from_str::<TextureDef>(&format!("type = \"solid\"\ncolor = \"{DEFAULT_SURFACE_COLOR}\""))
            .expect("the default surface colour is a valid node"),
    );
    let color_ref = spec.color.as_ref().unwrap_or(&default_color);
    let color = lib.compile_inline(color_ref, "surface.color").map_err(|e| texture_error("", e))?;
    let mut key_colors = Vec::with_capacity(key_textures.len());
    for (i, t) in key_textures.iter().enumerate() {
        key_colors.push(match t {
            Some(t) => {
                if spec.blend != crate::render::surface::BlendMode::Colours {
                    return Err(at(
                        &format!("key[{i}].texture"),
                        "per-key textures need `[surface] blend = \"colours\"`: with the default \
                         `\"coordinates\"` blend, the surface texture is looked up once at the blended <f,h,c>"
                            .into(),
                    ));
                }
                lib.compile_inline(t, &format!("key[{i}].texture")).map_err(|e| texture_error("", e))?
            }
            None => color,
        });
    }
    let bump = match &spec.bump {
        None => Bump::None,
        Some(b) => match (&b.texture, &b.alpha, &b.beta) {
            (Some(t), None, None) => Bump::Height {
                texture: lib.compile_inline(t, "surface.bump.texture").map_err(|e| texture_error("", e))?,
                strength: b.strength.0,
            },
            (None, Some(a), Some(bb)) => Bump::Angles {
                alpha: lib.compile_inline(a, "surface.bump.alpha").map_err(|e| texture_error("", e))?,
                beta: lib.compile_inline(bb, "surface.bump.beta").map_err(|e| texture_error("", e))?,
                strength: b.strength.0,
            },
            _ => {
                return Err(at(
                    "surface.bump",
                    "a bump needs either `texture` (a height texture, Blinn bumps) or both `alpha` and \
                     `beta` (the paper's angles), not a mix"
                        .into(),
                ))
            }
        },
    };
    let d = Finish::default();
    let finish = Finish {
        diffuse: spec.diffuse.map_or(d.diffuse, |v| v.0 as f32),
        specular: spec.specular.map_or(d.specular, |v| v.0 as f32),
        shininess: spec.shininess.map_or(d.shininess, |v| v.0 as f32),
    };
    Ok(Surface {
        textures: lib,
        color,
        key_colors,
        bump,
        finish,
        blend: spec.blend,
        texture_at: spec.texture_at,
    })
}
