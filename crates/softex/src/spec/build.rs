//! A scene file's serde form turned into a [`Scene`]: keys with their kernels, rigid groups,
//! rest-pose maps, the compiled surface, and the checks of `[render]` against what each
//! renderer accepts ([`RendererKind`]).

use std::collections::BTreeMap;

use super::anim::GroupSpec;
use super::file::SceneFile;
use super::particles::KeySink;
use super::view::{self, SurfaceSpec};
use super::{SceneError, DEFAULT_BACKGROUND, DEFAULT_SURFACE_COLOR};
use crate::model::{apply_groups, Kernel, Key, Model, RestPoses, RigidGroup};
use crate::scene::{RenderSettings, RendererKind, Scene, MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE};
use crate::shading::{BlendMode, Bump, Finish, Surface};
use crate::texspace::FhcMap;
use crate::texture::{Color, TextureDef, TextureError, TextureLibrary, TextureRef};

/// Hands the keys of a scene's `[[particles]]` sections, in order, to a sink, given the
/// scene's kernel.
pub(crate) type AppendParticles<'a> = dyn Fn(Kernel, &mut dyn KeySink) -> Result<(), SceneError> + 'a;

/// The particle keys' range check ([`Key::check_range`]) as they are made: each is checked and
/// dropped; the first error is kept, naming the key by its index in the scene.
struct CheckKeys<'a> {
    next: usize,
    error: Option<SceneError>,
    at: &'a dyn Fn(&str, String) -> SceneError,
}

impl KeySink for CheckKeys<'_> {
    fn push(&mut self, k: Key) {
        if self.error.is_none() {
            if let Err(e) = k.check_range() {
                self.error = Some((self.at)(&format!("key[{}].{}", self.next, e.field), e.message));
            }
        }
        self.next += 1;
    }
}

/// Build the scene from its serde form; `at` turns a field path and message into an error.
///
/// `rest` holds the keys' poses at the rest time for `fhc = "rest"` maps; `None` means
/// this is the rest time (each such key's own pose is its rest pose).
///
/// `particles` makes the keys of the `[[particles]]` sections (given the scene's kernel), which
/// follow the written keys: straight into the model's list, so that a million particle keys
/// are never held twice, nor as [`KeyDef`](super::key::KeyDef)s. With `hold` false they are
/// only checked, one at a time, and left out of the model when no group can move them (a
/// particle has no name, so that is when every group names its keys); the `bool` returned
/// says they were left out, for the caller to make again (the same keys) where it needs them.
/// Either way the errors are the same, in the same order.
pub(crate) fn build(
    file: SceneFile,
    at: &dyn Fn(&str, String) -> SceneError,
    rest: Option<&RestPoses>,
    particles: &AppendParticles<'_>,
    hold: bool,
) -> Result<(Scene, bool), SceneError> {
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
    let groups: Vec<RigidGroup> = file.groups.iter().map(GroupSpec::to_rigid).collect();
    // A particle has no name: only a group of every key (`keys` unset) moves one.
    let defer = !hold && groups.iter().all(|g| g.keys.is_some());
    // Checked as they are made, the particles' range errors still come after the written
    // keys', as when every key is checked in order below.
    let mut particle_error = None;
    let particle_keys = if defer {
        let mut check = CheckKeys { next: keys.len(), error: None, at };
        particles(kernel, &mut check)?;
        particle_error = check.error;
        check.next - keys.len()
    } else {
        particles(kernel, &mut keys)?;
        keys.len() - key_textures.len()
    };
    // Particles have no texture of their own: they take the surface colour (`particle_keys`).
    apply_groups(&mut keys, &groups).map_err(|e| at(&format!("group[{}].keys", e.group), e.to_string()))?;
    // The numeric-range rule on what each number alone cannot show: extents R·axis, and the
    // distance from the origin against the key's size (after groups and morphs moved it).
    for (i, k) in keys.iter().enumerate() {
        k.check_range().map_err(|e| at(&format!("key[{i}].{}", e.field), e.message))?;
    }
    if let Some(e) = particle_error {
        return Err(e);
    }
    for i in rest_keys {
        let k = &keys[i];
        let (position, world_from_texture) = match rest {
            None => (k.position, k.world_from_texture()),
            Some(poses) => *poses.get(&k.id(i)).ok_or_else(|| {
                at(
                    &format!("key[{i}].fhc"),
                    format!(
                        "key `{}` has fhc = \"rest\" but does not exist at the rest time; set `rest_time` to a time when it does",
                        k.id(i)
                    ),
                )
            })?,
        };
        // At rest, fhc = W·Wᵀ·(P − c) + c = P: the key shows the world-space solid texture.
        keys[i].fhc = FhcMap::from_affine(world_from_texture, position);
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
    let surface = compile_surface(&file.textures, &file.surface, &key_textures, particle_keys, at)?;
    let texture_defs = file.textures;
    let r = &file.render;
    let mut render = RenderSettings::default();
    for (name, v, slot) in [("width", r.width, &mut render.width), ("height", r.height, &mut render.height)] {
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
    let raytrace = render.renderer == RendererKind::Raytrace;
    if let Some(n) = r.samples {
        let kind = render.renderer;
        if !kind.supports_samples(n) {
            return Err(at(
                "render.samples",
                match kind {
                    RendererKind::Raytrace => {
                        format!("expected {} sub-samples per pixel, found {n}", kind.describe_samples())
                    }
                    RendererKind::Raster => format!(
                        "expected one of {} sub-samples per pixel (the ray tracer, `renderer = \"raytrace\"`, also takes {}), found {n}",
                        kind.describe_samples(),
                        trace_only_samples()
                    ),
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
        return Err(at("render.cell", "`cell` sets the rasterizer's mesh; the ray tracer uses none".into()));
    }
    render.shadows = r.shadows.unwrap_or(false);
    render.aa_threshold = r.aa_threshold.map(|a| a.0 as f32);
    render.texture_filter = r.texture_filter.unwrap_or_default();
    render.cell = r.cell.map(|c| c.0);
    let scene = Scene {
        model: Model { keys, magic: file.magic.0, texture_space: file.texture_space },
        camera,
        lighting,
        background,
        surface,
        render,
        texture_defs,
        framing: None,
    };
    Ok((scene, defer && particle_keys > 0))
}

/// The sample counts only the ray tracer takes, in words (`9, 25, 36 and 49`).
fn trace_only_samples() -> String {
    let only: Vec<String> = RendererKind::Raytrace
        .supported_samples()
        .iter()
        .filter(|&&n| !RendererKind::Raster.supports_samples(n))
        .map(u32::to_string)
        .collect();
    let (last, rest) = only.split_last().expect("the ray tracer takes more sample counts");
    format!("{} and {last}", rest.join(", "))
}

/// Compile `[textures]` and `[surface]` into a [`Surface`].
fn compile_surface(
    defs: &BTreeMap<String, TextureDef>,
    spec: &SurfaceSpec,
    key_textures: &[Option<TextureRef>],
    particle_keys: usize,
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
    let mut key_colors = Vec::with_capacity(key_textures.len() + particle_keys);
    for (i, t) in key_textures.iter().enumerate() {
        key_colors.push(match t {
            Some(t) => {
                if spec.blend != BlendMode::Colours {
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
    key_colors.resize(key_textures.len() + particle_keys, color);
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
