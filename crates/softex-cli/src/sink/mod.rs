//! Animation outputs, one file per format: a format's [`OutputKind`] (its names, how an output
//! name selects it, what it needs, how to open it) and its [`FrameSink`] (how a frame is
//! encoded on a worker thread and written in order); [`sink_for`] picks the format from the
//! output's name.
//!
//! To add a format: a file here with its `pub static` [`OutputKind`] and a [`FrameSink`], and
//! its line in `FILE_KINDS` (in this file).

mod apng;
mod frames;
mod gif;
mod video;

use std::any::Any;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::sync::{Mutex, MutexGuard};

use softex::Image;

use crate::atomic::AtomicFile;
use crate::error::CliError;

pub use self::apng::APNG;
pub use self::frames::FRAMES;
pub use self::gif::GIF;
pub use self::video::{check_ffmpeg, MP4, WEBM};

/// The file formats, in the order the accepted outputs are listed; a name's extension picks one.
/// A directory ([`FRAMES`]) is what a name ending in `/`, an existing directory or a name
/// without an extension gives.
static FILE_KINDS: &[&OutputKind] = &[&MP4, &WEBM, &GIF, &APNG];

/// An animation output format.
#[derive(Debug)]
pub struct OutputKind {
    /// Its name in `--summary json` (`"mp4"`).
    pub name: &'static str,
    /// What it is, in the summary line (`"H.264 MP4"`).
    pub describe: &'static str,
    /// A directory of frame files (each complete on its own, so `--resume` and `--shard`
    /// apply) rather than one file written in one go.
    pub directory: bool,
    /// The extensions (lower case) that select it.
    extensions: &'static [&'static str],
    /// How the list of accepted outputs names it.
    accepted: &'static str,
    /// Checks that it can be written at all (the tools it needs), for output `name`.
    check_tools: fn(name: &str) -> Result<(), CliError>,
    /// Creates the output.
    open_sink: fn(spec: &SinkSpec<'_>) -> Result<Box<dyn FrameSink>, CliError>,
}

impl OutputKind {
    /// Check, before anything is read or rendered, that the tools this format needs are there
    /// (ffmpeg for video); errors are about `name`.
    pub fn check(&self, name: &str) -> Result<(), CliError> {
        (self.check_tools)(name)
    }

    /// Create the output (its file, directory or encoder process) for the frames `spec` says.
    pub fn open(&self, spec: &SinkSpec<'_>) -> Result<Box<dyn FrameSink>, CliError> {
        (self.open_sink)(spec)
    }
}

/// What a sink is opened for.
pub struct SinkSpec<'a> {
    /// The output.
    pub path: &'a Path,
    /// The output's name in messages.
    pub name: &'a str,
    /// Frame width and height, pixels.
    pub size: (u32, u32),
    /// Frames per second.
    pub fps: f64,
    /// Frames that will be written.
    pub count: usize,
    /// Frames in the whole animation (how frame files are numbered).
    pub total: u64,
    /// Where warnings about the output go (`NAME: warning: …`).
    pub warn: &'a dyn Fn(&str),
}

/// Where the frames of an animation go: encoded in parallel, written in order.
///
/// The animation engine renders a few frames at once, calls [`encode`](FrameSink::encode) on
/// the thread that rendered each, [`write`](FrameSink::write)s them in frame order from its own
/// thread while the next ones render, and [`finish`](FrameSink::finish)es the output after the
/// last. Dropping a sink unfinished (an error, a cancel) leaves no partial output.
pub trait FrameSink: Sync {
    /// Make frame `k`'s image ready to write (quantise, compress, convert; or write its own
    /// file). Runs on worker threads; the error is the reason alone.
    fn encode(&self, k: u64, image: Image) -> Result<Encoded, String>;

    /// Append the next encoded frame, in order. Called from one thread only (the engine's),
    /// while [`encode`](FrameSink::encode) runs on others: hence `&self`.
    fn write(&self, frame: Encoded) -> Result<(), CliError>;

    /// Finish the output and move it into place.
    fn finish(self: Box<Self>) -> Result<(), CliError>;

    /// Whether frame `k` is already there, complete (for `--resume`).
    fn has(&self, _k: u64) -> bool {
        false
    }

    /// The size the frames are stored at, where it differs from the rendered size.
    fn padded(&self) -> Option<(u32, u32)> {
        None
    }
}

/// A sink's writer state, locked by its one writing thread (a panic elsewhere leaves it as it
/// was).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A frame made ready by one sink's [`FrameSink::encode`], for the same sink's
/// [`FrameSink::write`].
pub struct Encoded(Box<dyn Any + Send>);

impl Encoded {
    /// Wrap a sink's own encoded frame.
    pub fn new<T: Any + Send>(frame: T) -> Encoded {
        Encoded(Box::new(frame))
    }

    /// Unwrap it, as the type the sink encoded.
    ///
    /// # Panics
    /// If it was encoded by another kind of sink.
    #[must_use]
    pub fn take<T: Any>(self) -> T {
        *self.0.downcast().expect("frames are encoded by the sink they are written to")
    }
}

/// The format that writes the output `out`, from its name: a directory of frames for a name
/// ending in `/`, an existing directory or a name without an extension; else by extension,
/// in any case.
pub fn sink_for(out: &Path) -> Result<&'static OutputKind, CliError> {
    let text = out.to_string_lossy();
    if text.ends_with('/') || text.ends_with(std::path::MAIN_SEPARATOR) || out.is_dir() {
        return Ok(&FRAMES);
    }
    let Some(ext) = out.extension() else { return Ok(&FRAMES) };
    let ext = ext.to_string_lossy().to_ascii_lowercase();
    FILE_KINDS.iter().copied().find(|k| k.extensions.contains(&ext.as_str())).ok_or_else(|| {
        CliError::new(
            out.display(),
            format!("unknown output extension `.{ext}`: softex animate writes {}", accepted()),
        )
    })
}

/// The accepted outputs, for messages.
fn accepted() -> String {
    let files: Vec<&str> = FILE_KINDS.iter().map(|k| k.accepted).collect();
    format!("{}, or {}", files.join(", "), FRAMES.accepted)
}

/// For formats that need nothing but this program.
fn no_tools(_name: &str) -> Result<(), CliError> {
    Ok(())
}

/// A second, buffered handle on an output's temporary file, for an encoder that owns its
/// writer.
fn buffered(file: &mut AtomicFile, name: &str) -> Result<BufWriter<File>, CliError> {
    file.file()
        .try_clone()
        .map(BufWriter::new)
        .map_err(|e| CliError::new(name, format!("cannot write the file: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_kinds() {
        let k = |s: &str| sink_for(Path::new(s)).map(|k| k.name);
        assert_eq!(k("a.MP4"), Ok("mp4"));
        assert_eq!(k("a.webm"), Ok("webm"));
        assert_eq!(k("a.gif"), Ok("gif"));
        assert_eq!(k("a.png"), Ok("apng"));
        assert_eq!(k("a.apng"), Ok("apng"));
        assert_eq!(k("frames"), Ok("frames"));
        assert_eq!(k("frames.v2/"), Ok("frames"));
        let e = k("a.avi").unwrap_err().to_string();
        assert_eq!(
            e,
            "a.avi: error: unknown output extension `.avi`: softex animate writes .mp4 (H.264, needs \
             ffmpeg), .webm (VP9, needs ffmpeg), .gif, .png or .apng (animated PNG), or a directory of \
             PNG frames (a name without an extension, an existing directory, or a name ending in /)"
        );
    }

    #[test]
    fn only_directories_are_directories() {
        for k in FILE_KINDS {
            assert!(!k.directory, "{}", k.name);
            assert!(!k.extensions.is_empty(), "{}", k.name);
        }
        assert!(FRAMES.directory);
    }
}
