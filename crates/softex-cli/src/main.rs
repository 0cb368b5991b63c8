//! `softex`: model, texture and render soft objects from scene files.
//!
//! The command line: the argument tree and its dispatch are here, one file per subcommand in
//! `cli/`. Files, standard streams and exit codes are this layer's; the engine it shares with
//! the other front ends is the `softex_cli` library (`lib.rs`), the maths the `softex` library.
//! Errors exit with status 1 (clap's usage errors with 2).

mod cli;

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use softex_cli::CliError;

use cli::args::SceneArgs;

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
        #[command(flatten)]
        scene: SceneArgs,
    },
    /// Evaluate the field: reads `x y z` lines from standard input, writes one JSON object per
    /// line: {"field": F, "gradient": [gx, gy, gz], "fhc": [f, h, c] or null}.
    Eval {
        #[command(flatten)]
        scene: SceneArgs,
    },
    /// Polygonize the scene and write the mesh (PLY, OBJ or GLB, by the output's extension).
    ///
    /// Prints a one-line summary (format, vertices, triangles, components, seconds) to standard
    /// error, or with --summary json one JSON object to standard output, plus a warning on
    /// standard error when the mesh is empty (the file is still written). The output appears
    /// only when complete: after an error or Ctrl-C no partial file is left.
    Mesh(cli::mesh::MeshArgs),
    /// Render a still image: the paper's pipeline (polygonize, A-buffer, deferred texturing and
    /// shading) to an 8- or 16-bit sRGB PNG, optionally with an OpenEXR of the A-buffer (--aov).
    ///
    /// A progress line shows on a terminal; the summary goes to standard error (with --summary
    /// json, one JSON object to standard output). Outputs appear only when complete.
    Render(cli::render::RenderArgs),
    /// Render an animation: every frame of an animated scene (frame k at time k/fps) to an MP4
    /// (H.264) or WebM (VP9) video through ffmpeg, a looping GIF or animated PNG, or a
    /// directory of numbered PNG frames, by the output's name.
    ///
    /// Frames render in parallel, a bounded number at a time. A progress bar with ETA shows on
    /// a terminal; the summary goes to standard error (with --summary json, one JSON object to
    /// standard output). A video, GIF or APNG appears only when complete; in a directory each
    /// frame appears only when complete, so --resume can carry on after an interrupt and
    /// --shard can split the work between machines.
    Animate(cli::animate::AnimateArgs),
    /// Render the gallery: every figure of the paper (and a few more scenes), embedded in the
    /// binary, into DIR: a PNG strip per entry (the scene at a few stage times side by side), an
    /// MP4 (H.264, through ffmpeg; a GIF where ffmpeg is missing) per animated entry, and
    /// DIR/index.html, a contact sheet with captions that explain each one.
    ///
    /// A progress bar shows on a terminal; the summary goes to standard error. Every file
    /// appears only when complete; index.html is written last.
    Gallery(cli::gallery::GalleryArgs),
    /// Print the JSON Schema of scene files (for editors and validators).
    Schema,
}

fn main() -> ExitCode {
    softex_cli::memory::keep_freed_memory();
    let cli = Cli::parse();
    match run(&cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}

fn run(command: &Command) -> Result<(), CliError> {
    match command {
        Command::Check { scene } => cli::check::run(scene),
        Command::Eval { scene } => cli::eval::run(scene),
        Command::Mesh(args) => cli::mesh::run(args),
        Command::Render(args) => cli::render::run(args),
        Command::Animate(args) => cli::animate::run(args),
        Command::Gallery(args) => cli::gallery::run(args),
        Command::Schema => {
            let schema = softex::json_schema();
            println!("{}", serde_json::to_string_pretty(&schema).expect("schema serialises"));
            Ok(())
        }
    }
}
