//! `softex`: model, texture and render soft objects from scene files.
//!
//! A thin layer over the `softex` library: argument parsing, files, standard streams and exit
//! codes live here; all the maths lives in the library.

mod animate;
mod atomic;
mod eval;
mod gallery;
mod mesh;
mod render;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use softex::{Animation, Scene, SceneSyntax, DEFAULT_SCENE_NAME, DEFAULT_SCENE_TOML};

/// Largest scene file read (scene files are text; anything bigger is a mistake).
const MAX_SCENE_BYTES: u64 = 64 << 20;

#[derive(Parser)]
#[command(name = "softex", version, about = "Soft objects with solid textures that follow their keys")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a scene file: a one-line summary, or the errors and a non-zero exit.
    Check {
        /// Scene file (.toml, or .json); the built-in default scene when omitted.
        scene: Option<PathBuf>,
    },
    /// Evaluate the field: reads `x y z` lines from standard input, writes one JSON object per
    /// line: {"field": F, "gradient": [gx, gy, gz], "fhc": [f, h, c] or null}.
    Eval {
        /// Scene file (.toml, or .json); the built-in default scene when omitted.
        scene: Option<PathBuf>,
        /// Scene time in seconds: the scene as its animation has it then (a still scene is the
        /// same at every time).
        #[arg(long, value_name = "T", default_value_t = 0.0, allow_negative_numbers = true)]
        time: f64,
    },
    /// Polygonize the scene and write the mesh (PLY, OBJ or GLB, by the output's extension).
    ///
    /// Prints a one-line summary (format, vertices, triangles, components, seconds) to standard
    /// error, plus a warning there when the mesh is empty (the file is still written). The output
    /// appears only when complete: after an error or Ctrl-C no partial file is left.
    Mesh(mesh::MeshArgs),
    /// Render a still image: the paper's pipeline (polygonize, A-buffer, deferred texturing and
    /// shading) to an 8- or 16-bit sRGB PNG, optionally with an OpenEXR of the A-buffer (--aov).
    ///
    /// A progress line shows on a terminal; the summary goes to standard error. Outputs appear
    /// only when complete.
    Render(render::RenderArgs),
    /// Render an animation: every frame of an animated scene (frame k at time k/fps) to an MP4
    /// (H.264) or WebM (VP9) video through ffmpeg, a looping GIF or animated PNG, or a
    /// directory of numbered PNG frames, by the output's name.
    ///
    /// Frames render in parallel, a bounded number at a time. A progress bar with ETA shows on
    /// a terminal; the summary goes to standard error. A video, GIF or APNG appears only when
    /// complete; in a directory each frame appears only when complete, so --resume can carry
    /// on after an interrupt and --shard can split the work between machines.
    Animate(animate::AnimateArgs),
    /// Render the gallery: every figure of the paper (and a few more scenes), embedded in the
    /// binary, into DIR: a PNG strip per entry (the scene at a few stage times side by side), an
    /// MP4 (H.264, through ffmpeg; a GIF where ffmpeg is missing) per animated entry, and
    /// DIR/index.html, a contact sheet with captions that explain each one.
    ///
    /// A progress bar shows on a terminal; the summary goes to standard error. Every file
    /// appears only when complete; index.html is written last.
    Gallery(gallery::GalleryArgs),
    /// Print the JSON Schema of scene files (for editors and validators).
    Schema,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode, String> {
    match cli.command {
        Command::Check { scene } => {
            let (name, anim) = load_animation(scene.as_deref())?;
            let scene = anim.scene_at(0.0).map_err(|e| e.to_string())?;
            let timing = anim.timing();
            let animated = if anim.is_animated() {
                format!(
                    ", animated: {} s at {} fps ({} frames)",
                    timing.duration,
                    timing.fps,
                    timing.frame_count(timing.fps)
                )
            } else {
                String::new()
            };
            println!("{name}: ok: {}{animated}", scene.summary());
            Ok(ExitCode::SUCCESS)
        }
        Command::Eval { scene, time } => {
            if !time.is_finite() {
                return Err(format!("error: --time must be a finite number of seconds, got {time}"));
            }
            let (_, scene) = load_scene(scene.as_deref(), time)?;
            eval::run(&scene)
        }
        Command::Mesh(args) => mesh::run(args),
        Command::Render(args) => render::run(args),
        Command::Animate(args) => animate::run(args),
        Command::Gallery(args) => gallery::run(args),
        Command::Schema => {
            let schema = softex::json_schema();
            println!("{}", serde_json::to_string_pretty(&schema).expect("schema serialises"));
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Read and validate a scene file, or the built-in default (still) scene, as it is at `time`.
fn load_scene(path: Option<&Path>, time: f64) -> Result<(String, Scene), String> {
    let (name, anim) = load_animation(path)?;
    let scene = anim.scene_at(time).map_err(|e| e.to_string())?;
    Ok((name, scene))
}

/// Read and validate a scene file as an animation, or the built-in default still scene (a
/// one-frame animation); the name is the file's, for messages.
///
/// The file must be a regular file of at most [`MAX_SCENE_BYTES`] bytes of UTF-8 text.
fn load_animation(path: Option<&Path>) -> Result<(String, Animation), String> {
    let Some(path) = path else {
        let anim = Animation::parse(DEFAULT_SCENE_TOML, DEFAULT_SCENE_NAME, SceneSyntax::Toml)
            .map_err(|e| e.to_string())?;
        return Ok((DEFAULT_SCENE_NAME.to_string(), anim));
    };
    let name = path.display().to_string();
    let meta =
        std::fs::metadata(path).map_err(|e| format!("{name}: error: cannot read the scene file: {e}"))?;
    if meta.is_dir() {
        return Err(format!("{name}: error: is a directory, expected a scene file (.toml or .json)"));
    }
    if meta.len() > MAX_SCENE_BYTES {
        return Err(format!(
            "{name}: error: the file is {} bytes; scene files are limited to {MAX_SCENE_BYTES} bytes",
            meta.len()
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| format!("{name}: error: cannot read the scene file: {e}"))?;
    let src = String::from_utf8(bytes).map_err(|e| {
        format!(
            "{name}: error: the file is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        )
    })?;
    let anim = Animation::parse(&src, &name, SceneSyntax::from_name(&name)).map_err(|e| e.to_string())?;
    Ok((name, anim))
}
