//! `[[particles]]`: keys read from simulation files, one key per particle.
//!
//! The core reads no files: a front end hands [`crate::Animation::parse_with`] a
//! [`SceneFiles`] that does (the command line's and the Python package's read them relative to
//! the scene file). Here are the section's serde type, the formats (`read.rs`), frame
//! sequences (`{frame}` / `{frame:04}` in the name), the rest-position rule, and the keys each
//! frame gives.
//!
//! **Rest positions** (the particle's texture space, docs/scene-format.md): a file's own
//! `rest_x rest_y rest_z` properties win; otherwise a particle's rest position is where it is
//! in the first frame of the sequence that holds it, particles being matched across frames by
//! their `id` property, or, in files without `id`, by their index in the file.

mod read;

use std::fmt;
use std::sync::Arc;

use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::Deserialize;

pub use read::{read_particles, ParticleData, ParticleFormat};

use super::SceneError;
use crate::de::{Finite, Positive};
use crate::math::hash::FxMap;
use crate::model::{particle_rotations, FieldBuilder, Kernel, Key, KeyShape, TextureFrame};
use crate::texspace::FhcMap;

/// Reads the files a scene names (its particle files), for a front end to supply: the core
/// itself reads no files.
pub trait SceneFiles: Send + Sync {
    /// The bytes of file `name`, as the scene writes it (relative names are the front end's
    /// to resolve, usually against the scene file's folder); the error says why not.
    fn read(&self, name: &str) -> Result<Vec<u8>, String>;
    /// Whether file `name` exists (to count the frames of a `{frame}` sequence).
    fn exists(&self, name: &str) -> bool;
}

/// The [`SceneFiles`] of a front end that reads no files (the browser, scenes from text).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoFiles;

impl SceneFiles for NoFiles {
    fn read(&self, name: &str) -> Result<Vec<u8>, String> {
        Err(format!(
            "cannot read `{name}`: this front end reads no particle files (the softex command line and the Python package read them, relative to the scene file)"
        ))
    }
    fn exists(&self, _: &str) -> bool {
        false
    }
}

/// Where particle keys go as they are made, one at a time: the scene's key list, or a check or
/// a field that takes each and drops it (so that a million particles are never all [`Key`]s).
pub(crate) trait KeySink {
    /// Room for `n` more keys.
    fn reserve(&mut self, _n: usize) {}
    /// The next key.
    fn push(&mut self, k: Key);
}

impl KeySink for Vec<Key> {
    fn reserve(&mut self, n: usize) {
        Vec::reserve(self, n);
    }
    fn push(&mut self, k: Key) {
        Vec::push(self, k);
    }
}

impl KeySink for FieldBuilder {
    fn reserve(&mut self, n: usize) {
        FieldBuilder::reserve(self, n);
    }
    fn push(&mut self, k: Key) {
        FieldBuilder::push(self, &k);
    }
}

/// One `[[particles]]` table.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ParticlesSpec {
    /// The particle file, relative to the scene file: `.ply` (ASCII or binary; `x y z`, and
    /// optionally `id`, `radius`, `strength`, `rest_x rest_y rest_z`), `.xyz` (splashsurf's
    /// binary little-endian `f32` triples) or `.npy` (an N × 3 float32/float64 array). A name
    /// with `{frame}` or `{frame:04}` (zero-padded to 4 digits) is a sequence: frame k of the
    /// animation reads the file numbered `first_frame + k`.
    pub file: String,
    /// The number in the sequence's first file name. Default 0.
    #[serde(default)]
    pub first_frame: u32,
    /// Radius of influence R of every particle (> 0); default: the file's `radius` property.
    #[serde(default)]
    pub radius: Option<Positive>,
    /// Strength of every particle; default: the file's `strength` property, else 1.
    #[serde(default)]
    pub strength: Option<Finite>,
    /// The particles' kernel; default: the scene's `kernel`.
    #[serde(default)]
    pub kernel: Option<Kernel>,
}

/// A `{frame}` pattern: the text before and after it and the zero-padding width.
#[derive(Debug, Clone)]
struct Pattern {
    head: String,
    tail: String,
    width: usize,
}

impl Pattern {
    /// The pattern in `name`, `Ok(None)` for a single file, or why it is malformed.
    fn parse(name: &str) -> Result<Option<Pattern>, String> {
        let Some(at) = name.find("{frame") else { return Ok(None) };
        let rest = &name[at + "{frame".len()..];
        let close = rest.find('}').ok_or("`{frame` needs its closing `}` (write {frame} or {frame:04})")?;
        let spec = &rest[..close];
        let width = match spec {
            "" => 0,
            s if s.starts_with(":0") && s.len() > 2 => {
                s[2..].parse::<usize>().ok().filter(|w| (1..=12).contains(w)).ok_or_else(|| {
                    format!("`{{frame{s}}}`: write {{frame}} or {{frame:0N}} with N from 1 to 12")
                })?
            }
            s => return Err(format!("`{{frame{s}}}`: write {{frame}} or {{frame:0N}} (e.g. {{frame:04}})")),
        };
        let tail = rest[close + 1..].to_string();
        if tail.contains("{frame") {
            return Err("the file name has more than one `{frame}`".into());
        }
        Ok(Some(Pattern { head: name[..at].to_string(), tail, width }))
    }

    fn name(&self, n: u64) -> String {
        format!("{}{:0w$}{}", self.head, n, self.tail, w = self.width)
    }
}

/// Most frames a sequence is probed for.
const MAX_SEQUENCE: u64 = 1_000_000;

/// One `[[particles]]` section, read: its frames and the particles' rest positions.
#[derive(Clone)]
pub(crate) struct ParticleSource {
    files: Arc<dyn SceneFiles>,
    /// The file of each frame.
    names: Vec<String>,
    /// A single file's contents (read once).
    single: Option<Arc<ParticleData>>,
    /// Rest position by id (or index), from the first frame holding each particle; `None`
    /// where every frame carries `rest_*`.
    rest: Option<Arc<FxMap<u64, DVec3>>>,
}

impl fmt::Debug for ParticleSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ParticleSource").field("names", &self.names.len()).finish_non_exhaustive()
    }
}

impl ParticleSource {
    /// Read section `spec`: count a sequence's frames, read every frame once (so that a bad
    /// one is reported now) and record each particle's rest position. Errors are messages
    /// for the section's `file` field.
    pub(crate) fn open(spec: &ParticlesSpec, files: Arc<dyn SceneFiles>) -> Result<ParticleSource, String> {
        let pattern = Pattern::parse(&spec.file)?;
        let names: Vec<String> = match &pattern {
            None => vec![spec.file.clone()],
            Some(p) => {
                let first = u64::from(spec.first_frame);
                let mut names = Vec::new();
                while (names.len() as u64) < MAX_SEQUENCE && files.exists(&p.name(first + names.len() as u64))
                {
                    names.push(p.name(first + names.len() as u64));
                }
                if names.is_empty() {
                    return Err(format!(
                        "`{}`, the sequence's first file (frame 0, number {first}), does not exist (set `first_frame` if the numbering starts elsewhere)",
                        p.name(first)
                    ));
                }
                names
            }
        };
        let mut src = ParticleSource { files, names, single: None, rest: None };
        let mut rest: FxMap<u64, DVec3> = FxMap::default();
        let mut all_have_rest = true;
        for k in 0..src.names.len() {
            let d = src.load(k)?;
            check_properties(spec, &d).map_err(|m| format!("`{}`: {m}", src.names[k]))?;
            if d.rest.is_none() {
                all_have_rest = false;
                for (i, &p) in d.positions.iter().enumerate() {
                    rest.entry(particle_id(&d, i)).or_insert(p);
                }
            }
            if src.names.len() == 1 {
                src.single = Some(Arc::new(d));
            }
        }
        if !all_have_rest && src.names.len() > 1 {
            src.rest = Some(Arc::new(rest));
        }
        Ok(src)
    }

    /// Frames in the sequence (1 for a single file).
    pub(crate) fn frames(&self) -> usize {
        self.names.len()
    }

    fn load(&self, k: usize) -> Result<ParticleData, String> {
        let name = &self.names[k];
        let format = ParticleFormat::from_name(name).map_err(|m| format!("`{name}`: {m}"))?;
        let bytes = self.files.read(name)?;
        read_particles(&bytes, format).map_err(|m| format!("`{name}`: {m}"))
    }

    /// The keys of frame `k` (clamped to the sequence), in order, handed to `keys`; `kernel`
    /// is the scene's (the section's own wins).
    pub(crate) fn append_keys(
        &self,
        spec: &ParticlesSpec,
        k: usize,
        kernel: Kernel,
        keys: &mut dyn KeySink,
    ) -> Result<(), String> {
        let k = k.min(self.names.len() - 1);
        let loaded;
        let d: &ParticleData = match &self.single {
            Some(d) => d,
            None => {
                loaded = self.load(k)?;
                &loaded
            }
        };
        let matched: Vec<DVec3>;
        let rest: &[DVec3] = match (&d.rest, &self.rest) {
            (Some(r), _) => r,
            (None, Some(map)) => {
                matched = (0..d.positions.len())
                    .map(|i| map.get(&particle_id(d, i)).copied().unwrap_or(d.positions[i]))
                    .collect();
                &matched
            }
            (None, None) => &d.positions,
        };
        let radius = |i: usize| spec.radius.map_or_else(|| d.radius.as_ref().map_or(1.0, |r| r[i]), |r| r.0);
        // At rest every rotation is the identity (`particle_rotations` would say so): no
        // 72 bytes per particle for it.
        let rotations =
            (rest != d.positions.as_slice()).then(|| particle_rotations(&d.positions, rest, &radius));
        let kernel = spec.kernel.unwrap_or(kernel);
        keys.reserve(d.positions.len());
        for (i, &p) in d.positions.iter().enumerate() {
            let strength = spec.strength.map_or_else(|| d.strength.as_ref().map_or(1.0, |s| s[i]), |s| s.0);
            let rotation = rotations.as_ref().map_or(DMat3::IDENTITY, |r| r[i]);
            keys.push(Key {
                name: None,
                position: p,
                radius: radius(i),
                strength,
                rotation: DVec3::ZERO,
                axes: DVec3::ONE,
                shape: KeyShape::Point,
                kernel,
                fhc: FhcMap::from_affine(rotation.transpose(), rest[i]),
                body: DMat3::IDENTITY,
                texture_frame: TextureFrame::Key,
            });
        }
        Ok(())
    }
}

/// A particle's identity across frames: its `id`, else its index.
fn particle_id(d: &ParticleData, i: usize) -> u64 {
    d.ids.as_ref().map_or(i as u64, |ids| ids[i])
}

/// The properties the section needs from the file.
fn check_properties(spec: &ParticlesSpec, d: &ParticleData) -> Result<(), String> {
    if spec.radius.is_none() && d.radius.is_none() {
        return Err(
            "the file has no `radius` property; give the section a `radius = …` (every particle's R)".into(),
        );
    }
    if d.positions.is_empty() {
        return Err("the file holds no particles".into());
    }
    Ok(())
}

/// Open every section of a scene; `at(i, message)` locates an error at section `i`'s `file`.
pub(crate) fn open_all(
    specs: &[ParticlesSpec],
    files: &Arc<dyn SceneFiles>,
    at: &dyn Fn(usize, String) -> SceneError,
) -> Result<Vec<ParticleSource>, SceneError> {
    specs
        .iter()
        .enumerate()
        .map(|(i, s)| ParticleSource::open(s, Arc::clone(files)).map_err(|m| at(i, m)))
        .collect()
}
