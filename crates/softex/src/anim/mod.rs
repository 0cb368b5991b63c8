//! Animation: scenes as functions of time.
//!
//! An [`Animation`] is a scene file read once; [`Animation::scene_at`] gives the [`Scene`] at
//! any time. The scene at time `t` is built in this order (docs/animation.md):
//!
//! 1. every `[[track]]`, in file order, writes its value at `t` into the scene document (a
//!    procedural track reads the value the earlier tracks left there);
//! 2. the document is read as a scene file, with `t` and the `[params]` visible to `fhc`;
//! 3. `[[morph]]`s replace the key set by the in-between of the keys before them and theirs;
//! 4. `[[texture_morph]]`s in-between textures;
//! 5. `[[group]]`s move their keys as rigid bodies;
//! 6. `fhc = "rest"` maps are set from the keys' poses at `rest_time`.
//!
//! A scene that animates nothing is read once and is the same at every time.

mod morph;
mod path;
mod track;

use std::sync::Arc;

use serde_json::Value;

use crate::math::suggest::did_you_mean;
use crate::math::Aabb;
use crate::model::{rest_poses, Kernel, Key, RestPoses};
use crate::scene::Scene;
use crate::spec::anim::TrackValue;
use crate::spec::file::SceneFile;
use crate::spec::key::{with_constants, KeyDef, Keys};
use crate::spec::particles::{open_all, NoFiles, ParticleSource, ParticlesSpec, SceneFiles};
use crate::spec::{self, SceneError, SceneSyntax, DEFAULT_SCENE_NAME, DEFAULT_SCENE_TOML};
use track::Track;

/// Default frames per second.
pub const DEFAULT_FPS: f64 = 24.0;

/// Default length of an animated scene that gives no `duration`, seconds.
pub const DEFAULT_DURATION: f64 = 2.0;

/// Most frames one animation may have (at its own or a requested frame rate).
pub const MAX_FRAMES: u64 = 1_000_000;

/// How many frame times [`Animation::parse`] builds to check the animation (besides every
/// keyframe and span boundary).
const CHECKED_FRAMES: u64 = 48;

/// The built-in default animation: two droplets splitting, sliced texture following the keys.
pub const DEFAULT_ANIMATION_TOML: &str = include_str!("default.toml");

/// Length and frame rate of an animation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Length in seconds (0 for a still).
    pub duration: f64,
    /// Frames per second.
    pub fps: f64,
}

impl Timing {
    /// Number of frames at `fps`: `round(duration·fps)`, at least 1. Frame `k` shows time
    /// `k / fps`, so a 2 s animation at 24 fps has frames 0 to 47 and does not repeat its
    /// first frame at the end (it loops cleanly).
    #[must_use]
    pub fn frame_count(&self, fps: f64) -> u64 {
        ((self.duration * fps).round() as u64).clamp(1, MAX_FRAMES)
    }

    /// [`frame_count`](Self::frame_count) at `fps`, or why an animation cannot be made at that
    /// rate: `fps` not a finite number > 0, or more than [`MAX_FRAMES`] frames. Every front end
    /// asks this one question (`check` for the scene's rate, `animate` for the rate it renders
    /// at), so that `check` accepts exactly what `animate` does.
    ///
    /// # Errors
    /// The message, e.g. "100000 s at 1000 fps is 100000000 frames; an animation has at most
    /// 1000000".
    pub fn frames(&self, fps: f64) -> Result<u64, String> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(format!(
                "the frame rate must be a finite number of frames per second > 0, got {fps}"
            ));
        }
        let exact = (self.duration * fps).round();
        if exact > MAX_FRAMES as f64 {
            return Err(format!(
                "{} s at {fps} fps is {exact} frames; an animation has at most {MAX_FRAMES}",
                self.duration
            ));
        }
        Ok(self.frame_count(fps))
    }

    /// The time of frame `k` at `fps`.
    #[must_use]
    pub fn frame_time(k: u64, fps: f64) -> f64 {
        k as f64 / fps
    }
}

/// A scene file read once, giving the scene at any time.
#[derive(Debug, Clone)]
pub struct Animation {
    source: Arc<Source>,
    /// The `[[particles]]` sections' files, read.
    particles: Arc<Vec<ParticleSource>>,
    timing: Timing,
    rest_time: f64,
    kind: Kind,
    framing: Option<Aabb>,
}

#[derive(Debug)]
struct Source {
    text: String,
    origin: String,
    syntax: SceneSyntax,
}

#[derive(Debug, Clone)]
enum Kind {
    /// Nothing changes with time.
    Still(Box<Scene>),
    /// The scene document and what changes in it.
    Animated { doc: Arc<Value>, tracks: Vec<Track>, rest: Option<Arc<RestPoses>> },
}

impl Animation {
    /// Parse and validate `src` (TOML or JSON); `origin` names it in error messages.
    ///
    /// Every error is located in `src`: file, line, column and the field's path. An animated
    /// scene is also built at every keyframe and span boundary and at up to 48 frame times, so
    /// that a track that makes the scene invalid (a radius through 0) is reported here, with
    /// the time.
    ///
    /// A scene with `[[particles]]` needs [`Animation::parse_with`] and a front end that reads
    /// files; here every particle file is an error.
    pub fn parse(src: &str, origin: &str, syntax: SceneSyntax) -> Result<Animation, SceneError> {
        Animation::parse_with(src, origin, syntax, Arc::new(NoFiles))
    }

    /// [`Animation::parse`], with `files` reading the particle files the scene names
    /// (`[[particles]]`): each is read once here, and a sequence's frames again as
    /// [`Animation::scene_at`] needs them. A sequence of `n` frames makes the scene animated,
    /// `duration = n / fps` unless the file gives one.
    pub fn parse_with(
        src: &str,
        origin: &str,
        syntax: SceneSyntax,
        files: Arc<dyn SceneFiles>,
    ) -> Result<Animation, SceneError> {
        let source = Arc::new(Source { text: src.to_string(), origin: origin.to_string(), syntax });
        let at = |path: &str, message: String| spec::error_at(src, origin, syntax, path, &message);
        // A first, lenient read for the parameter names, which `fhc` expressions need while
        // the strict read runs. If it fails, the strict read reports why.
        // Only a source that spells `params` (or escapes a quoted key) can declare any, so the
        // others skip that read, a whole second parse (a tenth of a 2000-key render's time),
        // until animation tracks need the document.
        let pre = (src.contains("params") || src.contains('\\')).then(|| to_document(src, syntax)).flatten();
        let params = pre.as_ref().map(read_params).unwrap_or_default();
        for (name, _) in &params {
            check_param_name(name).map_err(|m| at(&format!("params.{name}"), m))?;
        }
        let file = with_constants(constants(0.0, &params), || spec::read(src, origin, syntax))?;
        check_spans(&file, &at)?;
        let particles =
            Arc::new(open_all(&file.particles, &files, &|i, m| at(&format!("particles[{i}].file"), m))?);
        let sequence = particles.iter().map(ParticleSource::frames).max().unwrap_or(1);
        let all_keys = || file.keys.0.iter().chain(file.morphs.iter().flat_map(|m| m.keys.0.iter()));
        let uses_time = all_keys().any(|k| k.uses_time);
        let has_rest = all_keys().any(|k| k.rest);
        let animated = !(file.tracks.is_empty() && file.morphs.is_empty() && file.texture_morphs.is_empty())
            || uses_time
            || sequence > 1;
        let fps = file.fps.map_or(DEFAULT_FPS, |f| f.0);
        let rest_time = file.rest_time.map_or(0.0, |r| r.0);
        if !animated {
            let duration = file.duration.map_or(0.0, |d| d.0);
            let still = spec::build(file, &at, None, &|specs, kernel, keys| {
                append_particles(specs, kernel, &particles, 0, keys, &at)
            })?;
            return Ok(Animation {
                source,
                particles,
                timing: Timing { duration, fps },
                rest_time,
                kind: Kind::Still(Box::new(still)),
                framing: None,
            });
        }
        let default_duration = if sequence > 1 { sequence as f64 / fps } else { DEFAULT_DURATION };
        let duration = file.duration.map_or(default_duration, |d| d.0);
        let doc = pre
            .or_else(|| to_document(src, syntax))
            .expect("a scene that parsed strictly also parses leniently");
        let mut tracks = Vec::with_capacity(file.tracks.len());
        for (i, spec) in file.tracks.iter().enumerate() {
            let here = format!("track[{i}]");
            let p = path::Path::parse(&spec.target).map_err(|m| at(&format!("{here}.target"), m))?;
            let target = p.resolve(&doc).map_err(|m| at(&format!("{here}.target"), m))?;
            check_target(&target).map_err(|m| at(&format!("{here}.target"), m))?;
            let base = match target.get(&doc) {
                None => None,
                Some(v) => Some(TrackValue::from_json(v).ok_or_else(|| {
                    at(&format!("{here}.target"), format!("`{target}` holds {}, which a track cannot animate (tracks animate numbers, arrays of numbers and colours)", describe(v)))
                })?),
            };
            let t = Track::compile(spec, target, base.as_ref()).map_err(|(field, m)| {
                at(&if field.is_empty() { here.clone() } else { format!("{here}.{field}") }, m)
            })?;
            tracks.push(t);
        }
        let mut anim = Animation {
            source,
            particles,
            timing: Timing { duration, fps },
            rest_time,
            kind: Kind::Animated { doc: Arc::new(doc), tracks, rest: None },
            framing: None,
        };
        if has_rest {
            let rest_scene = anim.build(rest_time, None)?;
            let poses = rest_poses(&rest_scene.model.keys);
            if let Kind::Animated { rest, .. } = &mut anim.kind {
                *rest = Some(Arc::new(poses));
            }
        }
        // Build the scene at every time where something starts or stops, and at frames.
        let mut times = vec![0.0, duration, rest_time];
        if let Kind::Animated { tracks, .. } = &anim.kind {
            times.extend(tracks.iter().flat_map(Track::key_times));
        }
        times.extend(file.morphs.iter().flat_map(|m| [m.start.0, m.end.0]));
        times.extend(file.texture_morphs.iter().flat_map(|m| [m.start.0, m.end.0]));
        let frames = anim.timing.frame_count(fps);
        let step = frames.div_ceil(CHECKED_FRAMES).max(1);
        times.extend((0..frames).step_by(step as usize).map(|k| Timing::frame_time(k, fps)));
        times.sort_by(f64::total_cmp);
        times.dedup();
        let mut bounds = Aabb::EMPTY;
        let mut has_camera = false;
        for &t in &times {
            let s = anim.scene_at(t)?;
            has_camera |= s.camera.is_some();
            if (0.0..=duration).contains(&t) {
                bounds = bounds.union(&s.model.surface_bounds());
            }
        }
        if !has_camera && bounds.min.x <= bounds.max.x {
            anim.framing = Some(bounds);
        }
        Ok(anim)
    }

    /// Parse TOML.
    pub fn from_toml_str(src: &str, origin: &str) -> Result<Animation, SceneError> {
        Animation::parse(src, origin, SceneSyntax::Toml)
    }

    /// Parse JSON.
    pub fn from_json_str(src: &str, origin: &str) -> Result<Animation, SceneError> {
        Animation::parse(src, origin, SceneSyntax::Json)
    }

    /// The built-in default animation ([`DEFAULT_ANIMATION_TOML`]).
    #[must_use]
    pub fn default_animation() -> Animation {
        Animation::from_toml_str(DEFAULT_ANIMATION_TOML, DEFAULT_SCENE_NAME)
            .expect("the default animation is valid")
    }

    /// Length and frame rate from the scene file (`duration` defaults to 2 s for an animated
    /// scene, 0 for a still; `fps` to 24).
    #[must_use]
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// The scene time whose poses define `fhc = "rest"` maps.
    #[must_use]
    pub fn rest_time(&self) -> f64 {
        self.rest_time
    }

    /// Whether anything changes with time.
    #[must_use]
    pub fn is_animated(&self) -> bool {
        matches!(self.kind, Kind::Animated { .. })
    }

    /// The scene at time `t` (seconds). Times outside `[0, duration]` are allowed: tracks
    /// hold their first and last values, morphs their end states.
    ///
    /// Without a `[camera]`, the default camera frames the surfaces of the whole animation
    /// (as checked at parse time), so it does not jump from frame to frame.
    ///
    /// An error names the time and the track or field at fault.
    pub fn scene_at(&self, t: f64) -> Result<Scene, SceneError> {
        let mut scene = match &self.kind {
            Kind::Still(s) => (**s).clone(),
            Kind::Animated { rest, .. } => self.build(t, rest.as_deref())?,
        };
        if scene.camera.is_none() {
            scene.framing = self.framing;
        }
        Ok(scene)
    }

    /// [`Animation::scene_at`], consuming the animation: a still scene is moved out, not
    /// copied (a million particle keys are then held once).
    pub fn into_scene_at(self, t: f64) -> Result<Scene, SceneError> {
        if let Kind::Still(s) = self.kind {
            let mut scene = *s;
            if scene.camera.is_none() {
                scene.framing = self.framing;
            }
            return Ok(scene);
        }
        self.scene_at(t)
    }

    /// Steps 1–6 of the module documentation.
    fn build(&self, t: f64, rest: Option<&RestPoses>) -> Result<Scene, SceneError> {
        let Kind::Animated { doc, tracks, .. } = &self.kind else {
            unreachable!("only animated scenes are built")
        };
        let src = &self.source;
        let at = |path: &str, message: String| -> SceneError {
            // Blame the track that wrote the offending value, if one did.
            let by_track = tracks.iter().position(|tr| {
                let p = tr.target.to_string();
                path == p || path.starts_with(&format!("{p}.")) || path.starts_with(&format!("{p}["))
            });
            match by_track {
                // A typo in the target's last field (which may be absent from the file) shows
                // as an unknown field of the value the track set: blame the target itself.
                Some(i) if message.starts_with("unknown field `") => spec::error_at(
                    &src.text,
                    &src.origin,
                    src.syntax,
                    &format!("track[{i}].target"),
                    &format!("`{path}`: {message}"),
                ),
                Some(i) => spec::error_at(
                    &src.text,
                    &src.origin,
                    src.syntax,
                    &format!("track[{i}]"),
                    &format!("at t = {t} s, `{path}` (set by this track): {message}"),
                ),
                None => spec::error_at(
                    &src.text,
                    &src.origin,
                    src.syntax,
                    path,
                    &format!("at t = {t} s: {message}"),
                ),
            }
        };
        let mut d = (**doc).clone();
        for tr in tracks {
            let base = tr.target.get(&d).and_then(TrackValue::from_json);
            let v = tr.value_at(t, base.as_ref());
            tr.target.set(&mut d, v.to_json()).map_err(|m| at(&tr.target.to_string(), m))?;
        }
        let params = read_params(&d);
        let mut file: SceneFile =
            with_constants(constants(t, &params), || serde_path_to_error::deserialize(&d)).map_err(|e| {
                let msg = e.inner().to_string();
                at(&e.path().to_string(), msg)
            })?;
        // Shape in-betweening: the keys after the last morph that has begun.
        let kernel = file.kernel;
        let mut keys = std::mem::take(&mut file.keys.0);
        for (i, m) in file.morphs.iter_mut().enumerate() {
            let (start, end) = (m.start.0, m.end.0);
            if t < start {
                break;
            }
            if t >= end {
                keys = std::mem::take(&mut m.keys.0);
                continue;
            }
            let s = m.easing.progress(t, start, end);
            keys =
                morph::blend_keys(&keys, &m.keys.0, kernel, s).map_err(|e| at(&format!("morph[{i}]"), e))?;
            break;
        }
        file.keys = Keys(keys);
        // Frame k of a particle sequence shows from k/fps until (k + 1)/fps.
        let frame = (t * self.timing.fps + 1e-9).floor().max(0.0) as usize;
        for (i, m) in file.texture_morphs.iter().enumerate() {
            let s = m.easing.progress(t, m.start.0, m.end.0);
            morph::morph_texture(&mut file.textures, m, s)
                .map_err(|e| at(&format!("texture_morph[{i}]"), format!("{}: {}", e.path, e.message)))?;
        }
        spec::build(file, &at, rest, &|specs, kernel, keys| {
            append_particles(specs, kernel, &self.particles, frame, keys, &at)
        })
    }
}

/// Append the keys of frame `frame` of every `[[particles]]` section (`specs`, read as
/// `sources`) to `keys`; `kernel` is the scene's.
fn append_particles(
    specs: &[ParticlesSpec],
    kernel: Kernel,
    sources: &[ParticleSource],
    frame: usize,
    keys: &mut Vec<Key>,
    at: &dyn Fn(&str, String) -> SceneError,
) -> Result<(), SceneError> {
    for (i, (spec, src)) in specs.iter().zip(sources).enumerate() {
        src.append_keys(spec, frame, kernel, keys).map_err(|m| at(&format!("particles[{i}].file"), m))?;
    }
    Ok(())
}

/// Parse and validate a scene (TOML or JSON); an animated scene as it is at time 0. Every
/// error is located in `src`; `origin` names it (usually the file name).
pub fn parse_scene(src: &str, origin: &str, syntax: SceneSyntax) -> Result<Scene, SceneError> {
    Animation::parse(src, origin, syntax)?.scene_at(0.0)
}

/// Reading scenes. (These live here, above the scene-file layer, so that [`Scene`] itself
/// stays plain data.)
impl Scene {
    /// Parse and validate `src` ([`parse_scene`]): an animated scene at time 0; see
    /// [`Animation`] for other times.
    pub fn parse(src: &str, origin: &str, syntax: SceneSyntax) -> Result<Scene, SceneError> {
        parse_scene(src, origin, syntax)
    }

    /// Parse TOML.
    pub fn from_toml_str(src: &str, origin: &str) -> Result<Scene, SceneError> {
        parse_scene(src, origin, SceneSyntax::Toml)
    }

    /// Parse JSON.
    pub fn from_json_str(src: &str, origin: &str) -> Result<Scene, SceneError> {
        parse_scene(src, origin, SceneSyntax::Json)
    }

    /// The built-in default scene ([`DEFAULT_SCENE_TOML`]).
    #[must_use]
    pub fn default_scene() -> Scene {
        Scene::from_toml_str(DEFAULT_SCENE_TOML, DEFAULT_SCENE_NAME).expect("the default scene is valid")
    }
}

/// The scene as a JSON value (TOML converted), or `None` if it does not parse.
fn to_document(src: &str, syntax: SceneSyntax) -> Option<Value> {
    match syntax {
        SceneSyntax::Json => serde_json::from_str(src).ok(),
        SceneSyntax::Toml => {
            toml::from_str::<toml::Value>(src).ok().and_then(|v| serde_json::to_value(v).ok())
        }
    }
}

/// The `[params]` numbers of a document (others are reported by the strict read).
fn read_params(doc: &Value) -> Vec<(String, f64)> {
    doc.get("params")
        .and_then(Value::as_object)
        .map(|m| m.iter().filter_map(|(k, v)| v.as_f64().map(|x| (k.clone(), x))).collect())
        .unwrap_or_default()
}

/// The constants `fhc` expressions see besides `R`.
fn constants(t: f64, params: &[(String, f64)]) -> Vec<(String, f64)> {
    let mut c = vec![("t".to_string(), t)];
    c.extend(params.iter().cloned());
    c
}

fn check_param_name(name: &str) -> Result<(), String> {
    let reserved = ["R", "t"];
    if reserved.contains(&name) || crate::texspace::Expr::parse("0", &[(name, 0.0)]).is_err() {
        return Err(format!(
            "`{name}` cannot name a parameter: names are letters, digits and `_`, not starting with a \
             digit, and not x, y, z, R, t, pi, tau, e or a function name"
        ));
    }
    Ok(())
}

/// Tracks animate the scene, not the animation itself.
fn check_target(target: &path::DocPath) -> Result<(), String> {
    use path::Step;
    match target.0.as_slice() {
        [Step::Field(f), ..]
            if ["track", "duration", "fps", "rest_time", "texture_morph"].contains(&f.as_str()) =>
        {
            Err(format!("`{target}` belongs to the animation itself; tracks animate the scene"))
        }
        [Step::Field(f), Step::Index(_), Step::Field(g), ..] if f == "morph" && g != "key" => {
            Err(format!("`{target}`: a track may animate a morph's keys (`morph[i].key...`), not its timing"))
        }
        [Step::Field(f), Step::Index(_), Step::Field(g)] if f == "key" && g == "name" => {
            Err("key names are not animated".into())
        }
        _ => Ok(()),
    }
}

fn describe(v: &Value) -> &'static str {
    match v {
        Value::Null => "nothing",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "a table",
    }
}

/// Morph and texture-morph spans, group members.
fn check_spans(file: &SceneFile, at: &dyn Fn(&str, String) -> SceneError) -> Result<(), SceneError> {
    let mut prev_end = f64::NEG_INFINITY;
    for (i, m) in file.morphs.iter().enumerate() {
        if m.end.0 <= m.start.0 {
            return Err(at(
                &format!("morph[{i}].end"),
                format!("`end` ({}) must be after `start` ({})", m.end.0, m.start.0),
            ));
        }
        if m.start.0 < prev_end {
            return Err(at(
                &format!("morph[{i}].start"),
                format!("morphs run one after another: this one starts at {} s, before the previous one ends at {prev_end} s", m.start.0),
            ));
        }
        prev_end = m.end.0;
    }
    for (i, m) in file.texture_morphs.iter().enumerate() {
        if !file.textures.contains_key(&m.texture) {
            return Err(at(&format!("texture_morph[{i}].texture"), unknown_texture(&m.texture, file)));
        }
        if let crate::texture::TextureRef::Name(n) = &m.to {
            if !file.textures.contains_key(n) {
                return Err(at(&format!("texture_morph[{i}].to"), unknown_texture(n, file)));
            }
        }
        if m.end.0 <= m.start.0 {
            return Err(at(
                &format!("texture_morph[{i}].end"),
                format!("`end` ({}) must be after `start` ({})", m.end.0, m.start.0),
            ));
        }
    }
    let names = |keys: &[KeyDef]| -> Vec<String> { keys.iter().filter_map(|k| k.key.name.clone()).collect() };
    let mut known = names(&file.keys.0);
    for m in &file.morphs {
        known.extend(names(&m.keys.0));
    }
    let mut group_names: Vec<&str> = Vec::new();
    for (i, g) in file.groups.iter().enumerate() {
        if let Some(n) = &g.name {
            if group_names.contains(&n.as_str()) {
                return Err(at(&format!("group[{i}].name"), format!("another group is already named `{n}`")));
            }
            group_names.push(n);
        }
        for (j, k) in g.keys.iter().flatten().enumerate() {
            if !known.contains(k) {
                let hint = did_you_mean(k, known.iter().map(String::as_str));
                return Err(at(&format!("group[{i}].keys[{j}]"), format!("no key is named `{k}`{hint}")));
            }
        }
    }
    Ok(())
}

fn unknown_texture(name: &str, file: &SceneFile) -> String {
    let known: Vec<String> = file.textures.keys().cloned().collect();
    format!(
        "no texture is named `{name}` in [textures]{}",
        did_you_mean(name, known.iter().map(String::as_str))
    )
}
