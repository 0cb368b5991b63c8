//! Visibility culling (`RenderRequest::visibility_culling`): the raster renderer meshes only
//! what the camera can see, and its images are bitwise those of the whole mesh, on every
//! example, the gallery's extra scenes and random scenes, from cameras far, near, inside the
//! bounding box and just off the surface.

use glam::DVec3;
use proptest::prelude::*;
use softex::{
    render_raster, Camera, Image, PolygonizeOptions, Projection, RenderRequest, Scene, SceneSyntax,
};

fn scene(src: &str) -> Scene {
    Scene::from_toml_str(src, "test.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// Every scene of `examples/` (and the tutorial's) at time 0.
fn examples() -> Vec<(String, Scene)> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let mut names = Vec::new();
    for dir in [root.clone(), root.join("tutorial")] {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for e in entries {
            let p = e.unwrap().path();
            if matches!(p.extension().and_then(|e| e.to_str()), Some("toml" | "json")) {
                names.push(p);
            }
        }
    }
    names.sort();
    assert!(names.len() >= 15, "examples/ holds the figure scenes");
    let mut out = vec![("<default>".to_string(), Scene::default_scene())];
    for p in names {
        let name = p.display().to_string();
        let src = std::fs::read_to_string(&p).unwrap();
        match Scene::parse(&src, &name, SceneSyntax::from_name(&name)) {
            Ok(s) => out.push((name, s)),
            // Scenes that read particle files need the files beside them (examples.rs checks
            // them through a front end's loader).
            Err(e) if src.contains("[[particles]]") => drop(e),
            Err(e) => panic!("{e}"),
        }
    }
    out
}

/// Bitwise equality of two images (pixels and alpha).
fn same(a: &Image, b: &Image) -> Option<usize> {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let bits = |v: glam::Vec3| v.to_array().map(f32::to_bits);
    (0..a.pixels.len())
        .find(|&i| bits(a.pixels[i]) != bits(b.pixels[i]) || a.alpha[i].to_bits() != b.alpha[i].to_bits())
}

/// Renders `scene` with and without culling; asserts the images are bitwise equal and returns
/// the triangle counts (culled, whole).
///
/// Cameras near the surface make the automatic cell tiny (it follows the pixel footprint at the
/// bounds' centre), too many cells for the whole mesh: `auto_cell` false takes the
/// polygonizer's default cell instead.
fn compare(name: &str, scene: &Scene, w: u32, h: u32, auto_cell: bool) -> (usize, usize) {
    let field = scene.model.try_field().unwrap();
    let cell = if auto_cell { scene.render.cell } else { PolygonizeOptions::default_cell(&field) };
    let req = RenderRequest::for_scene(scene)
        .with_size(w, h)
        .with_renderer(softex::RendererKind::Raster)
        .with_cell(cell);
    let whole = render_raster(scene, &field, &req.with_visibility_culling(false), &|_| {}).unwrap();
    // The view frustum alone (the default), then with occlusion culling.
    let frustum = render_raster(scene, &field, &req.with_visibility_culling(true), &|_| {}).unwrap();
    if let Some(i) = same(&frustum.image, &whole.image) {
        panic!("{name}: pixel ({}, {}) differs with frustum culling", i as u32 % w, i as u32 / w);
    }
    assert!(frustum.mesh.triangles.len() <= whole.mesh.triangles.len(), "{name}");
    let req = req.with_visibility_culling(true).with_occlusion_culling(true);
    let culled = render_raster(scene, &field, &req, &|_| {}).unwrap();
    if let Some(i) = same(&culled.image, &whole.image) {
        panic!(
            "{name}: pixel ({}, {}) differs: {:?} α {} (culled) vs {:?} α {} (whole)",
            i as u32 % w,
            i as u32 / w,
            culled.image.pixels[i],
            culled.image.alpha[i],
            whole.image.pixels[i],
            whole.image.alpha[i]
        );
    }
    assert!(culled.mesh.triangles.len() <= whole.mesh.triangles.len(), "{name}");
    (culled.mesh.triangles.len(), whole.mesh.triangles.len())
}

/// The scene's own camera, and cameras nearer, inside the bounding box, just off the surface,
/// looking past the object, and orthographic.
fn cameras(scene: &Scene, w: u32, h: u32) -> Vec<(&'static str, Camera)> {
    let base = scene.camera_for(w, h);
    let b = scene.model.surface_bounds();
    let (center, size) = (b.center(), b.size().length().max(1e-6));
    let from = base.position - base.look_at;
    let mut out = vec![("own", base)];
    out.push(("near", Camera { position: base.look_at + from * 0.3, ..base }));
    out.push(("close", Camera { position: base.look_at + from * 0.08, ..base }));
    // Inside the bounding box, off-centre, looking at a corner.
    out.push((
        "inside",
        Camera { position: center + b.size() * DVec3::new(0.13, -0.07, 0.11), look_at: b.max, ..base },
    ));
    // Just off the surface: along the view ray from the eye to the first key, stop a hair
    // outside it (the key's own sphere of radius R/2 is about where its surface lies).
    if let Some(k) = scene.model.keys.first() {
        let dir = (base.position - k.position).normalize_or(DVec3::Z);
        let eye = k.position + dir * (0.5 * k.radius * 1.02 + 1e-3 * size);
        out.push(("skin", Camera { position: eye, look_at: k.position, ..base }));
    }
    // Half the object out of view.
    out.push(("aside", Camera { look_at: base.look_at + base.basis().unwrap().0 * 0.5 * size, ..base }));
    out.push(("ortho", Camera { projection: Projection::Orthographic { height: 0.4 * size }, ..base }));
    out
}

fn with_camera(scene: &Scene, camera: Camera) -> Scene {
    let mut s = scene.clone();
    s.camera = Some(camera);
    s
}

#[test]
fn every_example_renders_bitwise_the_same_with_culling_from_every_camera() {
    let (w, h) = (96, 72);
    let (mut culled, mut whole) = (0, 0);
    for (name, scene) in examples() {
        for (label, camera) in cameras(&scene, w, h) {
            let (c, a) =
                compare(&format!("{name} ({label})"), &with_camera(&scene, camera), w, h, label == "own");
            culled += c;
            whole += a;
        }
    }
    // The close-ups and the views aside leave much of the surface out.
    assert!(culled * 10 < whole * 9, "culling meshed {culled} of {whole} triangles");
}

/// Bumps (both forms) and the colours blend (the gallery's scenes beyond the examples), and the
/// per-vertex texture path.
#[test]
fn gallery_extras_render_bitwise_the_same_with_culling() {
    let sphere = |tex: &str, surface: &str| {
        format!(
            "[camera]\nposition = [0.0, 0.0, 6.0]\nfov = 25\n[textures.t]\n{tex}\n[surface]\ncolor = \"t\"\n{surface}\n\
             [[key]]\nposition = [0, 0, 0]\nradius = 2.0\n[[key]]\nposition = [1.2, 0.3, 0]\nradius = 1.4\n"
        )
    };
    let scenes = [
        sphere(
            "type = \"marble\"\nperiod = 0.8\nscale = 2\namount = 1.5",
            "bump = { texture = { type = \"fbm\", scale = 3 }, strength = 0.15 }",
        ),
        sphere(
            "type = \"solid\"\ncolor = \"#c0b8a8\"",
            "bump = { alpha = { type = \"noise\", scale = 3 }, beta = { type = \"noise\", scale = 3 }, strength = 0.4 }",
        ),
        sphere("type = \"checks\"\nsize = 0.3", "texture_at = \"vertex\""),
    ];
    for (i, src) in scenes.iter().enumerate() {
        let s = scene(src);
        for (label, camera) in cameras(&s, 80, 60) {
            compare(&format!("extra {i} ({label})"), &with_camera(&s, camera), 80, 60, label == "own");
        }
    }
}

/// A tiny droplet seen through a gap between two large blobs, far behind them: everything in
/// front is culled or not, the droplet's pixels are there.
#[test]
fn a_tiny_droplet_behind_a_gap_is_not_lost() {
    let src = "[camera]\nposition = [0.0, 0.0, 10.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 30\n\
               [[key]]\nposition = [-1.6, 0, 2]\nradius = 3.0\n\
               [[key]]\nposition = [1.6, 0, 2]\nradius = 3.0\n\
               [[key]]\nposition = [0, 0, -6]\nradius = 0.25\n";
    let s = scene(src);
    let (w, h) = (160, 120);
    compare("droplet", &s, w, h, true);
    // The droplet is visible: some pixel near the centre is covered by it alone.
    let field = s.model.try_field().unwrap();
    let out = render_raster(&s, &field, &RenderRequest::for_scene(&s).with_size(w, h), &|_| {}).unwrap();
    let centre = (w / 2 + w * (h / 2)) as usize;
    assert!(out.image.alpha[centre] > 0.0, "the droplet shows through the gap");
}

/// A torus seen through its hole, from its axis, near and far: what lies behind the hole (a
/// second key) shows through, bitwise.
#[test]
fn a_torus_seen_through_its_hole() {
    for z in [3.0, 1.2, 0.4] {
        // A ring of keys makes the torus; a key behind it shows through the hole.
        let mut src = format!(
            "[camera]\nposition = [0.0, 0.0, {z}]\nlook_at = [0.0, 0.0, -3.0]\nfov = 40\n\
             [[key]]\nposition = [0, 0, -3]\nradius = 0.8\n"
        );
        for i in 0..24 {
            let a = f64::from(i) * std::f64::consts::TAU / 24.0;
            src.push_str(&format!("[[key]]\nposition = [{}, {}, 0]\nradius = 0.5\n", a.cos(), a.sin()));
        }
        compare(&format!("torus from z = {z}"), &scene(&src), 120, 90, true);
        compare(&format!("torus from z = {z}, default cell"), &scene(&src), 120, 90, false);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Random key sets, random cameras (outside, inside the box, close): bitwise the same.
    #[test]
    fn random_scenes_render_bitwise_the_same_with_culling(
        keys in prop::collection::vec(((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 0.2f64..0.9, 0.5f64..1.5), 1..12),
        eye in (-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0),
        look in (-0.8f64..0.8, -0.8f64..0.8, -0.8f64..0.8),
        fov in 15.0f64..80.0,
    ) {
        let mut src = format!(
            "[camera]\nposition = [{}, {}, {}]\nlook_at = [{}, {}, {}]\nfov = {fov}\n",
            eye.0, eye.1, eye.2, look.0, look.1, look.2
        );
        prop_assume!(DVec3::new(eye.0 - look.0, eye.1 - look.1, eye.2 - look.2).length() > 0.05);
        prop_assume!(DVec3::new(eye.0 - look.0, eye.1 - look.1, eye.2 - look.2).normalize().y.abs() < 0.99);
        for ((x, y, z), r, s) in keys {
            src.push_str(&format!("[[key]]\nposition = [{x}, {y}, {z}]\nradius = {r}\nstrength = {s}\n"));
        }
        compare("random", &scene(&src), 64, 48, false);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    /// Random keys of every kernel and shape, some negative (the occluder from the keys' solo
    /// balls must leave out those a negative key reaches), seen from outside, inside the box
    /// and close: bitwise the same.
    #[test]
    fn random_mixed_keys_render_bitwise_the_same_with_culling(
        keys in prop::collection::vec((
            (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 0.3f64..1.0, -0.8f64..2.0, 0usize..5,
            prop::option::of(0.2f64..1.0), (0.0f64..90.0, 0.0f64..90.0),
        ), 1..10),
        eye in (-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0),
        look in (-0.8f64..0.8, -0.8f64..0.8, -0.8f64..0.8),
        magic in 0.2f64..0.7,
    ) {
        prop_assume!(DVec3::new(eye.0 - look.0, eye.1 - look.1, eye.2 - look.2).length() > 0.05);
        prop_assume!(DVec3::new(eye.0 - look.0, eye.1 - look.1, eye.2 - look.2).normalize().y.abs() < 0.99);
        let mut src = format!(
            "magic = {magic}\n[camera]\nposition = [{}, {}, {}]\nlook_at = [{}, {}, {}]\nfov = 40\n",
            eye.0, eye.1, eye.2, look.0, look.1, look.2
        );
        for ((x, y, z), r, s, kernel, length, rot) in keys {
            let s = if s.abs() < 0.1 { 1.0 } else { s };
            src.push_str(&format!(
                "[[key]]\nposition = [{x}, {y}, {z}]\nradius = {r}\nstrength = {s}\nkernel = \"{}\"\n\
                 rotation = [{}, {}, 0]\n",
                softex::Kernel::ALL[kernel].name(), rot.0, rot.1
            ));
            if let Some(l) = length {
                src.push_str(&format!("shape = \"segment\"\nlength = {l}\n"));
            }
        }
        compare("random mixed", &scene(&src), 64, 48, false);
    }
}

/// Occlusion: a cluster of keys hidden behind a large blob is not meshed, and the image is
/// bitwise the whole mesh's.
#[test]
fn what_a_blob_hides_is_not_meshed() {
    let mut src = String::from(
        "[camera]\nposition = [0.0, 0.0, 8.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 30\n\
         [render]\ncell = 0.02\n[[key]]\nposition = [0, 0, 2]\nradius = 3.0\n",
    );
    for i in 0..40 {
        let t = f64::from(i);
        src.push_str(&format!(
            "[[key]]\nposition = [{}, {}, {}]\nradius = 0.5\n",
            0.5 * (t * 1.3).sin(),
            0.5 * (t * 0.7).cos(),
            -1.0 - 0.5 * (t * 0.4).sin()
        ));
    }
    let (culled, whole) = compare("hidden cluster", &scene(&src), 160, 120, true);
    assert!(10 * culled < 6 * whole, "meshed {culled} of {whole} triangles");
}

/// Culling keeps the output independent of the thread count: the same mesh, bitwise, with 1
/// and 2 threads (the bricks are taken nearest first in waves of fixed size).
#[test]
fn culled_meshes_do_not_depend_on_the_thread_count() {
    let s = scene(
        "[camera]\nposition = [0.3, 0.4, 3.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 35\n\
         [[key]]\nposition = [0, 0, 0]\nradius = 1.2\n[[key]]\nposition = [0.6, 0.2, -0.5]\nradius = 1.0\n\
         [[key]]\nposition = [-0.5, -0.3, -0.9]\nradius = 0.9\n[[key]]\nposition = [0.1, 0.5, -1.4]\nradius = 0.8\n",
    );
    let field = s.model.try_field().unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let req = RenderRequest::for_scene(&s).with_size(120, 90).with_occlusion_culling(true);
            let out = render_raster(&s, &field, &req, &|_| {}).unwrap();
            (out.mesh.positions, out.mesh.triangles, out.image.pixels)
        })
    };
    assert!(run(1) == run(2));
}
