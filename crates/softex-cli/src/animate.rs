//! The animation engine: [`run`] renders the frames of an [`Animation`] into an [`Output`] — a
//! video, a GIF, an animated PNG or a directory of PNG frames ([`crate::sink`]) — the same way
//! for every front end (`softex animate`, `softex gallery`, the Python package).
//!
//! Everything that can be checked without rendering is checked first: the output
//! ([`Output::new`], before the scene is even read), then the frame range and the render
//! options. Frames are then rendered in parallel, a few at a time (one more than threads:
//! memory stays bounded however long the animation), and written in order by the calling
//! thread while the next ones render. Outputs go through
//! [`AtomicFile`](crate::atomic::AtomicFile): a video, GIF or APNG appears complete or not at
//! all, and each frame of a directory appears complete, so `--resume` can trust every frame
//! file it finds. A cancel flag stops the work between frames and within a frame's render,
//! leaving no partial file.
//!
//! ```no_run
//! use std::sync::atomic::AtomicBool;
//! use softex_cli::animate::{self, Job, Output, Quiet};
//!
//! // Check the output first (its format, ffmpeg), then read the scene.
//! let output = Output::new("split.mp4", false, None)?;
//! let (name, animation) = softex_cli::load::load_animation(Some("scene.toml".as_ref()))?;
//! let mut overrides = softex::RenderOverrides::NONE;
//! overrides.size = Some((320, 240));
//! let job = Job { animation: &animation, scene_name: &name, output, frames: None, fps: None, overrides };
//! let summary = animate::run(&job, &Quiet, &AtomicBool::new(false))?;
//! println!("{} frames in {:.1} s", summary.frames.rendered, summary.render_s);
//! # Ok::<(), softex_cli::CliError>(())
//! ```

use std::collections::BTreeMap;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use serde::Serialize;
use softex::{Animation, RenderOverrides, RendererKind, Timing, DEFAULT_SCENE_NAME};

use crate::atomic;
use crate::error::CliError;
use crate::load::DEFAULT_ANIMATION_NAME;
use crate::renderer::Renderer;
use crate::sink::{sink_for, Encoded, FrameSink, OutputKind, SinkSpec};

/// Where an animation goes, checked.
#[derive(Debug, Clone)]
pub struct Output {
    path: PathBuf,
    name: String,
    kind: &'static OutputKind,
    resume: bool,
    shard: Option<(u64, u64)>,
}

impl Output {
    /// The output `path`, checked before anything is read or rendered: its format from its
    /// name ([`sink_for`]); `resume` (render only the frames not there yet) and `shard`
    /// (`(K, N)`: of the selected frames, those whose index is K−1 modulo N) against it, as
    /// both need a directory; the directory a file goes into; the tools the format needs
    /// (ffmpeg for video).
    pub fn new(
        path: impl Into<PathBuf>,
        resume: bool,
        shard: Option<(u64, u64)>,
    ) -> Result<Output, CliError> {
        let path = path.into();
        let name = path.display().to_string();
        let kind = sink_for(&path)?;
        if let Some((k, n)) = shard {
            if k == 0 || k > n {
                return Err(CliError::new(&name, format!("shard {k}/{n}: K must be 1 to N")));
            }
        }
        if !kind.directory {
            // One process writes a video, GIF or APNG from start to end, in one go.
            if shard.is_some() {
                return Err(CliError::new(
                    &name,
                    format!(
                        "--shard needs a directory output: a {} file holds every frame and is written by \
                         one process in one go, so shards cannot share it; render the shards into a \
                         directory (e.g. -o frames/), then assemble the frames (e.g. with ffmpeg)",
                        kind.describe
                    ),
                ));
            }
            if resume {
                return Err(CliError::new(
                    &name,
                    format!(
                        "--resume needs a directory output: a {} file is written in one go and appears \
                         only when complete, so there is nothing to resume; render into a directory \
                         (e.g. -o frames/) to be able to resume",
                        kind.describe
                    ),
                ));
            }
            atomic::check_destination(&path)?;
        }
        kind.check(&name)?;
        Ok(Output { path, name, kind, resume, shard })
    }

    /// `path` as one file of format `kind`, for a caller that chose the format and checked
    /// its tools itself (the gallery: MP4, or GIF where ffmpeg is missing).
    ///
    /// # Panics
    /// If `kind` is a directory format.
    pub fn file(path: impl Into<PathBuf>, kind: &'static OutputKind) -> Result<Output, CliError> {
        assert!(!kind.directory, "Output::file writes one file");
        let path = path.into();
        atomic::check_destination(&path)?;
        let name = path.display().to_string();
        Ok(Output { path, name, kind, resume: false, shard: None })
    }

    /// The output's path.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Its name in messages.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its format.
    #[must_use]
    pub fn kind(&self) -> &'static OutputKind {
        self.kind
    }

    /// Whether frames already there are kept (directory output).
    #[must_use]
    pub fn resume(&self) -> bool {
        self.resume
    }

    /// The shard `(K, N)` this process renders, if any (directory output).
    #[must_use]
    pub fn shard(&self) -> Option<(u64, u64)> {
        self.shard
    }
}

/// One animation to render.
#[derive(Debug, Clone)]
pub struct Job<'a> {
    /// The animation.
    pub animation: &'a Animation,
    /// Its name in messages (the scene file's, or [`DEFAULT_ANIMATION_NAME`]).
    pub scene_name: &'a str,
    /// Where it goes.
    pub output: Output,
    /// Only frames A through B (inclusive, numbered from 0); `None`: every frame.
    pub frames: Option<(u64, u64)>,
    /// Frames per second instead of the scene's `fps`; the animation then has
    /// round(duration × fps) frames, frame k showing time k/fps.
    pub fps: Option<f64>,
    /// Render options over the scene's `[render]` table (resolved at the first frame to
    /// render, then the same for every frame; `aov` is ignored).
    pub overrides: RenderOverrides,
}

/// What a front end hears of a running [`Job`]; every method has a default that does nothing
/// (warnings: standard error). Called on the thread that called [`run`], in this order.
pub trait AnimateProgress {
    /// Every check passed and the output is about to be created (its file, directory or
    /// encoder process): the moment to install an interrupt handler that removes pending
    /// outputs ([`atomic::abandon_pending`]). An error stops the job before any file exists.
    fn opening(&self, _output: &Output) -> Result<(), CliError> {
        Ok(())
    }

    /// `frames` frames are to be rendered and written now.
    fn start(&self, _frames: usize) {}

    /// Frame `k` was written (frames are written in order).
    fn written(&self, _k: u64) {}

    /// Every frame is written; the output is being finished (ffmpeg drains, the file is synced).
    fn finishing(&self) {}

    /// A warning about the output, a complete line (`NAME: warning: …`).
    fn warning(&self, message: &str) {
        eprintln!("{message}");
    }
}

/// Report nothing (warnings still go to standard error).
#[derive(Debug, Clone, Copy, Default)]
pub struct Quiet;

impl AnimateProgress for Quiet {}

/// What [`run`] did: the figures of `softex animate`'s summary (serializes for
/// `--summary json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AnimateSummary {
    /// The output's name.
    pub output: String,
    /// Its format's name ([`OutputKind::name`]: `mp4`, `webm`, `gif`, `apng`, `frames`).
    pub kind: &'static str,
    /// Frames per second.
    pub fps: f64,
    /// Which frames.
    pub frames: FrameCounts,
    /// Whether frames already there were kept.
    pub resume: bool,
    /// The shard rendered, if any.
    pub shard: Option<Shard>,
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// The size frames are stored at where it differs (video: odd sides padded to even).
    pub padded: Option<Size>,
    /// Sub-samples per pixel.
    pub samples: u32,
    /// The renderer.
    pub renderer: RendererKind,
    /// Seconds in [`run`]: checking the frames, rendering, encoding, finishing the output.
    pub render_s: f64,
}

/// The frames of a [`Job`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FrameCounts {
    /// The first frame of the range asked for.
    pub first: u64,
    /// The last frame of the range asked for (inclusive).
    pub last: u64,
    /// Frames in the whole animation.
    pub total: u64,
    /// Frames rendered and written.
    pub rendered: usize,
    /// Frames of the range (and shard) left as they were because they were already there.
    pub skipped: usize,
}

/// Shard `index` of `count` (from 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Shard {
    /// K, from 1.
    pub index: u64,
    /// N.
    pub count: u64,
}

/// An image size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Size {
    /// Pixels.
    pub width: u32,
    /// Pixels.
    pub height: u32,
}

/// Render `job`: check the frame range, resolve the render options at the first frame, open
/// the output, render the frames a few at a time and write them in order, finish the
/// output. Stops once `cancel` is set, between frames and within a frame's render (the error then
/// [is cancelled](CliError::is_cancelled)); on any error no partial file is left (the finished
/// frames of a directory stay). Installs no signal handler.
pub fn run(
    job: &Job<'_>,
    progress: &dyn AnimateProgress,
    cancel: &AtomicBool,
) -> Result<AnimateSummary, CliError> {
    let started = Instant::now();
    let out = &job.output;
    let plan = plan(job)?;
    let renderer = probe(job, &plan)?;
    let (width, height) = renderer.size();

    progress.opening(out)?;
    let warn = |m: &str| progress.warning(m);
    let spec = SinkSpec {
        path: out.path(),
        name: out.name(),
        size: (width, height),
        fps: plan.fps,
        count: plan.frames.len(),
        total: plan.total,
        warn: &warn,
    };
    let sink = out.kind.open(&spec)?;
    let mut frames = plan.frames;
    let mut skipped = 0;
    if out.resume {
        let before = frames.len();
        frames.retain(|&k| !sink.has(k));
        skipped = before - frames.len();
    }

    progress.start(frames.len());
    write_frames(job, &renderer, plan.fps, &frames, sink.as_ref(), progress, cancel)?;
    progress.finishing();
    let padded = sink.padded();
    sink.finish()?;

    Ok(AnimateSummary {
        output: out.name.clone(),
        kind: out.kind.name,
        fps: plan.fps,
        frames: FrameCounts {
            first: plan.first,
            last: plan.last,
            total: plan.total,
            rendered: frames.len(),
            skipped,
        },
        resume: out.resume,
        shard: out.shard.map(|(index, count)| Shard { index, count }),
        width,
        height,
        padded: padded.map(|(width, height)| Size { width, height }),
        samples: renderer.samples(),
        renderer: renderer.request().renderer,
        render_s: started.elapsed().as_secs_f64(),
    })
}

/// The frame rate, the animation's frame count, the range asked for and the frames selected.
struct Plan {
    fps: f64,
    total: u64,
    first: u64,
    last: u64,
    frames: Vec<u64>,
}

/// Check the frame rate and range against the animation; select the shard's frames.
fn plan(job: &Job<'_>) -> Result<Plan, CliError> {
    let scene_name = job.scene_name;
    let timing = job.animation.timing();
    let fps = job.fps.unwrap_or(timing.fps);
    let total = timing.frames(fps).map_err(|m| CliError::new(scene_name, m))?;
    let (first, last) = job.frames.unwrap_or((0, total - 1));
    if first > last {
        return Err(CliError::new(
            scene_name,
            format!("--frames: {first}..{last} is empty: in A..B, A must not exceed B"),
        ));
    }
    if last >= total {
        return Err(frames_outside(scene_name, first, last, total, timing, fps));
    }
    let selected = |k: &u64| job.output.shard.is_none_or(|(i, n)| k % n == i - 1);
    let frames = (first..=last).filter(selected).collect();
    Ok(Plan { fps, total, first, last, frames })
}

/// The render settings (size, samples) from the scene at the first frame to render.
fn probe(job: &Job<'_>, plan: &Plan) -> Result<Renderer, CliError> {
    let out = &job.output;
    let k = plan.frames.first().copied().unwrap_or(plan.first);
    let t = Timing::frame_time(k, plan.fps);
    let scene = job.animation.scene_at(t).map_err(|e| frame_error(out, k, t, &e.to_string()))?;
    Renderer::resolve(&scene, &job.overrides, out.name())
}

/// Render `frames` and write them in order: each frame a task on the thread pool, which
/// renders and encodes it; this thread writes the finished frames in order (for a directory,
/// moves each file into place: its syncs wait on the disk here, not on a rendering thread)
/// and starts the next frame as each is written. One frame more than threads is in flight,
/// so a thread that finishes finds the next frame waiting, with no pause between windows of
/// frames; memory stays bounded however long the animation.
fn write_frames(
    job: &Job<'_>,
    renderer: &Renderer,
    fps: f64,
    frames: &[u64],
    sink: &dyn FrameSink,
    progress: &dyn AnimateProgress,
    cancel: &AtomicBool,
) -> Result<(), CliError> {
    let out = &job.output;
    let ahead = rayon::current_num_threads().max(1) + 1;
    // Set once this thread stops (an error): frames not yet begun are then skipped.
    let stop = AtomicBool::new(false);
    let render = |k: u64| -> Option<Result<Encoded, CliError>> {
        if stop.load(Ordering::Relaxed) {
            return None;
        }
        if cancel.load(Ordering::Relaxed) {
            return Some(Err(cancelled(out)));
        }
        let t = Timing::frame_time(k, fps);
        let fail = |e: &str| frame_error(out, k, t, e);
        Some((|| {
            let scene = job.animation.scene_at(t).map_err(|e| fail(&e.to_string()))?;
            // A cancel during the render stops it too (the frame is then not written).
            let image = renderer
                .render_cancellable(&scene, false, &|_| {}, cancel)
                .map_err(|e| if cancel.load(Ordering::Relaxed) { cancelled(out) } else { fail(&e) })?
                .image;
            sink.encode(k, image).map_err(|e| fail(&e))
        })())
    };
    let render = &render;
    rayon::in_place_scope(|scope| {
        let (done, finished) = mpsc::channel();
        let start = |i: usize| {
            let done = done.clone();
            scope.spawn(move |_| {
                // A panic is passed on to this thread (re-raised below), which would otherwise
                // wait for the frame for ever.
                let _ = done.send((i, std::panic::catch_unwind(AssertUnwindSafe(|| render(frames[i])))));
            });
        };
        (0..frames.len().min(ahead)).for_each(start);
        // Frames finished out of order, until their turn.
        let mut early: BTreeMap<usize, Option<Result<Encoded, CliError>>> = BTreeMap::new();
        let written = (0..frames.len()).try_for_each(|i| {
            let frame = loop {
                if let Some(f) = early.remove(&i) {
                    break f;
                }
                let (j, f) = next_finished(&finished);
                early.insert(j, f.unwrap_or_else(|panic| std::panic::resume_unwind(panic)));
            };
            let k = frames[i];
            let encoded = frame.expect("frames are skipped only after this thread stops")?;
            // Returning drops the sink, which removes the unfinished file and stops ffmpeg.
            sink.write(encoded).map_err(|e| {
                // A directory's write finishes frame k's own file.
                if out.kind.directory {
                    frame_error(out, k, Timing::frame_time(k, fps), &e.to_string())
                } else {
                    e
                }
            })?;
            progress.written(k);
            if i + ahead < frames.len() {
                start(i + ahead);
            }
            Ok(())
        });
        if written.is_err() {
            stop.store(true, Ordering::Relaxed);
        }
        written
    })
}

/// A frame's outcome, from its task: the frame's index in the job, and its result (`None`:
/// skipped after a stop), or the panic it raised.
type Finished = (usize, std::thread::Result<Option<Result<Encoded, CliError>>>);

/// The next frame to finish. A thread outside the pool (the `softex` binary's, Python's) just
/// waits; a pool thread (a front end that runs the engine inside `ThreadPool::install`) runs
/// pending tasks meanwhile — in a one-thread pool nothing else could run the frames.
fn next_finished(finished: &mpsc::Receiver<Finished>) -> Finished {
    const NAP: std::time::Duration = std::time::Duration::from_millis(1);
    loop {
        if rayon::current_thread_index().is_none() {
            return finished.recv().expect("this thread holds a sender");
        }
        match finished.try_recv() {
            Ok(f) => return f,
            Err(mpsc::TryRecvError::Disconnected) => unreachable!("this thread holds a sender"),
            Err(mpsc::TryRecvError::Empty) => {
                if rayon::yield_now() != Some(rayon::Yield::Executed) {
                    if let Ok(f) = finished.recv_timeout(NAP) {
                        return f;
                    }
                }
            }
        }
    }
}

/// The error for a cancelled job, saying what is kept.
fn cancelled(out: &Output) -> CliError {
    let kept = if out.kind.directory {
        format!("interrupted: the frames finished so far are in {}; rerun with --resume to go on", out.name)
    } else {
        "interrupted: no output written".to_string()
    };
    CliError::cancelled(&out.name, kept)
}

/// The error for a `--frames` range outside the animation, stating the valid range.
fn frames_outside(scene: &str, first: u64, last: u64, total: u64, timing: Timing, fps: f64) -> CliError {
    let asked =
        if first == last { format!("frame {first} is") } else { format!("frames {first}..{last} are") };
    let has = if total == 1 {
        "1 frame, 0 (a still: give the scene a `duration` to animate it)".to_string()
    } else {
        format!("{total} frames, 0..{} ({} s at {fps} fps)", total - 1, timing.duration)
    };
    let scene = if scene == DEFAULT_SCENE_NAME { DEFAULT_ANIMATION_NAME } else { scene };
    CliError::new(scene, format!("--frames: {asked} outside the animation, which has {has}"))
}

/// The error for frame `k` (at time `t`), saying what became of the output.
fn frame_error(out: &Output, k: u64, t: f64, detail: &str) -> CliError {
    let outcome = if out.kind.directory {
        "the frames written before it are kept; fix the scene and rerun with --resume to go on"
    } else {
        "nothing written"
    };
    let name = &out.name;
    CliError::new(name, format!("frame {k} (t = {t} s): {detail}\n{name}: stopped at frame {k}: {outcome}"))
}
