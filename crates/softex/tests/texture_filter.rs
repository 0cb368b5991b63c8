//! Antialiased textures, measured (issue 22): two merged keys with stripes of period 0.13 along
//! `h` turned 23°, 320×240. Each render is compared with a ray-traced reference of 64 rays in
//! every pixel (textures unfiltered: the true pixel average), over the fully covered pixels
//! with a texture edge inside: the mean `|ΔsRGB|` (8-bit, over R, G, B).
//!
//! `cargo test -p softex --test texture_filter -- --nocapture` prints the figures that
//! BENCHMARKS.md quotes.

use softex::{
    linear_to_srgb8, render, write_png, Image, PngDepth, RenderRequest, RendererKind, Scene, TextureFilter,
};

const PERIOD: f64 = 0.13;
const TURN_DEG: f64 = 23.0;

const SCENE: &str = r##"
magic = 0.5
[camera]
position = [0.0, 0.0, 7.0]
fov = 30
[textures.slices]
type = "transform"
rotation = [0, 0, 23]
texture = { type = "stripes", axis = "h", period = 0.13, colors = ["#d9482b", "#f2e3c6", "#3a6ea5", "#f2e3c6"] }
[surface]
color = "slices"
[[key]]
position = [0.0, 0.8, 0.0]
radius = 1.5
[[key]]
position = [0.0, -0.8, 0.0]
radius = 1.5
"##;

fn request(renderer: RendererKind, filter: TextureFilter) -> RenderRequest {
    RenderRequest::default().with_size(320, 240).with_renderer(renderer).with_texture_filter(filter)
}

fn srgb(img: &Image, i: usize) -> [f64; 3] {
    img.pixels[i].to_array().map(|c| f64::from(linear_to_srgb8(c)))
}

/// The band coordinate of the stripes at `<f,h,c>`: `h` of the point rotated by −23° about c
/// (the `transform` looks its child up at `R·p`).
fn band(fhc: [f32; 3]) -> f64 {
    let (s, c) = TURN_DEG.to_radians().sin_cos();
    let (f, h) = (f64::from(fhc[0]), f64::from(fhc[1]));
    (s * f + c * h) / PERIOD
}

#[test]
fn raster_texture_edges_are_as_clean_as_the_reference() {
    let scene = Scene::from_toml_str(SCENE, "stripes.toml").unwrap();
    let reference = request(RendererKind::Raytrace, TextureFilter::None)
        .with_samples(64)
        .with_aa_threshold(0.0)
        .with_aov(true);
    let reference = render(&scene, &reference, &|_| {}).unwrap();
    let aov = reference.aov.as_ref().unwrap();
    let (w, h) = (320usize, 240usize);
    // Texture-edge pixels: fully covered with all eight neighbours, and the band coordinate's
    // range over the pixel (half-way to each neighbour's centre) crossing a stripe boundary.
    let mut edges = Vec::new();
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let i = x + w * y;
            let covered = (-1i64..=1).all(|dy| {
                (-1i64..=1).all(|dx| aov.coverage[(i as i64 + dx + w as i64 * dy) as usize] >= 1.0)
            });
            if !covered || reference.image.alpha[i] < 1.0 {
                continue;
            }
            let t = band(aov.fhc[i]);
            let half = [i - 1, i + 1, i - w, i + w]
                .map(|j| 0.5 * (band(aov.fhc[j]) - t).abs())
                .into_iter()
                .fold(0.0, f64::max);
            if (t - half).floor() != (t + half).floor() {
                edges.push(i);
            }
        }
    }
    assert!(edges.len() > 1000, "{} texture-edge pixels", edges.len());
    let error = |img: &Image| -> f64 {
        let sum: f64 = edges
            .iter()
            .map(|&i| {
                let (a, b) = (srgb(img, i), srgb(&reference.image, i));
                (0..3).map(|c| (a[c] - b[c]).abs()).sum::<f64>() / 3.0
            })
            .sum();
        sum / edges.len() as f64
    };
    let mut figures = Vec::new();
    for renderer in RendererKind::ALL {
        for filter in TextureFilter::ALL {
            let out = render(&scene, &request(renderer, filter), &|_| {}).unwrap();
            if renderer == RendererKind::Raytrace {
                // Smoother texture edges flag fewer pixels for supersampling.
                eprintln!(
                    "raytrace texture_filter = {:<4}: {} primary rays",
                    filter.name(),
                    out.stats.trace.as_ref().map_or(0, |t| t.primary_rays)
                );
            }
            figures.push((renderer, filter, error(&out.image)));
        }
    }
    eprintln!("texture-edge pixels: {}", edges.len());
    for (r, f, e) in &figures {
        eprintln!("{:>8} texture_filter = {:<4}: mean |ΔsRGB| {e:.2} / 255", r.name(), f.name());
    }
    let get = |r: RendererKind, f: TextureFilter| figures.iter().find(|x| x.0 == r && x.1 == f).unwrap().2;
    // The issue's bound, at the default settings (the rasterizer, filtering on).
    assert!(get(RendererKind::Raster, TextureFilter::Box) <= 2.0, "{figures:?}");
    // Filtering helps both renderers.
    assert!(
        get(RendererKind::Raster, TextureFilter::Box) < 0.5 * get(RendererKind::Raster, TextureFilter::None)
    );
    assert!(
        get(RendererKind::Raytrace, TextureFilter::Box) <= get(RendererKind::Raytrace, TextureFilter::None)
    );
}

/// Where filtering is not exact (issue 22): stones without mortar (`cells`, a colour per cell)
/// mixed with the stripes above by an `fbm` weight. The texture graph does not filter exactly
/// (`TextureLibrary::filters_exactly`), so the rasterizer supersamples the shading of each
/// fragment whose quadrant probes disagree.
const MIXED: &str = r##"
magic = 0.5
[camera]
position = [0.0, 0.0, 7.0]
fov = 30
[textures.stones]
type = "cells"
scale = 3
seed = 2
colors = ["#d9482b", "#f2e3c6", "#3a6ea5", "#5b8c3a", "#2b2b2b"]
[textures.slices]
type = "transform"
rotation = [0, 0, 23]
texture = { type = "stripes", axis = "h", period = 0.13, colors = ["#d9482b", "#f2e3c6", "#3a6ea5", "#f2e3c6"] }
[textures.weight]
type = "fbm"
scale = 1.5
[textures.mixed]
type = "mix"
a = "stones"
b = "slices"
by = "weight"
[surface]
color = "mixed"
[[key]]
position = [0.0, 0.8, 0.0]
radius = 1.5
[[key]]
position = [0.0, -0.8, 0.0]
radius = 1.5
"##;

#[test]
fn raster_supersamples_where_filtering_is_not_exact() {
    let scene = Scene::from_toml_str(MIXED, "mixed.toml").unwrap();
    let surface = &scene.surface;
    assert!(!surface.textures.filters_exactly(surface.color));
    let reference = request(RendererKind::Raytrace, TextureFilter::None)
        .with_samples(64)
        .with_aa_threshold(0.0)
        .with_aov(true);
    let reference = render(&scene, &reference, &|_| {}).unwrap();
    let aov = reference.aov.as_ref().unwrap();
    let (w, h) = (320usize, 240usize);
    // Texture-edge pixels: fully covered with all eight neighbours, and the unfiltered texture
    // changing by more than 8 / 255 (mean over R, G, B) somewhere on the 3 × 3 grid of points
    // half-way to the neighbours' centres (the `<f,h,c>` there the mean of the two or four).
    let texel = |fhc: glam::DVec3| {
        surface.textures.color(surface.color, fhc).to_array().map(|c| f64::from(linear_to_srgb8(c)))
    };
    let fhc = |i: usize| glam::Vec3::from_array(aov.fhc[i]).as_dvec3();
    let mut edges = Vec::new();
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let i = x + w * y;
            let covered = (-1i64..=1).all(|dy| {
                (-1i64..=1).all(|dx| aov.coverage[(i as i64 + dx + w as i64 * dy) as usize] >= 1.0)
            });
            if !covered || reference.image.alpha[i] < 1.0 {
                continue;
            }
            let c = fhc(i);
            let me = texel(c);
            let varies = (-1i64..=1).any(|dy| {
                (-1i64..=1).any(|dx| {
                    let corner = |a: i64, b: i64| fhc((i as i64 + a + w as i64 * b) as usize);
                    let q = (c + corner(dx, 0) + corner(0, dy) + corner(dx, dy)) / 4.0;
                    let t = texel(q);
                    (0..3).map(|k| (t[k] - me[k]).abs()).sum::<f64>() / 3.0 > 8.0
                })
            });
            if varies {
                edges.push(i);
            }
        }
    }
    assert!(edges.len() > 1000, "{} texture-edge pixels", edges.len());
    let error = |img: &Image| -> f64 {
        let sum: f64 = edges
            .iter()
            .map(|&i| {
                let (a, b) = (srgb(img, i), srgb(&reference.image, i));
                (0..3).map(|c| (a[c] - b[c]).abs()).sum::<f64>() / 3.0
            })
            .sum();
        sum / edges.len() as f64
    };
    let mut figures = Vec::new();
    for renderer in RendererKind::ALL {
        for filter in TextureFilter::ALL {
            let out = render(&scene, &request(renderer, filter), &|_| {}).unwrap();
            // `SOFTEX_TEXTURE_FILTER_PNG=dir` writes the renders there, to look at.
            if let Some(dir) = std::env::var_os("SOFTEX_TEXTURE_FILTER_PNG") {
                let path = std::path::Path::new(&dir).join(format!(
                    "mixed-{}-{}.png",
                    renderer.name(),
                    filter.name()
                ));
                let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
                write_png(&out.image, PngDepth::Eight, false, file).unwrap();
            }
            figures.push((renderer, filter, error(&out.image)));
        }
    }
    eprintln!("mixed: texture-edge pixels: {}", edges.len());
    for (r, f, e) in &figures {
        eprintln!("mixed: {:>8} texture_filter = {:<4}: mean |ΔsRGB| {e:.2} / 255", r.name(), f.name());
    }
    let get = |r: RendererKind, f: TextureFilter| figures.iter().find(|x| x.0 == r && x.1 == f).unwrap().2;
    let raster = get(RendererKind::Raster, TextureFilter::Box);
    // Supersampled: 2.56 (10.04 when each fragment was shaded once, filtered); the ray tracer's
    // own is 2.20 here, its unfiltered 2.21: what is left is mostly the reference's own noise.
    assert!(raster <= 3.0, "{figures:?}");
    assert!(raster < 0.5 * get(RendererKind::Raster, TextureFilter::None), "{figures:?}");
}
