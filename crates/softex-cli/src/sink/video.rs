//! Video through ffmpeg: H.264 MP4 and VP9 WebM, yuv420p, BT.709. Frames go to ffmpeg's
//! standard input as raw sRGB bytes (odd sides padded to even ones, which yuv420p needs);
//! ffmpeg writes the output's temporary file, which appears only when ffmpeg succeeds.
//!
//! ffmpeg runs in a process group of its own and is registered with
//! [`atomic::register_child`], so an interrupt handler kills it before removing the file.

use std::io::{Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::Mutex;
use std::thread::JoinHandle;

use softex::Image;

use super::{lock, Encoded, FrameSink, OutputKind, SinkSpec};
use crate::atomic::{self, AtomicFile};
use crate::error::CliError;

/// H.264 video in an MP4 container.
pub static MP4: OutputKind = OutputKind {
    name: "mp4",
    describe: "H.264 MP4",
    directory: false,
    extensions: &["mp4"],
    accepted: ".mp4 (H.264, needs ffmpeg)",
    check_tools: |name| check_ffmpeg(name, H264.encoder),
    open_sink: |spec| open(spec, &H264),
};

/// VP9 video in a WebM container.
pub static WEBM: OutputKind = OutputKind {
    name: "webm",
    describe: "VP9 WebM",
    directory: false,
    extensions: &["webm"],
    accepted: ".webm (VP9, needs ffmpeg)",
    check_tools: |name| check_ffmpeg(name, VP9.encoder),
    open_sink: |spec| open(spec, &VP9),
};

/// An ffmpeg encoder, its container and its settings.
struct Codec {
    encoder: &'static str,
    muxer: &'static str,
    options: &'static [&'static str],
}

const H264: Codec = Codec {
    encoder: "libx264",
    muxer: "mp4",
    options: &["-preset", "medium", "-crf", "18", "-movflags", "+faststart"],
};

const VP9: Codec = Codec {
    encoder: "libvpx-vp9",
    muxer: "webm",
    options: &["-crf", "32", "-b:v", "0", "-row-mt", "1", "-deadline", "good", "-cpu-used", "2"],
};

/// Lines of ffmpeg's standard error quoted when it fails.
const FFMPEG_TAIL_LINES: usize = 20;

struct Video {
    // Before `file`: dropped first, so ffmpeg is dead before its output is removed.
    /// Written by [`FrameSink::write`] alone (one thread).
    ffmpeg: Mutex<Ffmpeg>,
    file: AtomicFile,
    size: (u32, u32),
    padded: Option<(u32, u32)>,
}

/// Create the temporary file and start ffmpeg writing it.
fn open(spec: &SinkSpec<'_>, codec: &Codec) -> Result<Box<dyn FrameSink>, CliError> {
    let file = AtomicFile::create(spec.path)?;
    let (width, height) = spec.size;
    // yuv420p subsamples chroma 2×2: H.264 and VP9 in it need even sides, so the last column
    // or row is repeated.
    let even = (width.next_multiple_of(2), height.next_multiple_of(2));
    let padded = (even != spec.size).then_some(even);
    let ffmpeg = Ffmpeg::spawn(codec, file.temp_path(), even, spec.fps, spec.name)?;
    Ok(Box::new(Video { ffmpeg: Mutex::new(ffmpeg), file, size: spec.size, padded }))
}

impl FrameSink for Video {
    fn encode(&self, _k: u64, image: Image) -> Result<Encoded, String> {
        let rgb = image.to_srgb8();
        Ok(Encoded::new(match self.padded {
            Some(even) => pad_rgb(&rgb, self.size, even),
            None => rgb,
        }))
    }

    fn write(&self, frame: Encoded) -> Result<(), CliError> {
        lock(&self.ffmpeg).write(&frame.take::<Vec<u8>>())
    }

    fn finish(self: Box<Self>) -> Result<(), CliError> {
        let Video { ffmpeg, file, .. } = *self;
        ffmpeg.into_inner().unwrap_or_else(std::sync::PoisonError::into_inner).finish()?;
        file.commit()
    }

    fn padded(&self) -> Option<(u32, u32)> {
        self.padded
    }
}

/// Check that ffmpeg runs and has `encoder`, before anything is rendered; errors are about
/// `name`.
pub fn check_ffmpeg(name: &str, encoder: &str) -> Result<(), CliError> {
    let result = Command::new("ffmpeg")
        .args(["-hide_banner", "-encoders"])
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output();
    let o = match result {
        Ok(o) => o,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(CliError::new(
                name,
                "writing video needs the `ffmpeg` program, which is not on PATH; install it (e.g. \
                 `apt-get install ffmpeg`), or write a .gif, an animated .png or a directory of PNG \
                 frames, which need no ffmpeg",
            ))
        }
        Err(e) => return Err(CliError::new(name, format!("cannot run ffmpeg: {e}"))),
    };
    let listed =
        String::from_utf8_lossy(&o.stdout).lines().any(|l| l.split_whitespace().nth(1) == Some(encoder));
    if !o.status.success() || !listed {
        return Err(CliError::new(
            name,
            format!(
                "this ffmpeg has no {encoder} encoder (`ffmpeg -encoders` does not list it); install an \
                 ffmpeg built with it, or write a .gif, an animated .png or a directory of PNG frames"
            ),
        ));
    }
    Ok(())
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
    /// Start ffmpeg writing `codec` to `path` from frames of `size` at `fps`.
    fn spawn(codec: &Codec, path: &Path, size: (u32, u32), fps: f64, name: &str) -> Result<Ffmpeg, CliError> {
        let mut cmd = Command::new("ffmpeg");
        cmd.args(["-hide_banner", "-nostats", "-loglevel", "error", "-y"])
            .args(["-f", "rawvideo", "-pixel_format", "rgb24"])
            .args(["-video_size", &format!("{}x{}", size.0, size.1)])
            .args(["-framerate", &fps.to_string(), "-i", "pipe:0", "-an"])
            // The frames are sRGB (BT.709 primaries): converted with the BT.709 matrix to limited
            // range, and tagged BT.709 throughout — primaries, transfer, matrix, range — the tags
            // players and editors expect of HD video and show without conversion, so the video
            // looks like the PNG frames. (The sRGB transfer tag, iec61966-2-1, is one that
            // players treat unevenly.)
            .args(["-vf", "scale=out_color_matrix=bt709:out_range=tv", "-pix_fmt", "yuv420p"])
            .args(["-colorspace", "bt709", "-color_primaries", "bt709", "-color_trc", "bt709"])
            .args(["-color_range", "tv"])
            .args(["-c:v", codec.encoder])
            .args(codec.options);
        // The temporary file's name ends in .tmp: name the container.
        cmd.args(["-f", codec.muxer]).arg(path);
        cmd.stdin(Stdio::piped()).stdout(Stdio::null()).stderr(Stdio::piped());
        #[cfg(unix)]
        {
            // Its own process group: a Ctrl-C reaches softex alone, whose handler kills ffmpeg
            // before removing the file (ffmpeg's own handler would finish the file instead).
            use std::os::unix::process::CommandExt;
            cmd.process_group(0);
        }
        let mut child = cmd.spawn().map_err(|e| CliError::new(name, format!("cannot start ffmpeg: {e}")))?;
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

    fn write(&mut self, rgb: &[u8]) -> Result<(), CliError> {
        let stdin = self.stdin.as_mut().expect("open until finish");
        if stdin.write_all(rgb).is_err() {
            // ffmpeg stopped reading: it failed, and its standard error says why.
            return Err(self.wait().err().unwrap_or_else(|| {
                CliError::new(&self.name, "ffmpeg stopped reading frames before the end")
            }));
        }
        Ok(())
    }

    /// Close its input and wait for it; an error quotes the end of its standard error.
    fn wait(&mut self) -> Result<(), CliError> {
        self.stdin = None; // end of input
        let status = atomic::wait_child(&mut self.child);
        self.done = true;
        let log = self.stderr.take().and_then(|h| h.join().ok()).unwrap_or_default();
        let log = String::from_utf8_lossy(&log);
        let lines: Vec<&str> = log.lines().filter(|l| !l.trim().is_empty()).collect();
        let tail = lines[lines.len().saturating_sub(FFMPEG_TAIL_LINES)..].join("\n");
        match status {
            Ok(s) if s.success() => Ok(()),
            Ok(s) => Err(CliError::new(
                &self.name,
                format!(
                    "ffmpeg failed ({s}){}",
                    if tail.is_empty() { String::new() } else { format!(":\n{tail}") }
                ),
            )),
            Err(e) => Err(CliError::new(&self.name, format!("cannot wait for ffmpeg: {e}"))),
        }
    }

    fn finish(mut self) -> Result<(), CliError> {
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
    use super::pad_rgb;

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
