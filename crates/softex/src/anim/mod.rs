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
use crate::model::{rest_poses, Field, FieldBuilder, Kernel, Model, RestPoses};
use crate::scene::Scene;
use crate::spec::anim::TrackValue;
use crate::spec::file::SceneFile;
use crate::spec::key::{with_constants, KeyDef, Keys};
use crate::spec::particles::{open_all, KeySink, NoFiles, ParticleSource, ParticlesSpec, SceneFiles};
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
    /// Nothing changes with time. With `Some(particles)` (the `[[particles]]` sections and the
    /// scene's kernel) the scene's keys leave out the particles': they were checked at parse
    /// time and are made again as each scene or field needs them ([`Animation::into_field_at`]
    /// never holds them as [`Key`](crate::Key)s).
    Still(Box<Scene>, Option<StillParticles>),
    /// The scene document and what changes in it; `split` when the keys that change are few.
    Animated { doc: Arc<Value>, tracks: Vec<Track>, rest: Option<Arc<RestPoses>>, split: Option<Arc<Split>> },
}

/// A still scene's `[[particles]]` sections and its kernel.
type StillParticles = (Arc<Vec<ParticlesSpec>>, Kernel);

/// An animated scene whose tracks write into a few keys at most (and anywhere outside `key`
/// but `params`, which every key's `fhc` may read): the other keys are read once, at parse
/// time, and each time's scene reads again only the rest of the document and the keys that can
/// change. Without it, one track on a 200 000-key scene read all 200 000 keys again at each of
/// the ~50 times [`Animation::parse`] checks (issue 18, item 10: `check` 30× slower).
#[derive(Debug)]
struct Split {
    /// The document without its `key` array.
    rest: Value,
    /// Every key as the strict read made it; the untracked ones are the same at every time.
    keys: Vec<KeyDef>,
    /// The keys read again at each time: index and its table in the document. Those a track
    /// writes into and those whose `fhc` uses `t`.
    live: Vec<(usize, Value)>,
    /// For each track, in order: where in `live` it writes and its path inside that key, or
    /// `None` for a track that writes into `rest`.
    routes: Vec<Option<(usize, path::DocPath)>>,
    /// The surface bounds of the untracked keys, when checking a time needs only the live
    /// keys (see [`Split::checks_live_only`]).
    fixed_bounds: Option<Aabb>,
}

impl Split {
    /// The split of `doc` for `tracks`, taking `keys` (the strict read's) if it applies.
    fn new(doc: &Value, tracks: &[Track], keys: &mut Vec<KeyDef>) -> Option<Split> {
        use path::Step;
        #[cfg(test)]
        if tests::WHOLE.with(std::cell::Cell::get) {
            return None;
        }
        let table = doc.as_object()?;
        let key_docs = table.get("key")?.as_array()?;
        if key_docs.len() != keys.len() {
            return None;
        }
        let mut live: Vec<usize> =
            keys.iter().enumerate().filter(|(_, k)| k.uses_time).map(|(i, _)| i).collect();
        let mut targets = Vec::with_capacity(tracks.len());
        for tr in tracks {
            targets.push(match tr.target.0.as_slice() {
                [Step::Field(f), ..] if f == "params" => return None,
                [Step::Field(f), Step::Index(i), inner @ ..] if f == "key" && !inner.is_empty() => {
                    live.push(*i);
                    Some((*i, path::DocPath(inner.to_vec())))
                }
                [Step::Field(f), ..] if f == "key" => return None,
                _ => None,
            });
        }
        live.sort_unstable();
        live.dedup();
        let routes = targets
            .into_iter()
            .map(|t| t.map(|(i, inner)| (live.binary_search(&i).expect("listed above"), inner)))
            .collect();
        let mut rest = table.clone();
        let key_docs =
            rest.remove("key").and_then(|v| if let Value::Array(a) = v { Some(a) } else { None })?;
        let live = live.into_iter().map(|i| (i, key_docs[i].clone())).collect();
        Some(Split {
            rest: Value::Object(rest),
            keys: std::mem::take(keys),
            live,
            routes,
            fixed_bounds: None,
        })
    }

    /// Set [`Split::fixed_bounds`] if checking a time needs only the live keys: nothing moves
    /// or replaces the untracked keys (no groups, morphs, rest maps or particles), the iso-value
    /// that bounds them is not animated, and at least one of them bounds the surface (else the
    /// bounds fall back to every key's). An untracked key is then valid at every time if it is
    /// at one, and its surface bounds are the same at every time.
    fn checks_live_only(&mut self, file: &SceneFile, tracks: &[Track], has_rest: bool) {
        use path::Step;
        let moved =
            !file.groups.is_empty() || !file.morphs.is_empty() || !file.particles.is_empty() || has_rest;
        let magic =
            tracks.iter().any(|tr| matches!(tr.target.0.first(), Some(Step::Field(f)) if f == "magic"));
        if moved || magic {
            return;
        }
        let live: Vec<usize> = self.live.iter().map(|(i, _)| *i).collect();
        let keys: Vec<crate::model::Key> = (self.keys.iter().enumerate())
            .filter(|(i, d)| d.key.strength > 0.0 && live.binary_search(i).is_err())
            .map(|(_, d)| crate::model::Key { kernel: d.kernel.unwrap_or(file.kernel), ..d.key.clone() })
            .collect();
        if !keys.is_empty() {
            let model = crate::model::Model { keys, magic: file.magic.0, texture_space: file.texture_space };
            self.fixed_bounds = Some(model.surface_bounds());
        }
    }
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
        let mut file = with_constants(constants(0.0, &params), || spec::read(src, origin, syntax))?;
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
            let specs = Arc::new(std::mem::take(&mut file.particles));
            let kernel = file.kernel;
            let (still, deferred) = spec::build(
                file,
                &at,
                None,
                &|kernel, keys| append_particles(&specs, kernel, &particles, 0, keys, &at),
                false,
            )?;
            return Ok(Animation {
                source,
                particles,
                timing: Timing { duration, fps },
                rest_time,
                kind: Kind::Still(Box::new(still), deferred.then_some((specs, kernel))),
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
            kind: Kind::Animated {
                split: Split::new(&doc, &tracks, &mut file.keys.0).map(|mut s| {
                    s.checks_live_only(&file, &tracks, has_rest);
                    Arc::new(s)
                }),
                doc: Arc::new(doc),
                tracks,
                rest: None,
            },
            framing: None,
        };
        if has_rest {
            let rest_scene = anim.build(rest_time, None, false)?;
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
        let fixed = match &anim.kind {
            Kind::Animated { split: Some(s), .. } => s.fixed_bounds,
            _ => None,
        };
        for (n, &t) in times.iter().enumerate() {
            // The first time builds the whole scene; with fixed bounds, the others need only
            // the live keys (the untracked ones were valid then and are the same now).
            let (camera, b) = match fixed {
                Some(fixed) if n > 0 => {
                    let s = anim.build(t, None, true)?;
                    let (magic, texture_space) = (s.model.magic, s.model.texture_space);
                    let live = s.model.keys.iter().filter(|k| k.strength > 0.0).fold(fixed, |b, k| {
                        let one = crate::model::Model { keys: vec![k.clone()], magic, texture_space };
                        b.union(&one.surface_bounds())
                    });
                    (s.camera.is_some(), live)
                }
                _ => {
                    let s = anim.scene_at(t)?;
                    (s.camera.is_some(), s.model.surface_bounds())
                }
            };
            has_camera |= camera;
            if (0.0..=duration).contains(&t) {
                bounds = bounds.union(&b);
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
            Kind::Still(s, deferred) => {
                let mut scene = (**s).clone();
                still_particles(&self.source, &self.particles, deferred.as_ref(), &mut scene.model.keys)?;
                scene
            }
            Kind::Animated { rest, .. } => self.build(t, rest.as_deref(), false)?,
        };
        if scene.camera.is_none() {
            scene.framing = self.framing;
        }
        Ok(scene)
    }

    /// [`Animation::scene_at`], consuming the animation: a still scene is moved out, not
    /// copied (a million particle keys are then held once).
    pub fn into_scene_at(self, t: f64) -> Result<Scene, SceneError> {
        let Animation { source, particles, kind: Kind::Still(s, deferred), framing, .. } = self else {
            return self.scene_at(t);
        };
        let mut scene = *s;
        still_particles(&source, &particles, deferred.as_ref(), &mut scene.model.keys)?;
        if scene.camera.is_none() {
            scene.framing = framing;
        }
        Ok(scene)
    }

    /// [`Animation::into_scene_at`] with the scene's keys compiled ([`Model::into_field`]):
    /// the same field, and the scene with its keys moved into it (`model.keys` is left
    /// empty). A still scene's particle keys are compiled one at a time as they are made, so
    /// that a million of them are never held as [`Key`](crate::Key)s (a third of a kilobyte each) at once.
    pub fn into_field_at(self, t: f64) -> Result<(Scene, Field), SceneError> {
        let Animation { source, particles, kind: Kind::Still(s, deferred), framing, .. } = self else {
            let mut scene = self.into_scene_at(t)?;
            let keys = std::mem::take(&mut scene.model.keys);
            let field = Model { keys, ..scene.model.clone() }.into_field();
            return Ok((scene, field));
        };
        let mut scene = *s;
        let written = std::mem::take(&mut scene.model.keys);
        let mut field = FieldBuilder::new(scene.model.magic, scene.model.texture_space, written.len());
        for k in written {
            field.push(&k);
        }
        still_particles(&source, &particles, deferred.as_ref(), &mut field)?;
        if scene.camera.is_none() {
            scene.framing = framing;
        }
        Ok((scene, field.finish()))
    }

    /// Steps 1–6 of the module documentation. `live_only` (for [`Split::fixed_bounds`]
    /// scenes): the scene holds only the live keys, its errors still name them by their index
    /// in the file.
    fn build(&self, t: f64, rest: Option<&RestPoses>, live_only: bool) -> Result<Scene, SceneError> {
        let Kind::Animated { doc, tracks, split, .. } = &self.kind else {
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
        let split = split.as_deref();
        let (mut d, mut live) = match split {
            Some(s) => (s.rest.clone(), s.live.clone()),
            None => ((**doc).clone(), Vec::new()),
        };
        for (j, tr) in tracks.iter().enumerate() {
            let (target, v) = match split.and_then(|s| s.routes[j].as_ref()) {
                Some((k, inner)) => (inner, &mut live[*k].1),
                None => (&tr.target, &mut d),
            };
            let base = target.get(v).and_then(TrackValue::from_json);
            let value = tr.value_at(t, base.as_ref());
            target.set(v, value.to_json()).map_err(|m| at(&tr.target.to_string(), m))?;
        }
        let params = read_params(&d);
        let mut file: SceneFile =
            with_constants(constants(t, &params), || serde_path_to_error::deserialize(&d)).map_err(|e| {
                let msg = e.inner().to_string();
                at(&e.path().to_string(), msg)
            })?;
        if let Some(s) = split {
            // The untracked keys as read once; the live ones read again, with the paths a whole
            // document's read gives (`key[i].radius`).
            let mut keys = if live_only { Vec::with_capacity(live.len()) } else { s.keys.clone() };
            for (i, v) in &live {
                let k = with_constants(constants(t, &params), || serde_path_to_error::deserialize(v))
                    .map_err(|e| {
                        let inner = e.path().to_string();
                        let path =
                            if inner == "." { format!("key[{i}]") } else { format!("key[{i}].{inner}") };
                        at(&path, e.inner().to_string())
                    })?;
                if live_only {
                    keys.push(k);
                } else {
                    keys[*i] = k;
                }
            }
            file.keys = Keys(keys);
        }
        let live_index: Vec<usize> =
            if live_only { live.iter().map(|(i, _)| *i).collect() } else { Vec::new() };
        // In a live-only scene, key j is the file's key live_index[j].
        let at = |path: &str, message: String| -> SceneError {
            let renamed = path.strip_prefix("key[").and_then(|rest| {
                let close = rest.find(']')?;
                let i = live_index.get(rest[..close].parse::<usize>().ok()?)?;
                Some(format!("key[{i}]{}", &rest[close + 1..]))
            });
            at(renamed.as_deref().unwrap_or(path), message)
        };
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
        let specs = std::mem::take(&mut file.particles);
        let (scene, _) = spec::build(
            file,
            &at,
            rest,
            &|kernel, keys| append_particles(&specs, kernel, &self.particles, frame, keys, &at),
            true,
        )?;
        Ok(scene)
    }
}

/// A still scene's particle keys (`deferred`, where its keys leave them out, read as
/// `sources`), handed to `keys`. They were checked at parse time; these are the same keys again.
fn still_particles(
    src: &Source,
    sources: &[ParticleSource],
    deferred: Option<&StillParticles>,
    keys: &mut dyn KeySink,
) -> Result<(), SceneError> {
    let Some((specs, kernel)) = deferred else { return Ok(()) };
    let at = |path: &str, message: String| spec::error_at(&src.text, &src.origin, src.syntax, path, &message);
    append_particles(specs, *kernel, sources, 0, keys, &at)
}

/// Append the keys of frame `frame` of every `[[particles]]` section (`specs`, read as
/// `sources`) to `keys`; `kernel` is the scene's.
fn append_particles(
    specs: &[ParticlesSpec],
    kernel: Kernel,
    sources: &[ParticleSource],
    frame: usize,
    keys: &mut dyn KeySink,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::key::KEYS_READ;

    thread_local! {
        /// Read every time's scene from the whole document (the path before the split).
        pub(super) static WHOLE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }

    fn keys_read<T>(f: impl FnOnce() -> T) -> (T, usize) {
        let before = KEYS_READ.with(std::cell::Cell::get);
        let out = f();
        (out, KEYS_READ.with(std::cell::Cell::get) - before)
    }

    /// A scene as text, without the texture library's compile number (new at every compile).
    fn shown(scene: &Scene) -> String {
        let s = format!("{scene:?}");
        let at = s.find("uid: ").expect("a texture library") + 5;
        let end = at + s[at..].find(|c: char| !c.is_ascii_digit()).unwrap_or(0);
        format!("{}{}", &s[..at], &s[end..])
    }

    fn grid(n: usize) -> String {
        (0..n).map(|i| format!("[[key]]\nposition = [{}, 0.0, 0.0]\nradius = 1.0\n", 3 * i)).collect()
    }

    /// The animation read the way it was before the split: every time from the whole document.
    fn parse_whole(src: &str, origin: &str) -> Result<Animation, SceneError> {
        WHOLE.with(|w| w.set(true));
        let a = Animation::from_toml_str(src, origin);
        WHOLE.with(|w| w.set(false));
        a
    }

    /// Issue 18, item 10: one track on a 200 000-key scene made `check` read every key again
    /// at each of the ~50 times it checks (40 s instead of 1.6 s). Now the untracked keys are
    /// read once and each time reads only the tracked one.
    #[test]
    fn one_track_on_a_large_scene_reads_only_the_tracked_key_again() {
        let n = 2000;
        let src =
            format!("{}\n[[track]]\ntarget = \"key[7].radius\"\nkeys = [[0.0, 1.0], [2.0, 1.5]]\n", grid(n));
        let (anim, read) = keys_read(|| Animation::from_toml_str(&src, "big.toml").unwrap());
        // The strict read (n), and one key per checked time (some 50), not n per time.
        assert!(read < n + 100, "parse read {read} keys for {n} keys and one track");
        let (scene, read) = keys_read(|| anim.scene_at(1.0).unwrap());
        assert_eq!(read, 1);
        assert_eq!(scene.model.keys.len(), n);
        assert!((scene.model.keys[7].radius - 1.25).abs() < 1e-12);
        assert!(matches!(&anim.kind, Kind::Animated { split: Some(s), .. } if s.fixed_bounds.is_some()));
        let whole = parse_whole(&src, "big.toml").unwrap();
        assert!(shown(&scene) == shown(&whole.scene_at(1.0).unwrap()), "the split path built another scene");
    }

    /// The split path builds exactly the scenes (and errors) the whole-document read does.
    #[test]
    fn split_builds_the_scenes_and_errors_of_whole_document_reads() {
        let base = "\
rest_time = 1.0\n[[key]]\nname = \"a\"\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n
[[key]]\nname = \"b\"\nposition = [1.0, 0.0, 0.0]\nradius = 1.0\nfhc = [\"x + 0.2*t\", \"y\", \"z\"]\n
[[key]]\nname = \"c\"\nposition = [0.0, 1.0, 0.0]\nradius = 0.8\nrotation = [0.0, 0.0, 0.0]\nfhc = \"rest\"\n
[[key]]\nposition = [0.0, -1.0, 0.0]\nradius = 0.8\naxes = [1.0, 2.0, 1.0]\n";
        let cases = [
            "[[track]]\ntarget = \"key.a.radius\"\nkeys = [[0.0, 1.0], [2.0, 1.5]]\n",
            "[[track]]\ntarget = \"key.c.rotation\"\nvelocity = [0.0, 90.0, 0.0]\n\
             [[track]]\ntarget = \"key[3].position\"\norbit = { center = [0.0, 0.0, 0.0], axis = [0.0, 1.0, 0.0], period = 4.0 }\n\
             [[track]]\ntarget = \"key[3].axes[1]\"\nkeys = [[0.0, 2.0], [1.0, 0.5]]\ninterpolation = \"catmull-rom\"\n",
            "[[group]]\nname = \"g\"\nkeys = [\"a\", \"c\"]\n\
             [[track]]\ntarget = \"group.g.rotation\"\nkeys = [[0.0, [0.0, 0.0, 0.0]], [2.0, [0.0, 90.0, 0.0]]]\n\
             [[track]]\ntarget = \"magic\"\nkeys = [[0.0, 0.5], [2.0, 0.4]]\n",
            "[[track]]\ntarget = \"key.a.radius\"\nkeys = [[0.0, 1.0], [1.0, 0.0]]\n",
            "[[track]]\ntarget = \"key.a.radiuss\"\nkeys = [[0.0, 1.0], [1.0, 2.0]]\n",
            "[[track]]\ntarget = \"key[3].position\"\nkeys = [[0.0, [0.0, -1.0, 0.0]], [1.5, [1e13, 0.0, 0.0]]]\n",
            "[[track]]\ntarget = \"key[1].rotation\"\nkeys = [[0.0, [0.0, 0.0, 0.0]], [1.0, [90.0, 0.0, 0.0]]]\n\
             [[morph]]\nstart = 0.5\nend = 1.5\n[[morph.key]]\nname = \"a\"\nposition = [0.0, 2.0, 0.0]\nradius = 1.2\n",
        ];
        // Without the rest map, the parse checks most of these times with the live keys only.
        let no_rest = base.replace("fhc = \"rest\"\n", "");
        for (base, case) in cases.iter().flat_map(|c| [(base, *c), (no_rest.as_str(), *c)]) {
            let src = format!("{base}{case}");
            let (split, whole) = (Animation::from_toml_str(&src, "s.toml"), parse_whole(&src, "s.toml"));
            let (anim, w) = match (split, whole) {
                (Ok(a), Ok(w)) => (a, w),
                (a, w) => {
                    // The parse's own checks failed (a track takes a value out of range).
                    let (a, w) = (a.unwrap_err().to_string(), w.unwrap_err().to_string());
                    assert_eq!(a, w, "{case}");
                    assert!(a.contains("(set by this track)") || a.contains("unknown field"), "{a}");
                    continue;
                }
            };
            assert!(matches!(&anim.kind, Kind::Animated { split: Some(_), .. }), "{case}");
            for t in [0.0, 0.3, 0.75, 1.0, 1.6, 2.0, 3.0] {
                let a = anim.scene_at(t).map(|s| shown(&s)).map_err(|e| e.to_string());
                let b = w.scene_at(t).map(|s| shown(&s)).map_err(|e| e.to_string());
                assert_eq!(a, b, "{case} at t = {t}");
            }
        }
    }

    /// Tracks on `[params]` change every key's `fhc`: no split, every key read again.
    #[test]
    fn params_tracks_read_every_key() {
        let src = format!(
            "[params]\nshift = 0.0\n{}\n[[track]]\ntarget = \"params.shift\"\nkeys = [[0.0, 0.0], [2.0, 0.6]]\n",
            grid(3)
        );
        let anim = Animation::from_toml_str(&src, "p.toml").unwrap();
        assert!(matches!(&anim.kind, Kind::Animated { split: None, .. }));
        let (_, read) = keys_read(|| anim.scene_at(1.0).unwrap());
        assert_eq!(read, 3);
    }
}
