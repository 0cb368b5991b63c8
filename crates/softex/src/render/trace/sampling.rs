//! Where a pixel's samples go: the per-sample [`jitter`] hash, the per-pixel permutations and
//! the correlated multi-jittered offsets built from them, and the grid side of a sample count.
//! Every value is a function of the pixel and sample numbers only (no state, no threads).

use crate::math::hash::splitmix64 as splitmix;

/// The jitter of sample `k` of pixel `(x, y)` inside its grid cell, in `[0, 1)²`: a hash of the
/// three numbers only.
#[must_use]
pub fn jitter(x: u32, y: u32, k: u32) -> (f64, f64) {
    let h1 = splitmix(u64::from(x) | (u64::from(y) << 32));
    let h2 = splitmix(h1 ^ u64::from(k).wrapping_mul(0xD6E8_FEB8_6659_FD93));
    let h3 = splitmix(h2);
    let unit = |h: u64| (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    (unit(h2), unit(h3))
}

/// Two permutations of `0..n` for pixel `(x, y)` (Fisher–Yates driven by a hash of the pixel),
/// shared by all its samples: the sub-cell orders of [`sample_offset`].
pub(super) fn pixel_permutations(x: u32, y: u32, n: u32) -> ([u8; 8], [u8; 8]) {
    let mut px = [0, 1, 2, 3, 4, 5, 6, 7];
    let mut py = px;
    let mut h = splitmix((u64::from(x) | (u64::from(y) << 32)) ^ 0x5851_F42D_4C95_7F2D);
    for perm in [&mut px, &mut py] {
        for k in (1..n as usize).rev() {
            h = splitmix(h);
            perm.swap(k, (h % (k as u64 + 1)) as usize);
        }
    }
    (px, py)
}

/// Where sample `(i, j)` of the `n × n` pattern of pixel `(x, y)` lies in the pixel, `[0, 1)²`:
/// correlated multi-jittered (Kensler 2013). Each of the `n × n` grid cells holds one sample,
/// and so does each of the `n²` columns and `n²` rows of the fine grid (`x` sub-cell
/// `i·n + px[j]`, `y` sub-cell `j·n + py[i]`), jittered inside its fine cell. Against plain
/// jitter this makes a near-axis edge's coverage `n²`-stratified instead of `n`-stratified,
/// cutting the edge error at equal ray counts.
pub(super) fn sample_offset(
    x: u32,
    y: u32,
    n: u32,
    i: u32,
    j: u32,
    px: &[u8; 8],
    py: &[u8; 8],
) -> (f64, f64) {
    let (jx, jy) = jitter(x, y, j * n + i);
    let nf = f64::from(n);
    let fx = (f64::from(i) + (f64::from(px[j as usize]) + jx) / nf) / nf;
    let fy = (f64::from(j) + (f64::from(py[i as usize]) + jy) / nf) / nf;
    (fx, fy)
}

/// `n` with `n² = samples` (samples one of the ray tracer's
/// [`RendererKind::supported_samples`](crate::scene::RendererKind::supported_samples)).
pub(super) fn grid_side(samples: u32) -> u32 {
    (1..=8).find(|n| n * n == samples).unwrap_or(1)
}
