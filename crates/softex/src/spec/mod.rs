//! Layer 7: the scene-file format — TOML (or the same schema as JSON) describing a soft object.
//!
//! Reading is strict: unknown fields are rejected with the nearest valid name, numbers must be
//! finite and in range, and `fhc` expressions must compile; every error names the file, line,
//! column and field ([`SceneError`]). [`read`] turns text into the format's serde types
//! ([`SceneFile`]); `build` turns those into a [`Scene`](crate::Scene). Only this layer and
//! `anim` know about files and documents. See `docs/scene-format.md` for the format and
//! [`json_schema`] for the machine-readable schema.

pub(crate) mod anim;
mod build;
mod error;
pub(crate) mod file;
pub(crate) mod key;
mod locate;
pub(crate) mod particles;
mod view;

pub(crate) use build::build;
pub use error::{ErrorSnippet, SceneError};
pub(crate) use file::SceneFile;
pub use particles::{read_particles, NoFiles, ParticleData, ParticleFormat, SceneFiles};

use error::{json_value_start, Spot};

/// Which syntax a scene is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SceneSyntax {
    /// TOML (the usual form).
    Toml,
    /// JSON with the same schema.
    Json,
}

impl SceneSyntax {
    /// JSON for names ending in `.json` (any case), TOML otherwise.
    #[must_use]
    pub fn from_name(name: &str) -> SceneSyntax {
        if name.to_ascii_lowercase().ends_with(".json") {
            SceneSyntax::Json
        } else {
            SceneSyntax::Toml
        }
    }
}

/// Default background colour (sRGB `#1d2330`, a dark blue-grey).
pub const DEFAULT_BACKGROUND: &str = "#1d2330";

/// Default surface colour (sRGB `#d9c7ab`, a warm light grey).
pub const DEFAULT_SURFACE_COLOR: &str = "#d9c7ab";

/// The built-in default scene: two droplets about to merge, sliced texture (the paper's Figure 3).
pub const DEFAULT_SCENE_TOML: &str = include_str!("default.toml");

/// Name reported for errors in [`DEFAULT_SCENE_TOML`].
pub const DEFAULT_SCENE_NAME: &str = "<default scene>";

/// Read `src` into its serde form; every error is located in `src` (`origin` names it).
pub(crate) fn read(src: &str, origin: &str, syntax: SceneSyntax) -> Result<SceneFile, SceneError> {
    let file = match syntax {
        SceneSyntax::Toml => parse_toml(src, origin),
        SceneSyntax::Json => parse_json(src, origin),
    }?;
    check_has_keys(file, src, origin, syntax)
}

/// An error at field `path` of `src`, located by the path.
pub(crate) fn error_at(
    src: &str,
    origin: &str,
    syntax: SceneSyntax,
    path: &str,
    message: &str,
) -> SceneError {
    SceneError::at(origin, src, path.to_string(), message, locate::locate(src, syntax, path))
}

/// A scene needs keys: written ones or particles.
fn check_has_keys(
    file: SceneFile,
    src: &str,
    origin: &str,
    syntax: SceneSyntax,
) -> Result<SceneFile, SceneError> {
    if file.keys.0.is_empty() && file.particles.is_empty() {
        return Err(error_at(
            src,
            origin,
            syntax,
            "",
            "a scene needs at least one key: add a `[[key]]` table with `position` and `radius` (or a `[[particles]]` section)",
        ));
    }
    Ok(file)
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
