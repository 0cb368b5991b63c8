//! Scene files: TOML (or the same schema as JSON) describing a soft object.
//!
//! Reading is strict: unknown fields are rejected with the nearest valid name, numbers must be
//! finite and in range, and `fhc` expressions must compile; every error names the file, line,
//! column and field. See `docs/scene-format.md` for the format and [`json_schema`] for the
//! machine-readable schema.

mod error;
mod file;

pub use error::SceneError;
pub use file::SceneFile;

use crate::model::Model;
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
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The soft object.
    pub model: Model,
}

/// The built-in default scene: two droplets about to merge, sliced texture (the paper's Figure 3).
pub const DEFAULT_SCENE_TOML: &str = include_str!("default.toml");

/// Name reported for errors in [`DEFAULT_SCENE_TOML`].
pub const DEFAULT_SCENE_NAME: &str = "<default scene>";

impl Scene {
    /// Parse and validate `src`; `origin` names it in error messages (usually the file name).
    pub fn parse(src: &str, origin: &str, format: Format) -> Result<Scene, SceneError> {
        let file = match format {
            Format::Toml => parse_toml(src, origin)?,
            Format::Json => parse_json(src, origin)?,
        };
        Ok(Scene::from_file(file))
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

    fn from_file(file: SceneFile) -> Scene {
        let kernel = file.kernel;
        let keys = file
            .keys
            .0
            .into_iter()
            .map(|d| {
                let mut k = d.key;
                k.kernel = d.kernel.unwrap_or(kernel);
                k
            })
            .collect();
        Scene { model: Model { keys, magic: file.magic.0, texture_space: file.texture_space } }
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
