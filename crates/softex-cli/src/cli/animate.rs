//! `softex animate`: the animation engine ([`softex_cli::animate`]) with the command line's
//! arguments, progress bar, Ctrl-C handler and summary line.

use std::cell::{OnceCell, RefCell};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use softex_cli::animate::{self, AnimateProgress, AnimateSummary, Job, Output};
use softex_cli::{load, CliError};

use super::args::{parse_fps, parse_frames, parse_shard, ImageArgs, SummaryFormat};
use super::interrupt;
use super::summary;

/// The arguments of `softex animate`.
#[derive(clap::Args)]
pub struct AnimateArgs {
    /// Scene file (.toml, or .json); the built-in default animation (two droplets splitting)
    /// when omitted. Its length is the scene's `duration` (an animated scene without one lasts
    /// 2 s; a still scene without one is a single frame).
    pub scene: Option<PathBuf>,
    /// Output, by its name: OUT.mp4 (H.264, yuv420p; needs ffmpeg), OUT.webm (VP9; needs
    /// ffmpeg), OUT.gif (looping, a 256-colour palette per frame), OUT.png or OUT.apng
    /// (looping animated PNG), or a directory of frame_00000.png, frame_00001.png, ...
    /// numbered by frame index, at least 5 digits (a name without an extension, an existing
    /// directory, or a name ending in /; created if missing).
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Render only frames A through B (inclusive, numbered from 0), or only frame N.
    /// Default: every frame.
    #[arg(long, value_name = "A..B|N", value_parser = parse_frames)]
    pub frames: Option<(u64, u64)>,
    /// Frames per second, overriding the scene's `fps` (default 24); the animation then has
    /// round(duration × F) frames, frame k showing time k/F.
    #[arg(long, value_name = "F", value_parser = parse_fps)]
    pub fps: Option<f64>,
    #[command(flatten)]
    pub image: ImageArgs,
    /// Directory output only: leave every frame whose file already exists untouched and render
    /// only the missing ones (frames are written atomically, so an existing file is complete).
    #[arg(long)]
    pub resume: bool,
    /// Directory output only: render shard K of N (K from 1): of the selected frames, those
    /// whose index is K−1 modulo N, so that N processes or machines can share an animation.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<(u64, u64)>,
    /// The summary: `human`, one line on standard error; or `json`, one line on standard
    /// output instead: {"command": "animate", "scene", "output", "kind" (mp4, webm, gif, apng,
    /// frames), "fps", "frames": {"first", "last", "total", "rendered", "skipped"}, "resume",
    /// "shard" ({"index", "count"} or null), "width", "height", "padded" ({"width",
    /// "height"} or null), "samples", "renderer", "render_s", "total_s"}.
    #[arg(long, value_enum, value_name = "FORMAT", default_value_t)]
    pub summary: SummaryFormat,
}

/// `--summary json`.
#[derive(Serialize)]
struct Json<'a> {
    command: &'static str,
    scene: &'a str,
    #[serde(flatten)]
    summary: &'a AnimateSummary,
    total_s: f64,
}

/// Run `softex animate`; the summary goes to standard error (or, as JSON, to standard output).
pub fn run(args: &AnimateArgs) -> Result<(), CliError> {
    let started = Instant::now();
    let output = Output::new(&args.output, args.resume, args.shard)?;
    load::refuse_overwriting_scene(args.scene.as_deref(), &args.output)?;
    let (scene_name, animation) = match args.scene.as_deref() {
        None => load::default_animation(),
        path => load::load_animation(path)?,
    };
    let job = Job {
        animation: &animation,
        scene_name: &scene_name,
        output,
        frames: args.frames,
        fps: args.fps,
        overrides: args.image.overrides(),
    };
    // The binary stops on Ctrl-C through its handler (which exits); nothing sets this flag.
    let summary = animate::run(&job, &Terminal::default(), &AtomicBool::new(false))?;
    let total_s = started.elapsed().as_secs_f64();
    match args.summary {
        SummaryFormat::Human => eprintln!("{}", human(&summary, job.output.kind().describe, total_s)),
        SummaryFormat::Json => {
            summary::print_json(&Json {
                command: "animate",
                scene: &scene_name,
                summary: &summary,
                total_s,
            })?;
        }
    }
    Ok(())
}

/// The summary line.
fn human(s: &AnimateSummary, describe: &str, total_s: f64) -> String {
    let f = &s.frames;
    let mut parts = vec![
        describe.to_string(),
        format!("{} frame{} rendered", f.rendered, if f.rendered == 1 { "" } else { "s" }),
    ];
    if s.resume {
        parts.push(format!("{} skipped (already there)", f.skipped));
    }
    if (f.first, f.last) != (0, f.total - 1) {
        parts.push(format!("frames {}..{} of 0..{}", f.first, f.last, f.total - 1));
    }
    if let Some(shard) = s.shard {
        parts.push(format!("shard {}/{}", shard.index, shard.count));
    }
    let (width, height) = (s.width, s.height);
    parts.push(match s.padded {
        Some(p) => format!("{width}×{height} (padded to {}×{}: yuv420p needs even sides)", p.width, p.height),
        None => format!("{width}×{height}"),
    });
    parts.push(format!("{} fps", s.fps));
    parts.push(format!("{} samples/pixel", s.samples));
    parts.push(format!("{total_s:.2} s"));
    format!("{}: {}", s.output, parts.join(", "))
}

/// The terminal's view of a job: the Ctrl-C handler, installed just before the output is
/// created, and a progress bar with ETA on standard error when it is a terminal.
#[derive(Default)]
struct Terminal {
    bar: OnceCell<ProgressBar>,
    /// The bar's plain lines when standard error is not a terminal.
    plain: RefCell<Option<super::progress::PlainTicker>>,
}

impl AnimateProgress for Terminal {
    fn opening(&self, output: &Output) -> Result<(), CliError> {
        if output.kind().directory {
            interrupt::set_interrupt_message(format!(
                "interrupted: the frames finished so far are in {}; rerun with --resume to go on",
                output.name()
            ));
        }
        interrupt::remove_on_interrupt()
    }

    fn start(&self, frames: usize) {
        let bar = ProgressBar::new(frames as u64);
        if !std::io::stderr().is_terminal() {
            bar.set_draw_target(ProgressDrawTarget::hidden());
        }
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} frames, {elapsed} elapsed, ETA {eta}")
                .expect("valid template"),
        );
        *self.plain.borrow_mut() = Some(super::progress::PlainTicker::start("softex animate", "frame", &bar));
        let _ = self.bar.set(bar);
    }

    fn written(&self, _k: u64) {
        if let Some(bar) = self.bar.get() {
            bar.inc(1);
        }
    }

    fn finishing(&self) {
        if let Some(bar) = self.bar.get() {
            bar.finish_and_clear();
        }
        // Not a line after the summary: the ticker stops with the frames.
        drop(self.plain.borrow_mut().take());
    }
}
