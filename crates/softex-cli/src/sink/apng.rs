//! A looping animated PNG (APNG): 8-bit sRGB frames, the frame delay the closest 16-bit
//! fraction of a second to 1/fps. The file appears only when complete.

use std::fs::File;
use std::io::BufWriter;
use std::sync::Mutex;

use softex::Image;

use super::{buffered, lock, no_tools, Encoded, FrameSink, OutputKind, SinkSpec};
use crate::atomic::AtomicFile;
use crate::error::CliError;

/// A looping animated PNG.
pub static APNG: OutputKind = OutputKind {
    name: "apng",
    describe: "animated PNG",
    directory: false,
    extensions: &["png", "apng"],
    accepted: ".png or .apng (animated PNG)",
    check_tools: no_tools,
    open_sink: open,
};

struct Apng {
    /// Written by [`FrameSink::write`] alone (one thread).
    writer: Mutex<png::Writer<BufWriter<File>>>,
    file: AtomicFile,
}

/// Create the file and write the header (which states the frame count).
fn open(spec: &SinkSpec<'_>) -> Result<Box<dyn FrameSink>, CliError> {
    let (name, (width, height)) = (spec.name, spec.size);
    let io = |e: &dyn std::fmt::Display| CliError::new(name, format!("cannot write the file: {e}"));
    let mut file = AtomicFile::create(spec.path)?;
    let mut enc = png::Encoder::new(buffered(&mut file, name)?, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    let frames = u32::try_from(spec.count.max(1)).map_err(|_| CliError::new(name, "too many frames"))?;
    enc.set_animated(frames, 0).map_err(|e| io(&e))?;
    let (num, den) = apng_delay(spec.fps);
    enc.set_frame_delay(num, den).map_err(|e| io(&e))?;
    let writer = enc.write_header().map_err(|e| io(&e))?;
    Ok(Box::new(Apng { writer: Mutex::new(writer), file }))
}

impl FrameSink for Apng {
    fn encode(&self, _k: u64, image: Image) -> Result<Encoded, String> {
        Ok(Encoded::new(image.to_srgb8()))
    }

    fn write(&self, frame: Encoded) -> Result<(), CliError> {
        let rgb: Vec<u8> = frame.take();
        lock(&self.writer)
            .write_image_data(&rgb)
            .map_err(|e| CliError::new(self.file.dest().display(), format!("cannot write the PNG: {e}")))
    }

    fn finish(self: Box<Self>) -> Result<(), CliError> {
        let Apng { writer, file } = *self;
        writer
            .into_inner()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .finish()
            .map_err(|e| CliError::new(file.dest().display(), format!("cannot write the PNG: {e}")))?;
        file.commit()
    }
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

#[cfg(test)]
mod tests {
    use super::apng_delay;

    #[test]
    fn apng_delays() {
        assert_eq!(apng_delay(20.0), (1, 20));
        assert_eq!(apng_delay(24.0), (1, 24));
        assert_eq!(apng_delay(0.5), (2, 1));
        assert_eq!(apng_delay(29.97), (100, 2997));
        assert_eq!(apng_delay(1e-9), (u16::MAX, 1));
        assert_eq!(apng_delay(1e9), (1, u16::MAX));
    }
}
