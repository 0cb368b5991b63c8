//! A looping GIF: a 256-colour palette per frame (NeuQuant), the frame delay in whole
//! hundredths of a second. Frames are quantised and LZW-compressed on the worker threads; the
//! file appears only when complete.

use std::fs::File;
use std::io::BufWriter;
use std::sync::Mutex;

use softex::Image;

use super::{buffered, lock, no_tools, Encoded, FrameSink, OutputKind, SinkSpec};
use crate::atomic::AtomicFile;
use crate::error::CliError;

/// A looping GIF.
pub static GIF: OutputKind = OutputKind {
    name: "gif",
    describe: "GIF",
    directory: false,
    extensions: &["gif"],
    accepted: ".gif",
    check_tools: no_tools,
    open_sink: open,
};

/// NeuQuant speed for GIF palettes (1 best to 30 fastest; 10 is the `gif` crate's advice).
const GIF_QUANT_SPEED: i32 = 10;

struct Gif {
    /// Written by [`FrameSink::write`] alone (one thread).
    encoder: Mutex<gif::Encoder<BufWriter<File>>>,
    file: AtomicFile,
    /// Frame delay, hundredths of a second.
    delay: u16,
}

/// Create the file and write the header; warn where the frame rate cannot be kept exactly.
fn open(spec: &SinkSpec<'_>) -> Result<Box<dyn FrameSink>, CliError> {
    let (name, fps, (width, height)) = (spec.name, spec.fps, spec.size);
    let io = |e: &dyn std::fmt::Display| CliError::new(name, format!("cannot write the file: {e}"));
    let mut file = AtomicFile::create(spec.path)?;
    let w =
        u16::try_from(width).map_err(|_| CliError::new(name, "GIF images are at most 65535 pixels wide"))?;
    let h =
        u16::try_from(height).map_err(|_| CliError::new(name, "GIF images are at most 65535 pixels high"))?;
    let mut encoder = gif::Encoder::new(buffered(&mut file, name)?, w, h, &[]).map_err(|e| io(&e))?;
    encoder.set_repeat(gif::Repeat::Infinite).map_err(|e| io(&e))?;
    let delay = (100.0 / fps).round().clamp(1.0, f64::from(u16::MAX)) as u16;
    let shown = 100.0 / f64::from(delay);
    if (shown - fps).abs() > 0.01 * fps || delay < 2 {
        (spec.warn)(&format!(
            "{name}: warning: GIF frame delays are whole hundredths of a second: {fps} fps plays at \
             {shown:.4} fps{}",
            if delay < 2 { ", and browsers slow delays under 0.02 s to 0.1 s" } else { "" }
        ));
    }
    Ok(Box::new(Gif { encoder: Mutex::new(encoder), file, delay }))
}

impl Gif {
    fn error(&self, e: &dyn std::fmt::Display) -> CliError {
        CliError::new(self.file.dest().display(), format!("cannot write the GIF: {e}"))
    }
}

impl FrameSink for Gif {
    fn encode(&self, _k: u64, image: Image) -> Result<Encoded, String> {
        // Sizes were checked to fit u16 when the sink was opened.
        let (w, h) = (image.width as u16, image.height as u16);
        let mut frame = gif::Frame::from_rgb_speed(w, h, &image.to_srgb8(), GIF_QUANT_SPEED);
        frame.delay = self.delay;
        // LZW compression here, in parallel, rather than in the in-order writer.
        frame.make_lzw_pre_encoded();
        Ok(Encoded::new(frame))
    }

    fn write(&self, frame: Encoded) -> Result<(), CliError> {
        let frame: gif::Frame<'static> = frame.take();
        lock(&self.encoder).write_lzw_pre_encoded_frame(&frame).map_err(|e| self.error(&e))
    }

    fn finish(self: Box<Self>) -> Result<(), CliError> {
        let Gif { encoder, file, .. } = *self;
        let err = |e: &dyn std::fmt::Display| {
            CliError::new(file.dest().display(), format!("cannot write the GIF: {e}"))
        };
        let encoder = encoder.into_inner().unwrap_or_else(std::sync::PoisonError::into_inner);
        let buf = encoder.into_inner().map_err(|e| err(&e))?;
        buf.into_inner().map_err(|e| err(&e.error()))?;
        file.commit()
    }
}
