//! Inputs the fuzz harness (`fuzz/`, docs/fuzzing.md) found, each a named regression test: the
//! input reduced by hand to what matters, and the rule it broke.

use std::collections::BTreeMap;

use glam::DVec3;
use serde::Deserialize;
use softex::texture::{TextureDef, TextureLibrary};

#[derive(Deserialize)]
struct File {
    textures: BTreeMap<String, TextureDef>,
}

/// Points a texture is read at on an ordinary surface.
const ORDINARY: [[f64; 3]; 4] = [[0.0, 0.0, 0.0], [-0.0, 1.0, -1.0], [0.25, -3.7, 12.5], [2.0, 0.5, -1.5]];

/// The rule: a texture table is either refused when compiled, or every one of its textures
/// gives a finite colour and scalar at ordinary points. `Err` names the texture and point.
fn refused_or_finite(src: &str) -> Result<(), String> {
    // Refused while read by the numeric-range rule (docs/limits.md) counts as refused; any
    // other reading error means the test's input is wrong.
    let defs = match toml::from_str::<File>(src) {
        Ok(file) => file.textures,
        Err(e)
            if ["outside softex's numeric range", "must be a finite number"]
                .iter()
                .any(|m| e.to_string().contains(m)) =>
        {
            return Ok(())
        }
        Err(e) => return Err(format!("not read: {e}")),
    };
    let Ok(lib) = TextureLibrary::compile(&defs) else {
        return Ok(());
    };
    for (name, id) in lib.names() {
        for p in ORDINARY.map(DVec3::from_array) {
            let (c, s) = (lib.color_f64(id, p), lib.scalar(id, p));
            if !c.is_finite() || !s.is_finite() {
                return Err(format!("`{name}` gives colour {c} and scalar {s} at {p}"));
            }
        }
    }
    Ok(())
}

#[test]
fn fbm_whose_top_octave_frequency_overflows() {
    // lacunarity³ = 1e900: the top octave reads noise at ∞ · p.
    refused_or_finite("[textures.t]\ntype = \"fbm\"\nlacunarity = 1e300\n").unwrap();
}

#[test]
fn turbulence_whose_top_octave_frequency_overflows() {
    refused_or_finite("[textures.t]\ntype = \"turbulence\"\nlacunarity = 1e100\noctaves = 16\n").unwrap();
}

#[test]
fn fbm_whose_gain_sum_overflows() {
    refused_or_finite("[textures.t]\ntype = \"fbm\"\ngain = 1e30\noctaves = 16\n").unwrap();
}

#[test]
fn marble_with_a_subnormal_period() {
    // 2π t / period overflows for every t ≠ 0.
    refused_or_finite("[textures.t]\ntype = \"marble\"\nperiod = 5e-324\n").unwrap();
}

#[test]
fn stripes_with_a_subnormal_period() {
    refused_or_finite("[textures.t]\ntype = \"stripes\"\nperiod = 5e-324\n").unwrap();
}

#[test]
fn rings_whose_warp_overflows() {
    refused_or_finite("[textures.t]\ntype = \"rings\"\namount = 1e300\nscale = 1e300\n").unwrap();
}

#[test]
fn noise_with_a_scale_that_overflows_ordinary_points() {
    refused_or_finite("[textures.t]\ntype = \"noise\"\nscale = 1e308\n").unwrap();
}

#[test]
fn checks_with_a_subnormal_size() {
    refused_or_finite("[textures.t]\ntype = \"checks\"\nsize = 5e-324\n").unwrap();
}

#[test]
fn cells_with_a_huge_scale() {
    refused_or_finite("[textures.t]\ntype = \"cells\"\nscale = 1e308\nmortar = 0.1\n").unwrap();
}

#[test]
fn transform_with_a_huge_scale() {
    refused_or_finite("[textures.t]\ntype = \"transform\"\ntexture = { type = \"noise\" }\nscale = 1e308\n")
        .unwrap();
}

#[test]
fn granite_with_a_huge_scale() {
    refused_or_finite("[textures.t]\ntype = \"granite\"\nscale = 1e308\n").unwrap();
}

/// Render `src` (TOML) as `softex render` does; `Err` for a refusal, a panic fails the test.
fn render_toml(src: &str) -> Result<(), String> {
    let scene =
        softex::parse_scene(src, "fuzz.toml", softex::SceneSyntax::Toml).map_err(|e| e.to_string())?;
    let request = softex::RenderRequest::for_scene(&scene);
    softex::render(&scene, &request, &|_| {}).map(|_| ()).map_err(|e| e.to_string())
}

#[test]
fn a_subnormal_key_far_from_the_origin_renders_or_is_refused() {
    // The fuzzer's first find: `a valid camera` (camera.rs) from auto-framing.
    let _ = render_toml(
        "[[key]]\nposition = [1.25e30, 1.25e30, 1.75e30]\nradius = 5e-324\n[render]\nwidth = 7\nheight = 2\n",
    );
}

#[test]
fn a_strong_negative_key_is_refused_quickly() {
    // 26 s of CPU time before `cannot polygonize: ... needs more than 50000000 lattice cells`
    // (mesh/polygonize/seed.rs: the seed search's candidate bricks are sampled before any
    // budget or cancel check). The rule: no input takes more than 2 s to refuse; 10 s here.
    let src = "kernel = \"soft\"\nmagic = 10\n\
        [camera]\nposition = [-1e12, -5e12, -3e12]\nprojection = \"orthographic\"\nheight = 1e12\nup = [-1, -1, -1]\n\
        [[key]]\nposition = [1e12, 5e11, 2.5e11]\nradius = 1.875e12\naxes = [7.5e5, 7.5e5, 7.5e5]\n\
        [[key]]\nposition = [-1.25e12, -7.5e11, -2.5e11]\nradius = 2.5e12\naxes = [1.25e5, 1e6, 1e6]\nstrength = -1e30\n\
        [render]\nwidth = 8\nheight = 4\n";
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || tx.send(render_toml(src)));
    let answer = rx.recv_timeout(std::time::Duration::from_secs(10));
    assert!(answer.is_ok(), "still rendering after 10 s");
}

#[test]
fn a_camera_inside_the_surface_is_refused_quickly() {
    // An ordinary scene with the camera inside the larger key: the view-dependent cell is small,
    // and `render` takes 16 s of CPU time (640×480 or 3×5 alike) to answer `cannot polygonize:
    // cell size 0.00366 needs more than 50000000 lattice cells (at least 1313603456)`.
    let src = "[camera]\nposition = [0, 1, 1]\nlook_at = [0, 2, 2]\nup = [-1, -1, 1]\n\
        [[key]]\nshape = \"segment\"\nlength = 1e-6\nposition = [0.75, -0.25, -0.5]\nradius = 0.9375\nrotation = [13, 9, -7.07]\n\
        [[key]]\nshape = \"segment\"\nlength = 1.1875\nposition = [0.5, -0.75, -2]\nradius = 3.875\nstrength = 2\n\
        [render]\nwidth = 3\nheight = 5\nsamples = 4\n";
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || tx.send(render_toml(src)));
    assert!(rx.recv_timeout(std::time::Duration::from_secs(10)).is_ok(), "still rendering after 10 s");
}

#[test]
fn transform_whose_offset_overflows_a_scaled_node() {
    // offset -1e300 times the marble's scale 1e15: noise read at -∞.
    refused_or_finite(
        "[textures.t]\ntype = \"transform\"\noffset = [-1e300, 0, 0]\n\
         texture = { type = \"marble\", scale = [1e15, 1, 1] }\n",
    )
    .unwrap();
}

#[test]
fn a_huge_ellipsoid_seen_from_inside_rasterizes_without_overflow() {
    // `attempt to multiply with overflow` in rasterize.rs's `edge` (overflow checks on, as in
    // the test profile); the release build wraps silently. An ellipsoid 1e36 across, the
    // camera inside it: triangles whose screen coordinates are far past the image.
    let src = "kernel = \"povray\"\n\
        [camera]\nposition = [7, 8, -8]\nlook_at = [2, 2, -2]\nup = [0, 0, 1]\nprojection = \"orthographic\"\nheight = 3.875\n\
        [[key]]\nposition = [-0.5, 0.75, 1.75]\nradius = 1e6\naxes = [3.625e30, 1.9375e6, 1.5625e30]\n\
        [render]\nwidth = 7\nheight = 3\nsamples = 4\ncell = 2e35\n";
    let _ = render_toml(src);
}

#[test]
fn a_thin_key_needing_too_many_cells_is_refused_after_sampling_about_the_cap() {
    // The fuzz finding class behind `a_strong_negative_key_is_refused_quickly`: the bound
    // search sampled every candidate brick before the cell cap was checked, so a thin key
    // meshed at a fine cell sampled 540 M cells (2 s) to refuse a 50 M cap. The search now
    // checks the cap (and the cancel flag) between chunks: it stops within a brick
    // (16³ cells) of the cap, and the estimate it reports is what it sampled.
    let scene = softex::parse_scene(
        "[[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\naxes = [1000.0, 1.0, 1.0]\n",
        "thin.toml",
        softex::SceneSyntax::Toml,
    )
    .unwrap();
    let field = softex::Field::new(&scene.model);
    let limit = 20_000_000;
    let opts = softex::PolygonizeOptions::DEFAULT.with_cell(0.05).with_max_cells(limit);
    let e = softex::polygonize(&field, &opts).unwrap_err();
    let softex::PolygonizeError::TooManyCells { estimate, limit: l, .. } = e else { panic!("{e:?}") };
    assert_eq!(l, limit);
    assert!(
        estimate > limit && estimate <= limit + 16 * 16 * 16,
        "sampled {estimate} cells for a cap of {limit}"
    );
    assert!(
        e.to_string().starts_with(
            "cell size 0.05 needs more than max_cells = 20000000 lattice cells (estimated at least "
        ),
        "{e}"
    );
}
