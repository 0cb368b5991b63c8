//! `softex animate`: render the frames of an animated scene to a video, a GIF, an animated PNG
//! or a directory of PNG frames.
//!
//! Everything that can be checked without rendering is checked first: the output kind, the
//! flags against it, ffmpeg (for video), the scene, the frame range, the render options. Frames
//! are then rendered in parallel a window at a time (one frame per thread: memory stays bounded
//! however long the animation) and written in order. Files go through [`AtomicFile`]: a video,
//! GIF or APNG appears complete or not at all, and each frame of a directory appears complete,
//! so `--resume` can trust every frame file it finds.

use std::fs::File;
use std::io::{BufWriter, IsTerminal, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, ExitCode, Stdio};
use std::thread::JoinHandle;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use softex::{write_png, Animation, Image, PngDepth, Timing, DEFAULT_SCENE_NAME, MAX_FRAMES};

use crate::atomic::{self, AtomicFile};
use crate::render::ImageArgs;

/// Name of the built-in default animation in messages.
const DEFAULT_ANIMATION_NAME: &str = "<default animation>";

/// NeuQuant speed for GIF palettes (1 best to 30 fastest; 10 is the `gif` crate's advice).
const GIF_QUANT_SPEED: i32 = 10;

/// Lines of ffmpeg's standard error quoted when it fails.
const FFMPEG_TAIL_LINES: usize = 20;

/// The accepted outputs, for messages.
const ACCEPTED: &str = ".mp4 (H.264, needs ffmpeg), .webm (VP9, needs ffmpeg), .gif, .png or .apng \
                        (animated PNG), or a directory of PNG frames (a name without an extension, \
                        an existing directory, or a name ending in /)";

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
}

/// `--frames`: `A..B` (inclusive) or `N`.
fn parse_frames(s: &str) -> Result<(u64, u64), String> {
    let number = |v: &str| -> Result<u64, String> {
        v.trim().parse::<u64>().map_err(|_| {
            format!("`{s}` is not a frame range: write A..B (frames A through B, numbered from 0) or N")
        })
    };
    match s.split_once("..") {
        Some((a, b)) => {
            let (a, b) = (number(a)?, number(b)?);
            if a > b {
                return Err(format!("`{s}` is empty: in A..B, A must not exceed B"));
            }
            Ok((a, b))
        }
        None => number(s).map(|n| (n, n)),
    }
}

/// `--fps`: a finite number > 0.
fn parse_fps(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("the frame rate must be a finite number of frames per second > 0, got {s}")),
    }
}

/// `--shard`: `K/N` with 1 ≤ K ≤ N.
fn parse_shard(s: &str) -> Result<(u64, u64), String> {
    let bad = || format!("`{s}` is not a shard: write K/N with 1 ≤ K ≤ N, e.g. 2/4 (the second of four)");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n) = (k.trim().parse::<u64>().map_err(|_| bad())?, n.trim().parse::<u64>().map_err(|_| bad())?);
    if k == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

/// What the output is, from its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum OutputKind {
    Mp4,
    Webm,
    Gif,
    Apng,
    Frames,
}

impl OutputKind {
    fn from_path(out: &Path) -> Result<OutputKind, String> {
        let text = out.to_string_lossy();
        if text.ends_with('/') || text.ends_with(std::path::MAIN_SEPARATOR) || out.is_dir() {
            return Ok(OutputKind::Frames);
        }
        let Some(ext) = out.extension() else { return Ok(OutputKind::Frames) };
        match ext.to_string_lossy().to_ascii_lowercase().as_str() {
            "mp4" => Ok(OutputKind::Mp4),
            "webm" => Ok(OutputKind::Webm),
            "gif" => Ok(OutputKind::Gif),
            "png" | "apng" => Ok(OutputKind::Apng),
            other => Err(format!(
                "{}: error: unknown output extension `.{other}`: softex animate writes {ACCEPTED}",
                out.display()
            )),
        }
    }

    /// The format, for the summary line.
    fn describe(self) -> &'static str {
        match self {
            OutputKind::Mp4 => "H.264 MP4",
            OutputKind::Webm => "VP9 WebM",
            OutputKind::Gif => "GIF",
            OutputKind::Apng => "animated PNG",
            OutputKind::Frames => "PNG frames",
        }
    }

    /// The ffmpeg encoder and muxer, for video.
    fn ffmpeg(self) -> Option<(&'static str, &'static str)> {
        match self {
            OutputKind::Mp4 => Some(("libx264", "mp4")),
            OutputKind::Webm => Some(("libvpx-vp9", "webm")),
            _ => None,
        }
    }
}

/// Run `softex animate`; the summary line goes to standard error.
pub fn run(args: AnimateArgs) -> Result<ExitCode, String> {
    let started = Instant::now();
    let out = &args.output;
    let name = out.display().to_string();
    let kind = OutputKind::from_path(out)?;
    if kind != OutputKind::Frames {
        // One process writes a video, GIF or APNG from start to end, in one go.
        if args.shard.is_some() {
            return Err(format!(
                "{name}: error: --shard needs a directory output: a {} file holds every frame and is \
                 written by one process in one go, so shards cannot share it; render the shards into \
                 a directory (e.g. -o frames/), then assemble the frames (e.g. with ffmpeg)",
                kind.describe()
            ));
        }
        if args.resume {
            return Err(format!(
                "{name}: error: --resume needs a directory output: a {} file is written in one go and \
                 appears only when complete, so there is nothing to resume; render into a directory \
                 (e.g. -o frames/) to be able to resume",
                kind.describe()
            ));
        }
        atomic::check_destination(out)?;
    }
    if let Some((encoder, _)) = kind.ffmpeg() {
        check_ffmpeg(&name, encoder)?;
    }

    let (scene_name, anim) = match args.scene.as_deref() {
        None => (DEFAULT_ANIMATION_NAME.to_string(), Animation::default_animation()),
        path => crate::load_animation(path)?,
    };
    let timing = anim.timing();
    let fps = args.fps.unwrap_or(timing.fps);
    let exact = (timing.duration * fps).round();
    if exact > MAX_FRAMES as f64 {
        return Err(format!(
            "{scene_name}: error: {} s at {fps} fps is {exact} frames; an animation has at most {MAX_FRAMES}",
            timing.duration
        ));
    }
    let total = timing.frame_count(fps);
    let (first, last) = args.frames.unwrap_or((0, total - 1));
    if last >= total {
        return Err(frames_outside(&scene_name, first, last, total, timing, fps));
    }
    let selected = |k: &u64| args.shard.is_none_or(|(i, n)| k % n == i - 1);
    let mut frames: Vec<u64> = (first..=last).filter(selected).collect();

    // The render settings (size, samples) come from the scene at the first frame to render.
    let probe_frame = frames.first().copied().unwrap_or(first);
    let probe_time = Timing::frame_time(probe_frame, fps);
    let probe = anim
        .scene_at(probe_time)
        .map_err(|e| frame_error(&name, kind, probe_frame, probe_time, &e.to_string()))?;
    let renderer = args.image.renderer(&probe, &name)?;
    drop(probe);
    let (width, height) = renderer.size();

    let digits = (total - 1).to_string().len().max(5);
    let frame_path = |k: u64| out.join(format!("frame_{k:0digits$}.png"));
    let mut skipped = 0;
    if kind == OutputKind::Frames {
        if out.exists() && !out.is_dir() {
            return Err(format!("{name}: error: exists and is not a directory (frames go into a directory)"));
        }
        std::fs::create_dir_all(out)
            .map_err(|e| format!("{name}: error: cannot create the frame directory: {e}"))?;
        if args.resume {
            let before = frames.len();
            frames.retain(|&k| !frame_path(k).is_file());
            skipped = before - frames.len();
        }
    }

    if kind == OutputKind::Frames {
        atomic::set_interrupt_message(format!(
            "interrupted: the frames finished so far are in {name}; rerun with --resume to go on"
        ));
    }
    atomic::remove_on_interrupt()?;
    let mut sink = Sink::open(kind, out, &name, (width, height), fps, frames.len())?;

    let bar = ProgressBar::new(frames.len() as u64);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} frames, {elapsed} elapsed, ETA {eta}")
            .expect("valid template"),
    );
    // One frame per thread at a time: every thread busy, and at most that many images in memory.
    let window = rayon::current_num_threads().max(1);
    let encoding = sink.encoding();
    for chunk in frames.chunks(window) {
        let encoded: Vec<Result<Encoded, String>> = chunk
            .par_iter()
            .map(|&k| {
                let t = Timing::frame_time(k, fps);
                let fail = |e: &str| frame_error(&name, kind, k, t, e);
                let scene = anim.scene_at(t).map_err(|e| fail(&e.to_string()))?;
                let image = renderer.render(&scene, false, &|_| {}).map_err(|e| fail(&e))?.image;
                encoding.encode(image, &frame_path(k)).map_err(|e| fail(&e))
            })
            .collect();
        for e in encoded {
            // Dropping the sink (on `?`) removes the unfinished file and stops ffmpeg.
            sink.write(e?)?;
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let padded = sink.padded();
    sink.finish()?;

    let rendered = frames.len();
    let mut parts = vec![
        kind.describe().to_string(),
        format!("{rendered} frame{} rendered", if rendered == 1 { "" } else { "s" }),
    ];
    if args.resume {
        parts.push(format!("{skipped} skipped (already there)"));
    }
    if (first, last) != (0, total - 1) {
        parts.push(format!("frames {first}..{last} of 0..{}", total - 1));
    }
    if let Some((k, n)) = args.shard {
        parts.push(format!("shard {k}/{n}"));
    }
    parts.push(match padded {
        Some((w, h)) => format!("{width}×{height} (padded to {w}×{h}: yuv420p needs even sides)"),
        None => format!("{width}×{height}"),
    });
    parts.push(format!("{fps} fps"));
    parts.push(format!("{} samples/pixel", renderer.samples()));
    parts.push(format!("{:.2} s", started.elapsed().as_secs_f64()));
    eprintln!("{name}: {}", parts.join(", "));
    Ok(ExitCode::SUCCESS)
}

/// Render every frame of `anim` at `fps` with `renderer` into the file `out`, a video, GIF or
/// APNG (`kind`, not [`OutputKind::Frames`]), the way `softex animate` does: frames in parallel a
/// window at a time, written in order, the file appearing only when complete. `on_frame` runs
/// after each frame is written (for a progress bar). Errors are complete messages naming `out`.
///
/// For `softex gallery`; the caller checks ffmpeg first and installs the interrupt handler.
pub(crate) fn write_animation(
    anim: &Animation,
    renderer: &crate::render::Renderer,
    fps: f64,
    kind: OutputKind,
    out: &Path,
    on_frame: &dyn Fn(),
) -> Result<(), String> {
    assert!(kind != OutputKind::Frames, "write_animation writes one file");
    let name = out.display().to_string();
    let frames: Vec<u64> = (0..anim.timing().frame_count(fps)).collect();
    let mut sink = Sink::open(kind, out, &name, renderer.size(), fps, frames.len())?;
    let encoding = sink.encoding();
    for chunk in frames.chunks(rayon::current_num_threads().max(1)) {
        let encoded: Vec<Result<Encoded, String>> = chunk
            .par_iter()
            .map(|&k| {
                let t = Timing::frame_time(k, fps);
                let fail = |e: &str| frame_error(&name, kind, k, t, e);
                let scene = anim.scene_at(t).map_err(|e| fail(&e.to_string()))?;
                let image = renderer.render(&scene, false, &|_| {}).map_err(|e| fail(&e))?.image;
                encoding.encode(image, out).map_err(|e| fail(&e))
            })
            .collect();
        for e in encoded {
            sink.write(e?)?;
            on_frame();
        }
    }
    sink.finish()
}

/// The error for a `--frames` range outside the animation, stating the valid range.
fn frames_outside(scene: &str, first: u64, last: u64, total: u64, timing: Timing, fps: f64) -> String {
    let asked =
        if first == last { format!("frame {first} is") } else { format!("frames {first}..{last} are") };
    let has = if total == 1 {
        "1 frame, 0 (a still: give the scene a `duration` to animate it)".to_string()
    } else {
        format!("{total} frames, 0..{} ({} s at {fps} fps)", total - 1, timing.duration)
    };
    let scene = if scene == DEFAULT_SCENE_NAME { DEFAULT_ANIMATION_NAME } else { scene };
    format!("{scene}: error: --frames: {asked} outside the animation, which has {has}")
}

/// The error for frame `k` (at time `t`), saying what became of the output.
fn frame_error(name: &str, kind: OutputKind, k: u64, t: f64, detail: &str) -> String {
    let outcome = if kind == OutputKind::Frames {
        "the frames written before it are kept; fix the scene and rerun with --resume to go on"
    } else {
        "nothing written"
    };
    format!("{name}: error: frame {k} (t = {t} s): {detail}\n{name}: stopped at frame {k}: {outcome}")
}

/// Check that ffmpeg runs and has `encoder`, before anything is rendered.
pub(crate) fn check_ffmpeg(name: &str, encoder: &str) -> Result<(), String> {
    let result = Command::new("ffmpeg")
        .args(["-hide_banner", "-encoders"])
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output();
    let o = match result {
        Ok(o) => o,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(format!(
                "{name}: error: writing video needs the `ffmpeg` program, which is not on PATH; install it \
                 (e.g. `apt-get install ffmpeg`), or write a .gif, an animated .png or a directory of PNG \
                 frames, which need no ffmpeg"
            ))
        }
        Err(e) => return Err(format!("{name}: error: cannot run ffmpeg: {e}")),
    };
    let listed =
        String::from_utf8_lossy(&o.stdout).lines().any(|l| l.split_whitespace().nth(1) == Some(encoder));
    if !o.status.success() || !listed {
        return Err(format!(
            "{name}: error: this ffmpeg has no {encoder} encoder (`ffmpeg -encoders` does not list it); \
             install an ffmpeg built with it, or write a .gif, an animated .png or a directory of PNG frames"
        ));
    }
    Ok(())
}

/// A frame made ready for the sink by a worker thread.
enum Encoded {
    /// sRGB bytes, 3 per pixel (padded to even sides for video).
    Rgb(Vec<u8>),
    /// A GIF frame: palette chosen and LZW-compressed.
    Gif(gif::Frame<'static>),
    /// Already in its file (directory output).
    Written,
}

/// How a worker thread turns a rendered image into what [`Sink::write`] takes.
#[derive(Clone, Copy)]
enum Encoding {
    /// Write it to its frame file.
    Frames,
    /// Quantise and compress it (frame delay in hundredths of a second).
    Gif { delay: u16 },
    /// sRGB bytes, grown from `size` to `padded` when given.
    Rgb { size: (u32, u32), padded: Option<(u32, u32)> },
}

impl Encoding {
    /// Prepare one frame (run on worker threads); the error is the reason alone.
    fn encode(self, image: Image, frame_path: &Path) -> Result<Encoded, String> {
        match self {
            Encoding::Frames => {
                let mut file = AtomicFile::create(frame_path)?;
                let mut buf = BufWriter::new(file.file());
                write_png(&image, PngDepth::Eight, false, &mut buf)
                    .map_err(|e| format!("cannot write {}: {e}", frame_path.display()))?;
                buf.flush().map_err(|e| format!("cannot write {}: {e}", frame_path.display()))?;
                drop(buf);
                file.commit()?;
                Ok(Encoded::Written)
            }
            Encoding::Gif { delay } => {
                // Sizes were checked to fit u16 when the sink was opened.
                let (w, h) = (image.width as u16, image.height as u16);
                let mut frame = gif::Frame::from_rgb_speed(w, h, &image.to_srgb8(), GIF_QUANT_SPEED);
                frame.delay = delay;
                // LZW compression here, in parallel, rather than in the in-order writer.
                frame.make_lzw_pre_encoded();
                Ok(Encoded::Gif(frame))
            }
            Encoding::Rgb { size, padded } => {
                let rgb = image.to_srgb8();
                Ok(Encoded::Rgb(match padded {
                    Some(even) => pad_rgb(&rgb, size, even),
                    None => rgb,
                }))
            }
        }
    }
}

/// Where the frames go, in order.
enum Sink {
    Frames,
    Gif {
        encoder: gif::Encoder<BufWriter<File>>,
        file: AtomicFile,
        delay: u16,
    },
    Apng {
        writer: png::Writer<BufWriter<File>>,
        file: AtomicFile,
    },
    Video {
        // Before `file`: dropped first, so ffmpeg is dead before its output is removed.
        ffmpeg: Ffmpeg,
        file: AtomicFile,
        size: (u32, u32),
        padded: Option<(u32, u32)>,
    },
}

impl Sink {
    /// Create the output for `count` frames of `size` at `fps`.
    fn open(
        kind: OutputKind,
        out: &Path,
        name: &str,
        size: (u32, u32),
        fps: f64,
        count: usize,
    ) -> Result<Sink, String> {
        let (width, height) = size;
        let io = |e: &dyn std::fmt::Display| format!("{name}: error: cannot write the file: {e}");
        let clone = |f: &mut AtomicFile| f.file().try_clone().map(BufWriter::new).map_err(|e| io(&e));
        match kind {
            OutputKind::Frames => Ok(Sink::Frames),
            OutputKind::Gif => {
                let mut file = AtomicFile::create(out)?;
                let w = u16::try_from(width)
                    .map_err(|_| format!("{name}: error: GIF images are at most 65535 pixels wide"))?;
                let h = u16::try_from(height)
                    .map_err(|_| format!("{name}: error: GIF images are at most 65535 pixels high"))?;
                let mut encoder = gif::Encoder::new(clone(&mut file)?, w, h, &[]).map_err(|e| io(&e))?;
                encoder.set_repeat(gif::Repeat::Infinite).map_err(|e| io(&e))?;
                let delay = (100.0 / fps).round().clamp(1.0, f64::from(u16::MAX)) as u16;
                let shown = 100.0 / f64::from(delay);
                if (shown - fps).abs() > 0.01 * fps || delay < 2 {
                    eprintln!(
                        "{name}: warning: GIF frame delays are whole hundredths of a second: {fps} fps plays \
                         at {shown:.4} fps{}",
                        if delay < 2 { ", and browsers slow delays under 0.02 s to 0.1 s" } else { "" }
                    );
                }
                Ok(Sink::Gif { encoder, file, delay })
            }
            OutputKind::Apng => {
                let mut file = AtomicFile::create(out)?;
                let mut enc = png::Encoder::new(clone(&mut file)?, width, height);
                enc.set_color(png::ColorType::Rgb);
                enc.set_depth(png::BitDepth::Eight);
                enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
                let frames =
                    u32::try_from(count.max(1)).map_err(|_| format!("{name}: error: too many frames"))?;
                enc.set_animated(frames, 0).map_err(|e| io(&e))?;
                let (num, den) = apng_delay(fps);
                enc.set_frame_delay(num, den).map_err(|e| io(&e))?;
                let writer = enc.write_header().map_err(|e| io(&e))?;
                Ok(Sink::Apng { writer, file })
            }
            OutputKind::Mp4 | OutputKind::Webm => {
                let file = AtomicFile::create(out)?;
                // yuv420p subsamples chroma 2×2: H.264 and VP9 in it need even sides, so the last
                // column or row is repeated.
                let even = (width.next_multiple_of(2), height.next_multiple_of(2));
                let padded = (even != size).then_some(even);
                let ffmpeg = Ffmpeg::spawn(kind, file.temp_path(), even, fps, name)?;
                Ok(Sink::Video { ffmpeg, file, size, padded })
            }
        }
    }

    /// The padded size of a video whose sides are not even.
    fn padded(&self) -> Option<(u32, u32)> {
        match self {
            Sink::Video { padded, .. } => *padded,
            _ => None,
        }
    }

    /// How worker threads prepare frames for this sink.
    fn encoding(&self) -> Encoding {
        match self {
            Sink::Frames => Encoding::Frames,
            Sink::Gif { delay, .. } => Encoding::Gif { delay: *delay },
            Sink::Apng { .. } => Encoding::Rgb { size: (0, 0), padded: None },
            Sink::Video { size, padded, .. } => Encoding::Rgb { size: *size, padded: *padded },
        }
    }

    /// Append the next frame, in order.
    fn write(&mut self, frame: Encoded) -> Result<(), String> {
        match (self, frame) {
            (Sink::Frames, Encoded::Written) => Ok(()),
            (Sink::Gif { encoder, file, .. }, Encoded::Gif(f)) => encoder
                .write_lzw_pre_encoded_frame(&f)
                .map_err(|e| format!("{}: error: cannot write the GIF: {e}", file_name(file))),
            (Sink::Apng { writer, file }, Encoded::Rgb(rgb)) => writer
                .write_image_data(&rgb)
                .map_err(|e| format!("{}: error: cannot write the PNG: {e}", file_name(file))),
            (Sink::Video { ffmpeg, .. }, Encoded::Rgb(rgb)) => ffmpeg.write(&rgb),
            _ => unreachable!("frames are encoded by the sink they are written to"),
        }
    }

    /// Finish the file and move it into place.
    fn finish(self) -> Result<(), String> {
        match self {
            Sink::Frames => Ok(()),
            Sink::Gif { encoder, file, .. } => {
                let err = |e: &dyn std::fmt::Display| {
                    format!("{}: error: cannot write the GIF: {e}", file_name(&file))
                };
                let buf = encoder.into_inner().map_err(|e| err(&e))?;
                buf.into_inner().map_err(|e| err(&e.error()))?;
                file.commit()
            }
            Sink::Apng { writer, file } => {
                let err = |e: &dyn std::fmt::Display| {
                    format!("{}: error: cannot write the PNG: {e}", file_name(&file))
                };
                writer.finish().map_err(|e| err(&e))?;
                file.commit()
            }
            Sink::Video { ffmpeg, file, .. } => {
                ffmpeg.finish()?;
                file.commit()
            }
        }
    }
}

fn file_name(file: &AtomicFile) -> String {
    file.dest().display().to_string()
}

/// `rgb` (`size`, 3 bytes a pixel) grown to `even` by repeating the last column and row.
fn pad_rgb(rgb: &[u8], size: (u32, u32), even: (u32, u32)) -> Vec<u8> {
    let (w, h) = (size.0 as usize, size.1 as usize);
    let (ew, eh) = (even.0 as usize, even.1 as usize);
    let mut out = Vec::with_capacity(ew * eh * 3);
    for y in 0..eh {
        let row = &rgb[3 * w * y.min(h - 1)..3 * w * (y.min(h - 1) + 1)];
        out.extend_from_slice(row);
        for _ in w..ew {
            out.extend_from_slice(&row[3 * (w - 1)..]);
        }
    }
    out
}

/// The APNG frame delay `num/den` seconds closest to `1/fps` with both terms 16-bit (the best
/// rational approximation, from the continued fraction of `1/fps`).
fn apng_delay(fps: f64) -> (u16, u16) {
    let limit = u64::from(u16::MAX);
    let (mut p0, mut q0, mut p1, mut q1) = (0u64, 1u64, 1u64, 0u64);
    let mut r = 1.0 / fps;
    for _ in 0..64 {
        let a = r.floor();
        if a > limit as f64 {
            break;
        }
        let (p2, q2) = (a as u64 * p1 + p0, a as u64 * q1 + q0);
        if p2 > limit || q2 > limit {
            break;
        }
        (p0, q0, p1, q1) = (p1, q1, p2, q2);
        let frac = r - a;
        if frac < 1e-12 {
            break;
        }
        r = 1.0 / frac;
    }
    match (p1, q1) {
        (_, 0) => (u16::MAX, 1), // slower than one frame in 65535 s
        (0, _) => (1, u16::MAX), // faster than 65535 fps
        (p, q) => (p as u16, q as u16),
    }
}

/// An ffmpeg process encoding raw RGB frames from its standard input into a file.
struct Ffmpeg {
    child: Child,
    stdin: Option<ChildStdin>,
    /// Collects standard error (so ffmpeg never blocks on it), for the failure message.
    stderr: Option<JoinHandle<Vec<u8>>>,
    name: String,
    done: bool,
}

impl Ffmpeg {
    /// Start ffmpeg writing `kind` to `path` from frames of `size` at `fps`.
    fn spawn(
        kind: OutputKind,
        path: &Path,
        size: (u32, u32),
        fps: f64,
        name: &str,
    ) -> Result<Ffmpeg, String> {
        let (encoder, muxer) = kind.ffmpeg().expect("a video kind");
        let mut cmd = Command::new("ffmpeg");
        cmd.args(["-hide_banner", "-nostats", "-loglevel", "error", "-y"])
            .args(["-f", "rawvideo", "-pixel_format", "rgb24"])
            .args(["-video_size", &format!("{}x{}", size.0, size.1)])
            .args(["-framerate", &fps.to_string(), "-i", "pipe:0", "-an"])
            // The frames are sRGB: convert with, and tag, BT.709 so players show the same colours.
            .args(["-vf", "scale=out_color_matrix=bt709:out_range=tv", "-pix_fmt", "yuv420p"])
            .args(["-colorspace", "bt709", "-color_primaries", "bt709", "-color_trc", "iec61966-2-1"])
            .args(["-c:v", encoder]);
        match kind {
            OutputKind::Mp4 => cmd.args(["-preset", "medium", "-crf", "18", "-movflags", "+faststart"]),
            _ => cmd.args(["-crf", "32", "-b:v", "0", "-row-mt", "1", "-deadline", "good", "-cpu-used", "2"]),
        };
        // The temporary file's name ends in .tmp: name the container.
        cmd.args(["-f", muxer]).arg(path);
        cmd.stdin(Stdio::piped()).stdout(Stdio::null()).stderr(Stdio::piped());
        #[cfg(unix)]
        {
            // Its own process group: a Ctrl-C reaches softex alone, whose handler kills ffmpeg
            // before removing the file (ffmpeg's own handler would finish the file instead).
            use std::os::unix::process::CommandExt;
            cmd.process_group(0);
        }
        let mut child = cmd.spawn().map_err(|e| format!("{name}: error: cannot start ffmpeg: {e}"))?;
        atomic::register_child(&child);
        let stdin = child.stdin.take();
        let mut err = child.stderr.take().expect("piped");
        let stderr = std::thread::spawn(move || {
            let mut buf = Vec::new();
            let _ = err.read_to_end(&mut buf);
            buf
        });
        Ok(Ffmpeg { child, stdin, stderr: Some(stderr), name: name.to_string(), done: false })
    }

    fn write(&mut self, rgb: &[u8]) -> Result<(), String> {
        let stdin = self.stdin.as_mut().expect("open until finish");
        if stdin.write_all(rgb).is_err() {
            // ffmpeg stopped reading: it failed, and its standard error says why.
            return Err(self.wait().err().unwrap_or_else(|| {
                format!("{}: error: ffmpeg stopped reading frames before the end", self.name)
            }));
        }
        Ok(())
    }

    /// Close its input and wait for it; an error quotes the end of its standard error.
    fn wait(&mut self) -> Result<(), String> {
        self.stdin = None; // end of input
        let status = atomic::wait_child(&mut self.child);
        self.done = true;
        let log = self.stderr.take().and_then(|h| h.join().ok()).unwrap_or_default();
        let log = String::from_utf8_lossy(&log);
        let lines: Vec<&str> = log.lines().filter(|l| !l.trim().is_empty()).collect();
        let tail = lines[lines.len().saturating_sub(FFMPEG_TAIL_LINES)..].join("\n");
        match status {
            Ok(s) if s.success() => Ok(()),
            Ok(s) => Err(format!(
                "{}: error: ffmpeg failed ({s}){}",
                self.name,
                if tail.is_empty() { String::new() } else { format!(":\n{tail}") }
            )),
            Err(e) => Err(format!("{}: error: cannot wait for ffmpeg: {e}", self.name)),
        }
    }

    fn finish(mut self) -> Result<(), String> {
        self.wait()
    }
}

impl Drop for Ffmpeg {
    fn drop(&mut self) {
        if !self.done {
            // An error elsewhere: stop ffmpeg rather than let it finish a file to be removed.
            let _ = self.child.kill();
            self.stdin = None;
            let _ = atomic::wait_child(&mut self.child);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_ranges() {
        assert_eq!(parse_frames("1..3"), Ok((1, 3)));
        assert_eq!(parse_frames(" 4 "), Ok((4, 4)));
        assert_eq!(parse_frames("2..2"), Ok((2, 2)));
        assert!(parse_frames("3..1").unwrap_err().contains("A must not exceed B"));
        assert!(parse_frames("-1..3").unwrap_err().contains("write A..B"));
        assert!(parse_frames("1..").unwrap_err().contains("write A..B"));
        assert!(parse_frames("x").is_err());
    }

    #[test]
    fn shards() {
        assert_eq!(parse_shard("1/2"), Ok((1, 2)));
        assert_eq!(parse_shard("3/3"), Ok((3, 3)));
        for bad in ["0/2", "3/2", "1", "a/b", "1/0"] {
            assert!(parse_shard(bad).unwrap_err().contains("K/N"), "{bad}");
        }
    }

    #[test]
    fn output_kinds() {
        let k = |s: &str| OutputKind::from_path(Path::new(s));
        assert_eq!(k("a.MP4"), Ok(OutputKind::Mp4));
        assert_eq!(k("a.webm"), Ok(OutputKind::Webm));
        assert_eq!(k("a.gif"), Ok(OutputKind::Gif));
        assert_eq!(k("a.png"), Ok(OutputKind::Apng));
        assert_eq!(k("a.apng"), Ok(OutputKind::Apng));
        assert_eq!(k("frames"), Ok(OutputKind::Frames));
        assert_eq!(k("frames.v2/"), Ok(OutputKind::Frames));
        assert!(k("a.avi").unwrap_err().contains("unknown output extension `.avi`"));
    }

    #[test]
    fn apng_delays() {
        assert_eq!(apng_delay(20.0), (1, 20));
        assert_eq!(apng_delay(24.0), (1, 24));
        assert_eq!(apng_delay(0.5), (2, 1));
        assert_eq!(apng_delay(29.97), (100, 2997));
        assert_eq!(apng_delay(1e-9), (u16::MAX, 1));
        assert_eq!(apng_delay(1e9), (1, u16::MAX));
    }

    #[test]
    fn padding_repeats_the_last_column_and_row() {
        // 1×1 red → 2×2 red; 3×1 → 4×2.
        assert_eq!(pad_rgb(&[9, 0, 0], (1, 1), (2, 2)), [9, 0, 0].repeat(4));
        let row = [1, 1, 1, 2, 2, 2, 3, 3, 3];
        let padded = pad_rgb(&row, (3, 1), (4, 2));
        let want: Vec<u8> = [1, 1, 1, 2, 2, 2, 3, 3, 3, 3, 3, 3].repeat(2);
        assert_eq!(padded, want);
    }
}
