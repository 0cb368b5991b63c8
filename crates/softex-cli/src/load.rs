//! Reading scene files the way every front end does: a regular file of at most
//! [`MAX_SCENE_BYTES`] bytes of UTF-8 text, parsed as an [`Animation`] (JSON by a `.json`
//! extension, else TOML); or the built-in default scene or animation.
//!
//! Every error names the file; a scene's own errors keep their line, column and field.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use softex::{Animation, Scene, SceneFiles, SceneSyntax, DEFAULT_SCENE_NAME, DEFAULT_SCENE_TOML};

use crate::error::CliError;

/// Largest scene file read (scene files are text; anything bigger is a mistake).
pub const MAX_SCENE_BYTES: u64 = 64 << 20;

/// Name of the built-in default animation in messages.
pub const DEFAULT_ANIMATION_NAME: &str = "<default animation>";

/// Read and validate a scene file as it is at `time`, or the built-in default (still) scene;
/// the name is the file's, for messages.
pub fn load_scene(path: Option<&Path>, time: f64) -> Result<(String, Scene), CliError> {
    let (name, anim) = load_animation(path)?;
    let scene = anim.into_scene_at(time)?;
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
    let anim = parse_animation(&src, &name, SceneSyntax::from_name(&name))?;
    Ok((name, anim))
}

/// Largest particle file read (`[[particles]]`): 4 GiB, some 10⁸ particles.
pub const MAX_PARTICLE_BYTES: u64 = 4 << 30;

/// Parse scene text named `name` as every front end does: its particle files read from the
/// folder of `name` (the current folder when `name` is not a path, e.g. `<string>`).
pub fn parse_animation(src: &str, name: &str, syntax: SceneSyntax) -> Result<Animation, softex::SceneError> {
    Animation::parse_with(src, name, syntax, files_beside(Path::new(name)))
}

/// The [`SceneFiles`] of a scene file at `scene`: names relative to its folder, files of at
/// most [`MAX_PARTICLE_BYTES`].
#[must_use]
pub fn files_beside(scene: &Path) -> Arc<dyn SceneFiles> {
    Arc::new(FsFiles { dir: scene.parent().map(Path::to_path_buf).unwrap_or_default() })
}

/// Files read relative to a folder.
struct FsFiles {
    dir: PathBuf,
}

impl SceneFiles for FsFiles {
    fn read(&self, name: &str) -> Result<Vec<u8>, String> {
        let path = self.dir.join(name);
        let shown = path.display();
        read_capped(&path, MAX_PARTICLE_BYTES).map_err(|e| match e {
            CappedRead::Io(e) => format!("cannot read `{shown}`: {e}"),
            CappedRead::Directory => format!("`{shown}` is a directory, expected a particle file"),
            CappedRead::TooLarge(Some(len)) => {
                format!("`{shown}` is {len} bytes; particle files are limited to {MAX_PARTICLE_BYTES} bytes")
            }
            CappedRead::TooLarge(None) => {
                format!("`{shown}` is over {MAX_PARTICLE_BYTES} bytes, the limit for particle files")
            }
        })
    }

    fn exists(&self, name: &str) -> bool {
        self.dir.join(name).is_file()
    }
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
    let bytes = read_capped(path, MAX_SCENE_BYTES).map_err(|e| match e {
        CappedRead::Io(e) => CliError::new(&name, format!("cannot read the scene file: {e}")),
        CappedRead::Directory => CliError::new(&name, "is a directory, expected a scene file (.toml or .json)"),
        CappedRead::TooLarge(Some(len)) => CliError::new(
            &name,
            format!("the file is {len} bytes; scene files are limited to {MAX_SCENE_BYTES} bytes"),
        ),
        CappedRead::TooLarge(None) => CliError::new(
            &name,
            format!("the file is over {MAX_SCENE_BYTES} bytes; scene files are limited to {MAX_SCENE_BYTES} bytes"),
        ),
    })?;
    String::from_utf8(bytes).map_err(|e| {
        CliError::new(
            &name,
            format!("the file is not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()),
        )
    })
}

/// Why [`read_capped`] read nothing.
#[derive(Debug)]
pub enum CappedRead {
    /// The file could not be opened or read.
    Io(std::io::Error),
    /// The path is a directory.
    Directory,
    /// More than the limit: the size the file reports, or `None` when the read itself passed
    /// the limit (a pipe, `/dev/zero`, a growing file).
    TooLarge(Option<u64>),
}

/// The bytes of the file at `path`, at most `limit` of them: refused at once if the file says
/// it is larger, and read through the limit, not after it (`/dev/zero`, a pipe or a growing
/// file report no size). Scene and particle files are read by this one function; each caller
/// words the errors.
pub fn read_capped(path: &Path, limit: u64) -> Result<Vec<u8>, CappedRead> {
    let meta = std::fs::metadata(path).map_err(CappedRead::Io)?;
    if meta.is_dir() {
        return Err(CappedRead::Directory);
    }
    if meta.len() > limit {
        return Err(CappedRead::TooLarge(Some(meta.len())));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    let file = std::fs::File::open(path).map_err(CappedRead::Io)?;
    std::io::Read::read_to_end(&mut std::io::Read::take(file, limit + 1), &mut bytes)
        .map_err(CappedRead::Io)?;
    if bytes.len() as u64 > limit {
        return Err(CappedRead::TooLarge(None));
    }
    Ok(bytes)
}

/// Refuse an output path that names the scene file being read (`softex render s.toml -o
/// s.toml` would replace the scene with an image).
pub fn refuse_overwriting_scene(scene: Option<&Path>, out: &Path) -> Result<(), CliError> {
    let (Some(scene), Ok(out_real)) = (scene, std::fs::canonicalize(out)) else { return Ok(()) };
    if std::fs::canonicalize(scene).is_ok_and(|s| s == out_real) {
        return Err(CliError::new(
            out.display(),
            "is the scene file being read; choose another output name (the scene would be overwritten)",
        ));
    }
    Ok(())
}
