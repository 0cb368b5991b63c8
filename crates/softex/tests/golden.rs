//! Golden images: a small sphere rendered with each texture node (and each bump form),
//! compared with tolerance against `tests/golden/*.png`.
//!
//! Regenerate after an intended change with
//! `SOFTEX_UPDATE_GOLDEN=1 cargo test -p softex --test golden`, then look at the images.

use std::path::PathBuf;

use softex::{render_raster, write_png, PngDepth, RenderRequest, Scene};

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

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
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

#[test]
fn texture_nodes_match_their_golden_images() {
    let update = std::env::var_os("SOFTEX_UPDATE_GOLDEN").is_some();
    let mut failures = Vec::new();
    for (name, tex, surface) in CASES {
        let src = scene(tex, surface);
        let scene = Scene::from_toml_str(&src, name).unwrap_or_else(|e| panic!("{name}: {e}"));
        let field = scene.model.field();
        let opts = RenderRequest::for_scene(&scene).with_size(SIZE, SIZE);
        let img = render_raster(&scene, &field, &opts, &|_| {}).unwrap().image;
        let mut png_bytes = Vec::new();
        write_png(&img, PngDepth::Eight, false, &mut png_bytes).unwrap();
        let path = golden_dir().join(format!("{name}.png"));
        if update {
            std::fs::write(&path, &png_bytes).unwrap();
            continue;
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
            let got = golden_dir().join(format!("{name}.actual.png"));
            let _ = std::fs::write(&got, &png_bytes);
            failures.push(format!(
                "{name}: mean channel difference {mean:.2}, {big} channels off by > 24 (wrote {})",
                got.display()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn golden_images_differ_between_nodes() {
    // A guard against a broken pipeline that would render every case the same.
    let mut seen = std::collections::HashSet::new();
    for (name, _, _) in CASES {
        let bytes = std::fs::read(golden_dir().join(format!("{name}.png"))).unwrap();
        assert!(seen.insert(decode(&bytes)), "{name} renders the same as an earlier case");
    }
}
