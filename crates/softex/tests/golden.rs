//! Golden images: a small sphere rendered with each texture node (and each bump form), and
//! filtered swatches at a distance (a receding floor), compared with tolerance against
//! `tests/golden/*.png`.
//!
//! Regenerate after an intended change with
//! `SOFTEX_UPDATE_GOLDEN=1 cargo test -p softex --test golden`, then look at the images.
//! Only the exact value `1` updates; any other value is an error, and so is `1` under CI (`CI`
//! set): CI compares, never rewrites. A failed comparison writes the image it got and an
//! amplified difference image under `target/tmp/golden-failures/`, never into the checkout.

use std::ffi::OsStr;
use std::path::PathBuf;

use softex::{
    linear_to_srgb8, render_raster, write_png, Image, PngDepth, RenderRequest, Scene, TextureFilter,
};

const SIZE: u32 = 64;

/// `(name, [textures] entries as TOML, [surface] body)`.
const CASES: &[(&str, &str, &str)] = &[
    ("solid", "type = \"solid\"\ncolor = \"#3a6ea5\"", ""),
    ("stripes", "type = \"stripes\"\naxis = \"h\"\nperiod = 0.25\ncolors = [\"#d9482b\", \"#f2e3c6\", \"#3a6ea5\"]\nwidth = 0.02", ""),
    ("checks", "type = \"checks\"\nsize = 0.4\ncolors = [\"#202020\", \"#f0f0f0\"]", ""),
    ("rings", "type = \"rings\"\naxis = \"h\"\nperiod = 0.15\ncolors = [\"#8a5a2b\", \"#c89b5e\"]\namount = 0.3\nscale = 3\nwidth = 0.05", ""),
    // Shells about a point off the sphere's centre (the key's own centre would give every
    // surface point the same |p|: one colour).
    ("onion", "type = \"transform\"\noffset = [0.6, 0.4, 0.0]\ntexture = { type = \"onion\", period = 0.2, colors = [\"#204060\", \"#e0e8f0\"], width = 0.03 }", ""),
    ("marble", "type = \"marble\"\nperiod = 0.8\nscale = 2\namount = 1.5", ""),
    ("granite", "type = \"granite\"\nscale = 12", ""),
    ("cells", "type = \"cells\"\nscale = 5\nmortar = 0.08", ""),
    ("ramp", "type = \"ramp\"\ninput = { type = \"fbm\", scale = 3 }\nstops = [[-0.5, \"#102040\"], [0.5, \"#f0c060\"]]", ""),
    ("noise", "type = \"ramp\"\ninput = { type = \"noise\", scale = 4 }\nstops = [[-1, [0, 0, 0]], [1, [1, 1, 1]]]", ""),
    ("fbm", "type = \"ramp\"\ninput = { type = \"fbm\", scale = 4, octaves = 5 }\nstops = [[-1, [0, 0, 0]], [1, [1, 1, 1]]]", ""),
    ("turbulence", "type = \"turbulence\"\nscale = 3", ""),
    ("constant", "type = \"constant\"\nvalue = 0.6", ""),
    ("coordinate", "type = \"coordinate\"\naxis = \"h\"\nscale = 0.5", ""),
    ("mix", "type = \"mix\"\na = { type = \"solid\", color = \"#d9482b\" }\nb = { type = \"checks\", size = 0.5 }\nby = { type = \"coordinate\", axis = \"f\" }", ""),
    ("layers", "type = \"layers\"\nstack = [{ texture = { type = \"solid\", color = \"#3a6ea5\" } }, { texture = { type = \"stripes\", axis = \"f\", period = 0.2 }, opacity = { type = \"coordinate\", axis = \"h\" } }]", ""),
    ("transform", "type = \"transform\"\ntexture = { type = \"stripes\", axis = \"h\", period = 0.5, colors = [\"#d9482b\", \"#f2e3c6\"] }\nscale = 2\nrotation = [0, 0, 30]", ""),
    ("bump_height", "type = \"solid\"\ncolor = \"#c0b8a8\"", "bump = { texture = { type = \"fbm\", scale = 6 }, strength = 0.15 }"),
    ("bump_angles", "type = \"solid\"\ncolor = \"#c0b8a8\"", "bump = { alpha = { type = \"noise\", scale = 5 }, beta = { type = \"noise\", scale = 5, }, strength = 0.4 }"),
];

/// Swatches at a distance: `(name, [textures] entries as TOML)` on a floor that recedes from
/// near the camera to many times as far, so that the pattern shrinks to below a pixel (a flat
/// ellipsoid seen from above at about 30°), rendered filtered (the default).
const FAR: &[(&str, &str)] = &[
    (
        "far_stripes",
        "type = \"stripes\"\naxis = \"c\"\nperiod = 0.12\ncolors = [\"#d9482b\", \"#f2e3c6\", \"#3a6ea5\"]",
    ),
    ("far_checks", "type = \"checks\"\nsize = 0.15\ncolors = [\"#202020\", \"#f0f0f0\"]"),
    ("far_rings", "type = \"rings\"\naxis = \"h\"\nperiod = 0.1\ncolors = [\"#8a5a2b\", \"#e8c890\"]"),
    (
        "far_noise",
        "type = \"ramp\"\ninput = { type = \"noise\", scale = 8 }\nstops = [[-1, [0, 0, 0]], [1, [1, 1, 1]]]",
    ),
];

fn far_scene(tex: &str) -> String {
    format!(
        "[camera]\nposition = [0.0, 2.2, 4.0]\nlook_at = [0.0, 0.0, -4.0]\nfov = 50\n[render]\ncell = 0.05\n\
         [textures.t]\n{tex}\n[surface]\ncolor = \"t\"\n[[key]]\nposition = [0, 0, -2]\nradius = 7\naxes = [1, 0.04, 1]\n"
    )
}

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// Where a failed comparison leaves what it got: under the target directory (Cargo's
/// per-project temporary folder for integration tests), which git ignores.
fn failure_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("golden-failures")
}

/// Whether to rewrite the golden images, from `SOFTEX_UPDATE_GOLDEN` and whether `CI` is set:
/// unset compares; exactly `1` rewrites, except under CI; anything else is an error.
fn update_mode(value: Option<&OsStr>, ci: bool) -> Result<bool, String> {
    match value {
        None => Ok(false),
        Some(v) if v == "1" && ci => Err("SOFTEX_UPDATE_GOLDEN=1 under CI (`CI` is set): CI compares with the \
             golden images and never rewrites them; update them on a developer machine and commit them"
            .to_string()),
        Some(v) if v == "1" => Ok(true),
        Some(v) => Err(format!(
            "SOFTEX_UPDATE_GOLDEN={v:?}: only `SOFTEX_UPDATE_GOLDEN=1` rewrites the golden images; unset it to \
             compare with them"
        )),
    }
}

#[test]
fn only_an_explicit_1_outside_ci_updates_the_goldens() {
    assert_eq!(update_mode(None, false), Ok(false));
    assert_eq!(update_mode(None, true), Ok(false));
    assert_eq!(update_mode(Some(OsStr::new("1")), false), Ok(true));
    for v in ["0", "", "true", "yes", " 1", "1 ", "01"] {
        let e = update_mode(Some(OsStr::new(v)), false).unwrap_err();
        assert!(e.contains("only `SOFTEX_UPDATE_GOLDEN=1` rewrites"), "{v:?}: {e}");
    }
    let e = update_mode(Some(OsStr::new("1")), true).unwrap_err();
    assert!(e.contains("under CI"), "{e}");
}

/// An 8-bit grey PNG of the largest channel difference per pixel, times 4 (so small drifts show).
fn diff_png(a: &[u8], b: &[u8]) -> Vec<u8> {
    let channels = a.len() / (SIZE * SIZE) as usize;
    let grey: Vec<u8> = a
        .chunks_exact(channels)
        .zip(b.chunks_exact(channels))
        .map(|(x, y)| x.iter().zip(y).map(|(p, q)| p.abs_diff(*q)).max().unwrap_or(0).saturating_mul(4))
        .collect();
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, SIZE, SIZE);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(&grey).unwrap();
    out
}

fn scene(tex: &str, surface: &str) -> String {
    format!(
        "[camera]\nposition = [0.0, 0.0, 6.0]\nfov = 25\n[render]\ncell = 0.03\n[textures.t]\n{tex}\n[surface]\ncolor = \"t\"\n{surface}\n\
         [[key]]\nposition = [0, 0, 0]\nradius = 2.0\n"
    )
}

fn decode(bytes: &[u8]) -> Vec<u8> {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    buf
}

fn update() -> bool {
    update_mode(std::env::var_os("SOFTEX_UPDATE_GOLDEN").as_deref(), std::env::var_os("CI").is_some())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Compare `img` with `tests/golden/{name}.png` (or rewrite it, with `update`); a failure is
/// pushed onto `failures`.
fn compare(name: &str, img: &Image, update: bool, failures: &mut Vec<String>) {
    let mut png_bytes = Vec::new();
    write_png(img, PngDepth::Eight, false, &mut png_bytes).unwrap();
    let path = golden_dir().join(format!("{name}.png"));
    if update {
        std::fs::write(&path, &png_bytes).unwrap();
        return;
    }
    let want = std::fs::read(&path)
        .unwrap_or_else(|_| panic!("{} is missing: run with SOFTEX_UPDATE_GOLDEN=1", path.display()));
    let (a, b) = (decode(&png_bytes), decode(&want));
    assert_eq!(a.len(), b.len(), "{name}: size changed");
    // Tolerance: tiny per-channel differences anywhere (floating-point reassociation on
    // other CPUs), larger ones only at a few pixels (a texture boundary moving by a hair).
    let diffs: Vec<u8> = a.iter().zip(&b).map(|(x, y)| x.abs_diff(*y)).collect();
    let mean = diffs.iter().map(|&d| f64::from(d)).sum::<f64>() / diffs.len() as f64;
    let big = diffs.iter().filter(|&&d| d > 24).count();
    if mean > 0.5 || big > diffs.len() / 200 {
        let dir = failure_dir();
        std::fs::create_dir_all(&dir).unwrap();
        let (got, diff) = (dir.join(format!("{name}.actual.png")), dir.join(format!("{name}.diff.png")));
        std::fs::write(&got, &png_bytes).unwrap();
        std::fs::write(&diff, diff_png(&a, &b)).unwrap();
        failures.push(format!(
            "{name}: mean channel difference {mean:.2}, {big} channels off by > 24 (wrote {} and {})",
            got.display(),
            diff.display()
        ));
    }
}

#[test]
fn texture_nodes_match_their_golden_images() {
    let update = update();
    let mut failures = Vec::new();
    for (name, tex, surface) in CASES {
        let src = scene(tex, surface);
        let scene = Scene::from_toml_str(&src, name).unwrap_or_else(|e| panic!("{name}: {e}"));
        let field = scene.model.field();
        let opts = RenderRequest::for_scene(&scene).with_size(SIZE, SIZE);
        let img = render_raster(&scene, &field, &opts, &|_| {}).unwrap().image;
        compare(name, &img, update, &mut failures);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The swatches at a distance match their golden images, and each is nearer than the
/// unfiltered render to the true pixel averages where the pattern is finest: the same view
/// rendered unfiltered at 4 × 4 times the pixels (16 sub-samples each), averaged down (linear
/// RGB), compared on the fully covered pixels.
#[test]
fn swatches_at_a_distance_match_their_golden_images() {
    let update = update();
    let mut failures = Vec::new();
    for (name, tex) in FAR {
        let src = far_scene(tex);
        let scene = Scene::from_toml_str(&src, name).unwrap_or_else(|e| panic!("{name}: {e}"));
        let field = scene.model.field();
        let opts = RenderRequest::for_scene(&scene).with_size(SIZE, SIZE);
        let render = |o: &RenderRequest| render_raster(&scene, &field, o, &|_| {}).unwrap().image;
        let img = render(&opts);
        compare(name, &img, update, &mut failures);
        let none = render(&opts.with_texture_filter(TextureFilter::None));
        let k = 4;
        let fine = render(&opts.with_size(k * SIZE, k * SIZE).with_texture_filter(TextureFilter::None));
        let n = SIZE as usize;
        let (mut filtered, mut unfiltered, mut count) = (0.0, 0.0, 0usize);
        for y in 0..n {
            for x in 0..n {
                let (mut c, mut alpha) = (glam::Vec3::ZERO, 0.0);
                for j in 0..k as usize {
                    for i in 0..k as usize {
                        let f = (k as usize * x + i) + k as usize * n * (k as usize * y + j);
                        c += fine.pixels[f];
                        alpha += fine.alpha[f];
                    }
                }
                let i = x + n * y;
                if alpha < (k * k) as f32 || img.alpha[i] < 1.0 || none.alpha[i] < 1.0 {
                    continue;
                }
                let truth = (c / (k * k) as f32).to_array().map(linear_to_srgb8);
                let off = |p: glam::Vec3| {
                    let p = p.to_array().map(linear_to_srgb8);
                    (0..3).map(|c| f64::from(p[c].abs_diff(truth[c]))).sum::<f64>() / 3.0
                };
                filtered += off(img.pixels[i]);
                unfiltered += off(none.pixels[i]);
                count += 1;
            }
        }
        assert!(count > 1000, "{name}: {count} pixels");
        let (filtered, unfiltered) = (filtered / count as f64, unfiltered / count as f64);
        eprintln!("{name}: mean |ΔsRGB| to the averages over {count} pixels: box {filtered:.2}, none {unfiltered:.2}");
        // A single smooth octave of noise hardly aliases at this distance (the unfiltered render
        // is already near the averages): the filtered one must only be nearer. Its octave fades
        // at the measured rate a pixel's box removes its variation (issue 22: fading from a
        // quarter of a cell per pixel, as cells still do, put it at 5.15 against 0.72).
        let bound = if name.ends_with("noise") { 1.0 } else { 0.6 };
        assert!(filtered < bound * unfiltered, "{name}: box {filtered:.2} against none {unfiltered:.2}");
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn golden_images_differ_between_nodes() {
    // A guard against a broken pipeline that would render every case the same.
    let mut seen = std::collections::HashSet::new();
    for name in CASES.iter().map(|c| c.0).chain(FAR.iter().map(|c| c.0)) {
        let bytes = std::fs::read(golden_dir().join(format!("{name}.png"))).unwrap();
        assert!(seen.insert(decode(&bytes)), "{name} renders the same as an earlier case");
    }
}
