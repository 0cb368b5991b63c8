//! Temporal stability of filtered textures (issue 22): a slow camera dolly (48 frames, the eye
//! 7.0 → 6.53 units from the origin, about 0.15 % of the image scale a frame) over a striped
//! and an fBm surface, and a solid one bumped by fine fBm, rasterized at 160×120 with and
//! without `texture_filter`. The figure is the mean frame-to-frame change (`|ΔsRGB|`, 8-bit,
//! averaged over R, G, B) on texture-edge pixels: fully covered with their eight neighbours in
//! both frames, where the unfiltered frame's 3×3 neighbourhood spans at least 16 / 255 in some channel (a texture edge or fine
//! detail, not the smooth shading). The same pixels are scored for both filters.
//!
//! `cargo test -p softex --test texture_temporal -- --nocapture` prints the figures that
//! BENCHMARKS.md quotes.

use softex::{linear_to_srgb8, render, Image, RenderRequest, Scene, TextureFilter};

const FRAMES: usize = 48;
const STEP: f64 = 0.01;
const SIZE: (u32, u32) = (160, 120);

const STRIPES: &str = r##"type = "transform"
rotation = [0, 0, 23]
texture = { type = "stripes", axis = "h", period = 0.13, colors = ["#d9482b", "#f2e3c6", "#3a6ea5", "#f2e3c6"] }"##;

const FBM: &str = r##"type = "ramp"
input = { type = "fbm", scale = 24, octaves = 6 }
stops = [[-0.4, [0.1, 0.1, 0.12]], [0.4, [0.95, 0.92, 0.85]]]"##;

/// A solid colour bumped by fine fBm heights (Blinn): unfiltered, the bumps sparkle.
const BUMPED: &str = "color = { type = \"solid\", color = \"#c9b89a\" }\n\
                      bump = { texture = \"t\", strength = 0.05 }\nspecular = 0.5\nshininess = 60";

fn scene(texture: &str, surface: &str, z: f64) -> Scene {
    let src = format!(
        "magic = 0.5\n[camera]\nposition = [0.0, 0.0, {z}]\nfov = 30\n[textures.t]\n{texture}\n\
         [surface]\n{surface}\n[[key]]\nposition = [0.0, 0.8, 0.0]\nradius = 1.5\n\
         [[key]]\nposition = [0.0, -0.8, 0.0]\nradius = 1.5\n"
    );
    Scene::from_toml_str(&src, "dolly.toml").unwrap()
}

fn frames((texture, surface): (&str, &str), filter: TextureFilter) -> Vec<Image> {
    (0..FRAMES)
        .map(|k| {
            let req = RenderRequest::default().with_size(SIZE.0, SIZE.1).with_texture_filter(filter);
            render(&scene(texture, surface, 7.0 - STEP * k as f64), &req, &|_| {}).unwrap().image
        })
        .collect()
}

fn srgb(img: &Image, i: usize) -> [f64; 3] {
    img.pixels[i].to_array().map(|c| f64::from(linear_to_srgb8(c)))
}

/// Mean frame-to-frame change over the texture-edge pixels of `plain` (the unfiltered
/// frames), for `plain` and `filtered`, and the number of pixel-pairs scored.
fn flicker(plain: &[Image], filtered: &[Image]) -> (f64, f64, usize) {
    let (w, h) = (SIZE.0 as usize, SIZE.1 as usize);
    let (mut a, mut b, mut n) = (0.0, 0.0, 0usize);
    for k in 0..FRAMES - 1 {
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let i = x + w * y;
                // The pixel and its eight neighbours, with their coverage in `img`.
                let around = |img: &Image| -> Vec<(usize, f32)> {
                    let ring = (-1i64..=1).flat_map(|dy| (-1i64..=1).map(move |dx| dx + w as i64 * dy));
                    ring.map(|d| (i as i64 + d) as usize).map(|j| (j, img.alpha[j])).collect()
                };
                let covered = [&plain[k], &plain[k + 1], &filtered[k], &filtered[k + 1]]
                    .iter()
                    .all(|img| around(img).iter().all(|&(_, al)| al >= 1.0));
                if !covered {
                    continue;
                }
                let range = (0..3)
                    .map(|c| {
                        let vals: Vec<f64> =
                            around(&plain[k]).iter().map(|&(j, _)| srgb(&plain[k], j)[c]).collect();
                        vals.iter().copied().fold(f64::MIN, f64::max)
                            - vals.iter().copied().fold(f64::MAX, f64::min)
                    })
                    .fold(0.0, f64::max);
                if range < 16.0 {
                    continue;
                }
                let change = |f: &[Image]| {
                    let (p, q) = (srgb(&f[k], i), srgb(&f[k + 1], i));
                    (0..3).map(|c| (p[c] - q[c]).abs()).sum::<f64>() / 3.0
                };
                a += change(plain);
                b += change(filtered);
                n += 1;
            }
        }
    }
    (a / n as f64, b / n as f64, n)
}

#[test]
fn filtered_textures_flicker_less_under_a_slow_dolly() {
    // Bumps read the filtered heights too: the bumpy surface sparkles less.
    let bumps = "type = \"fbm\"\nscale = 24\noctaves = 6";
    let colour = "color = \"t\"";
    for (name, texture, most) in
        [("stripes", (STRIPES, colour), 2000), ("fbm", (FBM, colour), 2000), ("bumps", (bumps, BUMPED), 500)]
    {
        let plain = frames(texture, TextureFilter::None);
        let filtered = frames(texture, TextureFilter::Box);
        let (none, boxed, n) = flicker(&plain, &filtered);
        eprintln!(
            "{name:>8}: mean frame-to-frame |ΔsRGB| on {n} texture-edge pixel-pairs: none {none:.2}, box {boxed:.2} / 255"
        );
        assert!(n > most, "{name}: only {n} pixel-pairs");
        assert!(boxed < none, "{name}: filtered {boxed} vs unfiltered {none}");
    }
}
