//! Images: linear RGB float pixels, and their sRGB encodings.

use glam::Vec3;
use rayon::prelude::*;

/// A linear-RGB image with coverage alpha, row-major from the top-left.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height` linear RGB pixels.
    pub pixels: Vec<Vec3>,
    /// Coverage per pixel, 0..1 (1 where the surface covers the pixel).
    pub alpha: Vec<f32>,
}

impl Image {
    /// An image filled with `color`, alpha 0.
    #[must_use]
    pub fn new(width: u32, height: u32, color: Vec3) -> Image {
        let n = width as usize * height as usize;
        Image { width, height, pixels: vec![color; n], alpha: vec![0.0; n] }
    }

    /// Pixel `(x, y)`.
    #[must_use]
    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[(x + self.width * y) as usize]
    }

    /// 8-bit sRGB, 3 bytes a pixel: [`linear_to_srgb8`] of each channel.
    #[must_use]
    pub fn to_srgb8(&self) -> Vec<u8> {
        self.to_srgb8_with_alpha(false)
    }

    /// 8-bit sRGB, 3 bytes a pixel, or 4 with `alpha` (coverage, `round(255·a)`).
    #[must_use]
    pub fn to_srgb8_with_alpha(&self, alpha: bool) -> Vec<u8> {
        const ROWS: usize = 4096;
        let c = if alpha { 4 } else { 3 };
        let mut out = vec![0u8; c * self.pixels.len()];
        out.par_chunks_mut(c * ROWS)
            .zip(self.pixels.par_chunks(ROWS))
            .zip(self.alpha.par_chunks(ROWS))
            .for_each(|((out, px), a)| {
                for ((o, p), a) in out.chunks_exact_mut(c).zip(px).zip(a) {
                    o[..3].copy_from_slice(&p.to_array().map(linear_to_srgb8));
                    if alpha {
                        o[3] = (a.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
                    }
                }
            });
        out
    }

    /// 16-bit sRGB, 3 samples a pixel.
    #[must_use]
    pub fn to_srgb16(&self) -> Vec<u16> {
        self.pixels
            .iter()
            .flat_map(|p| p.to_array().map(|c| (linear_to_srgb(c) * 65535.0 + 0.5) as u16))
            .collect()
    }
}

/// The sRGB transfer function (IEC 61966-2-1), clamped to 0..1.
#[must_use]
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) };
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// `linear_to_srgb(c)` as an 8-bit value, `(linear_to_srgb(c)·255 + 0.5)` truncated, without
/// a `powf`: the count of the 255 thresholds at or below `c` (each the least `f32` at which
/// that formula reaches the next byte, found once by bisection on it), which is the formula's
/// value because the formula does not decrease.
#[must_use]
#[inline]
pub fn linear_to_srgb8(c: f32) -> u8 {
    // NaN, −0 and below to +0; above 1 to 1.
    let c = if c > 0.0 { c.min(1.0) } else { 0.0 };
    let (t, start) = srgb8_tables();
    // Start from the count at the bottom of `c`'s bucket (its `f32` bit pattern less the low
    // BUCKET_BITS bits: a relative width under 1/512, over which the formula rises by less than
    // a quarter of a byte); this loop then runs at most once, and its result is the count
    // whatever the bucket holds.
    let mut b = usize::from(start[(c.to_bits() >> BUCKET_BITS) as usize]);
    while t[b] <= c {
        b += 1;
    }
    b as u8
}

/// Low bits of an `f32` dropped to find its [`linear_to_srgb8`] bucket.
const BUCKET_BITS: u32 = 14;
/// Buckets of `[0, 1]` (the bit patterns of `0.0..=1.0`, shifted).
const BUCKETS: usize = (0x3F80_0000 >> BUCKET_BITS) + 1;

/// The thresholds ([`srgb8_thresholds`]) and, per bucket, the count of thresholds at or below
/// its least value.
fn srgb8_tables() -> (&'static [f32; 256], &'static [u8; BUCKETS]) {
    static START: std::sync::OnceLock<Box<[u8; BUCKETS]>> = std::sync::OnceLock::new();
    let t = srgb8_thresholds();
    let start = START.get_or_init(|| {
        let mut start = Box::new([0u8; BUCKETS]);
        for (i, s) in start.iter_mut().enumerate() {
            let lo = f32::from_bits((i as u32) << BUCKET_BITS);
            *s = t[..255].partition_point(|&x| x <= lo) as u8;
        }
        start
    });
    (t, start)
}

/// `t[k]`: the least `f32` in `[0, 1]` where the 8-bit formula gives more than `k`; `t[255]`
/// is infinite.
fn srgb8_thresholds() -> &'static [f32; 256] {
    static TABLE: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let byte = |c: f32| (linear_to_srgb(c) * 255.0 + 0.5) as u8;
        let mut t = [f32::INFINITY; 256];
        for (k, slot) in t.iter_mut().enumerate().take(255) {
            // Bisect on the bit patterns of non-negative floats (ordered like the values).
            let (mut lo, mut hi) = (0u32, 1.0f32.to_bits());
            if byte(f32::from_bits(hi)) as usize <= k {
                continue;
            }
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if byte(f32::from_bits(mid)) as usize > k {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            *slot = f32::from_bits(if byte(f32::from_bits(lo)) as usize > k { lo } else { hi });
        }
        t
    })
}

/// Inverse of [`linear_to_srgb`].
#[must_use]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eight_bit_encoding_matches_the_formula() {
        let formula = |c: f32| {
            let c = if c.is_nan() { 0.0 } else { c };
            (linear_to_srgb(c) * 255.0 + 0.5) as u8
        };
        // Every threshold and its neighbours, then a dense sweep and values out of range.
        for &t in srgb8_thresholds().iter().take(255) {
            for c in [f32::from_bits(t.to_bits() - 1), t, f32::from_bits(t.to_bits() + 1)] {
                assert_eq!(linear_to_srgb8(c), formula(c), "at {c:e}");
            }
        }
        for i in 0..=1_000_000u32 {
            let c = i as f32 / 1e6;
            assert_eq!(linear_to_srgb8(c), formula(c), "at {c:e}");
        }
        for c in [-1.0, -0.0, 1.5, f32::INFINITY, f32::NEG_INFINITY, f32::NAN, 1e-40] {
            assert_eq!(linear_to_srgb8(c), formula(c), "at {c:e}");
        }
    }

    #[test]
    fn srgb_round_trips() {
        for i in 0..=255u8 {
            let s = f32::from(i) / 255.0;
            let back = linear_to_srgb(srgb_to_linear(s));
            assert!((back - s).abs() < 1e-5, "{i}");
        }
        assert_eq!(linear_to_srgb(f32::NAN), 0.0);
        assert!((linear_to_srgb(2.0) - 1.0).abs() < 1e-6);
        assert_eq!(Image::new(1, 1, glam::Vec3::splat(7.0)).to_srgb8(), vec![255, 255, 255]);
    }
}

/// PNG bit depth per channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PngDepth {
    /// 8 bits per channel (default).
    #[default]
    Eight,
    /// 16 bits per channel.
    Sixteen,
}

/// Encode `img` as an sRGB PNG (RGB, or RGBA with coverage alpha when `with_alpha`).
pub fn write_png(
    img: &Image,
    depth: PngDepth,
    with_alpha: bool,
    w: impl std::io::Write,
) -> Result<(), png::EncodingError> {
    let mut enc = png::Encoder::new(w, img.width, img.height);
    enc.set_color(if with_alpha { png::ColorType::Rgba } else { png::ColorType::Rgb });
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    // The PNG-tuned fast deflate (fdeflate): several times faster than the default level for
    // files a little larger; encoding was a third of a 1080p render's wall time.
    enc.set_compression(png::Compression::Fast);
    let n = img.pixels.len();
    let mut writer;
    match depth {
        PngDepth::Eight => {
            enc.set_depth(png::BitDepth::Eight);
            writer = enc.write_header()?;
            writer.write_image_data(&img.to_srgb8_with_alpha(with_alpha))?;
        }
        PngDepth::Sixteen => {
            enc.set_depth(png::BitDepth::Sixteen);
            writer = enc.write_header()?;
            let rgb = img.to_srgb16();
            let channels = if with_alpha { 4 } else { 3 };
            let mut data = Vec::with_capacity(n * channels * 2);
            for i in 0..n {
                for c in &rgb[3 * i..3 * i + 3] {
                    data.extend_from_slice(&c.to_be_bytes());
                }
                if with_alpha {
                    data.extend_from_slice(
                        &((img.alpha[i].clamp(0.0, 1.0) * 65535.0 + 0.5) as u16).to_be_bytes(),
                    );
                }
            }
            writer.write_image_data(&data)?;
        }
    }
    writer.finish()
}
