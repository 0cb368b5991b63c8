//! A directory of PNG frames, `frame_00000.png`, `frame_00001.png`, … numbered by frame index
//! (at least 5 digits): each frame is encoded into its temporary file by the thread that
//! rendered it and moved into place atomically (synced, renamed) by the engine's writing
//! thread, in order, so every frame file is complete, `--resume` can trust the ones it finds,
//! and `--shard`s can share one directory.

use std::io::{BufWriter, Write};
use std::path::PathBuf;

use softex::{write_png, Image, PngDepth};

use super::{no_tools, Encoded, FrameSink, OutputKind, SinkSpec};
use crate::atomic::AtomicFile;
use crate::error::CliError;

/// A directory of PNG frames.
pub static FRAMES: OutputKind = OutputKind {
    name: "frames",
    describe: "PNG frames",
    directory: true,
    extensions: &[],
    accepted: "a directory of PNG frames (a name without an extension, an existing directory, or a \
               name ending in /)",
    check_tools: no_tools,
    open_sink: open,
};

struct Frames {
    dir: PathBuf,
    /// Digits of the frame numbers.
    digits: usize,
}

/// Create the directory (and its parents) if missing.
fn open(spec: &SinkSpec<'_>) -> Result<Box<dyn FrameSink>, CliError> {
    let out = spec.path;
    if out.exists() && !out.is_dir() {
        return Err(CliError::new(spec.name, "exists and is not a directory (frames go into a directory)"));
    }
    std::fs::create_dir_all(out)
        .map_err(|e| CliError::new(spec.name, format!("cannot create the frame directory: {e}")))?;
    let digits = (spec.total - 1).to_string().len().max(5);
    Ok(Box::new(Frames { dir: out.to_path_buf(), digits }))
}

impl Frames {
    fn path(&self, k: u64) -> PathBuf {
        self.dir.join(format!("frame_{k:0width$}.png", width = self.digits))
    }
}

impl FrameSink for Frames {
    fn encode(&self, k: u64, image: Image) -> Result<Encoded, String> {
        let path = self.path(k);
        let mut file = AtomicFile::create(&path).map_err(|e| e.to_string())?;
        let mut buf = BufWriter::new(file.file());
        write_png(&image, PngDepth::Eight, false, &mut buf)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        buf.flush().map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        drop(buf);
        // Synced and renamed by `write`, on the engine's thread: the disk wait (two syncs a
        // frame) then holds up no rendering thread. Dropped unwritten, the file is removed.
        Ok(Encoded::new(file))
    }

    /// Move the frame's file into place. An error is about that frame, the engine says which.
    fn write(&self, frame: Encoded) -> Result<(), CliError> {
        frame.take::<AtomicFile>().commit()
    }

    fn finish(self: Box<Self>) -> Result<(), CliError> {
        Ok(())
    }

    fn has(&self, k: u64) -> bool {
        self.path(k).is_file()
    }
}
