//! Reading scene files the way every front end does: a regular file of at most
//! [`MAX_SCENE_BYTES`] bytes of UTF-8 text, parsed as an [`Animation`] (JSON by a `.json`
//! extension, else TOML); or the built-in default scene or animation.
//!
//! Every error names the file; a scene's own errors keep their line, column and field.

use std::path::Path;

use softex::{Animation, Scene, SceneSyntax, DEFAULT_SCENE_NAME, DEFAULT_SCENE_TOML};

use crate::error::CliError;

/// Largest scene file read (scene files are text; anything bigger is a mistake).
pub const MAX_SCENE_BYTES: u64 = 64 << 20;

/// Name of the built-in default animation in messages.
pub const DEFAULT_ANIMATION_NAME: &str = "<default animation>";

/// Read and validate a scene file as it is at `time`, or the built-in default (still) scene;
/// the name is the file's, for messages.
pub fn load_scene(path: Option<&Path>, time: f64) -> Result<(String, Scene), CliError> {
    let (name, anim) = load_animation(path)?;
    let scene = anim.scene_at(time)?;
    Ok((name, scene))
}

/// Read and validate a scene file as an animation, or the built-in default still scene (a
/// one-frame animation); the name is the file's, for messages.
pub fn load_animation(path: Option<&Path>) -> Result<(String, Animation), CliError> {
    let Some(path) = path else {
        let anim = Animation::parse(DEFAULT_SCENE_TOML, DEFAULT_SCENE_NAME, SceneSyntax::Toml)?;
        return Ok((DEFAULT_SCENE_NAME.to_string(), anim));
    };
    let name = path.display().to_string();
    let src = read_scene_text(path)?;
    let anim = Animation::parse(&src, &name, SceneSyntax::from_name(&name))?;
    Ok((name, anim))
}

/// The built-in default animation (two droplets splitting) and its name, for when an
/// animation is asked for without a scene file.
pub fn default_animation() -> (String, Animation) {
    (DEFAULT_ANIMATION_NAME.to_string(), Animation::default_animation())
}

/// The text of the scene file `path`: a regular file of at most [`MAX_SCENE_BYTES`] bytes of
/// UTF-8.
pub fn read_scene_text(path: &Path) -> Result<String, CliError> {
    let name = path.display().to_string();
    let unreadable = |e: std::io::Error| CliError::new(&name, format!("cannot read the scene file: {e}"));
    let meta = std::fs::metadata(path).map_err(unreadable)?;
    if meta.is_dir() {
        return Err(CliError::new(&name, "is a directory, expected a scene file (.toml or .json)"));
    }
    if meta.len() > MAX_SCENE_BYTES {
        return Err(CliError::new(
            &name,
            format!("the file is {} bytes; scene files are limited to {MAX_SCENE_BYTES} bytes", meta.len()),
        ));
    }
    let bytes = std::fs::read(path).map_err(unreadable)?;
    String::from_utf8(bytes).map_err(|e| {
        CliError::new(
            &name,
            format!("the file is not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()),
        )
    })
}
