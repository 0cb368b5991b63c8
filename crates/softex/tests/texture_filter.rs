//! Antialiased textures, measured (issue 22): two merged keys with stripes of period 0.13 along
//! `h` turned 23°, 320×240. Each render is compared with a ray-traced reference of 64 rays in
//! every pixel (textures unfiltered: the true pixel average), over the fully covered pixels
//! with a texture edge inside: the mean `|ΔsRGB|` (8-bit, over R, G, B).
//!
//! `cargo test -p softex --test texture_filter -- --nocapture` prints the figures that
//! BENCHMARKS.md quotes.

use softex::{linear_to_srgb8, render, Image, RenderRequest, RendererKind, Scene, TextureFilter};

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
