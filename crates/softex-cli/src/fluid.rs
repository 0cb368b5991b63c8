//! The generated fluid sequence of `examples/particles/swirl.toml`: byte for byte the files
//! `examples/particles/make-fluid.py` writes (`frames/fluid_0000.ply` …), made in memory, so
//! that `softex gallery` renders the example from any folder without writing the frames.
//!
//! The sequence: [`PARTICLES`] particles of a round blob (rest positions drawn uniformly in the
//! ellipsoid x² + (y/0.7)² + z² < 1 with SplitMix64, seed 1987) that swirls over [`FRAMES`]
//! frames: each particle turns about the vertical axis by 2.2 s / (1 + 3 r²) at time s ∈ [0, 1)
//! (r its distance from the axis, so the middle turns faster than the rim and the texture
//! shears), and sways sideways by 0.25 sin(2π s) y. Each frame is a binary little-endian PLY,
//! `float x y z` and `int id`. Only integer arithmetic, `+ − × ÷`, `sin` and `cos` (the C
//! library's, in both languages), and f64 → f32 rounding: Python and Rust give the same bits.

use softex::SceneFiles;

/// Particles in the blob.
pub const PARTICLES: usize = 3000;
/// Frames in the sequence.
pub const FRAMES: usize = 24;

/// The generator's seed.
const SEED: u64 = 1987;

/// SplitMix64: a tiny generator that Python reproduces exactly.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [−1, 1): 53 random bits.
    fn signed_unit(&mut self) -> f64 {
        -1.0 + 2.0 * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// The particles' rest positions (frame 0).
#[must_use]
pub fn rest_positions() -> Vec<[f64; 3]> {
    let mut rng = SplitMix(SEED);
    let mut rest = Vec::with_capacity(PARTICLES);
    while rest.len() < PARTICLES {
        let p = [rng.signed_unit(), rng.signed_unit(), rng.signed_unit()];
        if p[0] * p[0] + (p[1] / 0.7) * (p[1] / 0.7) + p[2] * p[2] < 1.0 {
            rest.push(p);
        }
    }
    rest
}

/// Frame `k`'s file (a binary PLY), `None` past the last frame.
#[must_use]
pub fn frame_ply(k: usize) -> Option<Vec<u8>> {
    if k >= FRAMES {
        return None;
    }
    let s = k as f64 / FRAMES as f64;
    let header = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {PARTICLES}\nproperty float x\nproperty float y\nproperty float z\nproperty int id\nend_header\n"
    );
    let mut out = header.into_bytes();
    out.reserve(PARTICLES * 16);
    let sway = 0.25 * (2.0 * std::f64::consts::PI * s).sin();
    for (i, [x, y, z]) in rest_positions().into_iter().enumerate() {
        let a = 2.2 * s / (1.0 + 3.0 * (x * x + z * z));
        let (c, sn) = (a.cos(), a.sin());
        for v in [c * x - sn * z + sway * y, y, sn * x + c * z] {
            out.extend_from_slice(&(v as f32).to_le_bytes());
        }
        out.extend_from_slice(&(i as i32).to_le_bytes());
    }
    Some(out)
}

/// Frame number of `name` when it is `frames/fluid_NNNN.ply`.
fn frame_of(name: &str) -> Option<usize> {
    let n = name.strip_prefix("frames/fluid_")?.strip_suffix(".ply")?;
    (n.len() == 4 && n.bytes().all(|b| b.is_ascii_digit())).then(|| n.parse().ok()).flatten()
}

/// The [`SceneFiles`] of `examples/particles/swirl.toml`: its frames, generated.
#[derive(Debug, Clone, Copy, Default)]
pub struct FluidFiles;

impl SceneFiles for FluidFiles {
    fn read(&self, name: &str) -> Result<Vec<u8>, String> {
        frame_of(name)
            .and_then(frame_ply)
            .ok_or_else(|| format!("`{name}` is not a frame of the generated fluid sequence"))
    }
    fn exists(&self, name: &str) -> bool {
        frame_of(name).is_some_and(|k| k < FRAMES)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_named_and_bounded() {
        assert_eq!(frame_of("frames/fluid_0023.ply"), Some(23));
        assert_eq!(frame_of("frames/fluid_23.ply"), None);
        assert!(FluidFiles.exists("frames/fluid_0000.ply"));
        assert!(!FluidFiles.exists("frames/fluid_0024.ply"));
        assert!(FluidFiles.read("other.ply").is_err());
    }

    #[test]
    fn rest_positions_fill_the_blob() {
        let rest = rest_positions();
        assert_eq!(rest.len(), PARTICLES);
        let mean: f64 = rest.iter().map(|p| p[0]).sum::<f64>() / PARTICLES as f64;
        assert!(mean.abs() < 0.05, "{mean}");
        // Frame 0 is the rest position (angle 0, no sway).
        let f0 = frame_ply(0).unwrap();
        let body = &f0[f0.len() - PARTICLES * 16..];
        assert_eq!(body[..4], (rest[0][0] as f32).to_le_bytes());
    }
}
