//! The studio's session, natively: what the worker calls, checked against the core's own
//! results (the browser tests, tests/web, check the same against the wasm build).

use serde_json::Value;
use softex::{Animation, PolygonizeOptions, SceneSyntax, DEFAULT_SCENE_TOML};
use softex_wasm::Session;

fn json(s: &str) -> Value {
    serde_json::from_str(s).expect("valid JSON")
}

#[test]
fn the_mesh_is_softex_mesh_with_colours() {
    let mut s = Session::new();
    let info = json(&s.load(DEFAULT_SCENE_TOML, "default.toml", false, 0.0, 640, 480).unwrap());
    let stats = json(&s.polygonize(1.0).unwrap());

    let scene = Animation::parse(DEFAULT_SCENE_TOML, "d", SceneSyntax::Toml).unwrap().scene_at(0.0).unwrap();
    let field = scene.model.field();
    let surface = &scene.surface;
    let color = |fhc: glam::DVec3, _p: glam::DVec3| {
        surface.textures.color(surface.color, fhc).to_array().map(softex::linear_to_srgb8)
    };
    let (mesh, want) = softex::polygonize(&field, &PolygonizeOptions::DEFAULT.with_color(&color)).unwrap();
    let got = s.mesh();
    assert_eq!(got.positions, mesh.positions);
    assert_eq!(got.normals, mesh.normals);
    assert_eq!(got.fhc, mesh.fhc);
    assert_eq!(got.colors, mesh.colors);
    assert_eq!(got.triangles, mesh.triangles);
    assert_eq!(stats["vertices"], want.vertices);
    assert_eq!(stats["components"], 1);

    // The facts the page draws with.
    assert_eq!(info["animated"], false);
    assert_eq!(info["camera"]["fov"], 30.0);
    assert_eq!(info["camera"]["position"], serde_json::json!([0.0, 0.6, 7.5]));
    assert_eq!(info["lights"].as_array().unwrap().len(), 2);
    let keys = info["keys"].as_array().unwrap();
    assert_eq!(keys.len(), 2);
    assert!(keys.iter().all(|k| k["draggable"] == true));
    let (start, end) =
        (keys[0]["start"].as_u64().unwrap() as usize, keys[0]["end"].as_u64().unwrap() as usize);
    assert_eq!(&DEFAULT_SCENE_TOML[start..end], "[0.0, 0.85, 0.0]"); // ASCII: UTF-16 = bytes
}

#[test]
fn a_bad_scene_keeps_the_last_good_one_and_says_where() {
    let mut s = Session::new();
    s.load(DEFAULT_SCENE_TOML, "default.toml", false, 0.0, 640, 480).unwrap();
    s.polygonize(1.0).unwrap();
    let good = s.mesh().positions.clone();

    let bad = DEFAULT_SCENE_TOML.replacen("radius = 1.5", "radius = -1.5", 1);
    let errors = json(&s.load(&bad, "default.toml", false, 0.0, 640, 480).unwrap_err());
    let e = &errors[0];
    let line = bad.lines().position(|l| l.starts_with("radius = -1.5")).unwrap() + 1;
    assert_eq!(e["line"], line);
    assert_eq!(e["column"], "radius = ".len() + 1);
    assert_eq!(e["path"], "key[0].radius");
    assert!(e["text"].as_str().unwrap().starts_with(&format!("default.toml:{line}:")));

    // Still the good scene: the same mesh comes out.
    s.polygonize(1.0).unwrap();
    assert_eq!(s.mesh().positions, good);
}

#[test]
fn keys_moved_by_a_track_are_not_draggable() {
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/fig3-merging-slices.toml"
    ))
    .unwrap();
    let mut s = Session::new();
    let info = json(&s.load(&src, "fig3.toml", false, 0.0, 640, 480).unwrap());
    assert_eq!(info["animated"], true);
    let later = json(&s.set_time(1.0, 640, 480).unwrap());
    let moved: Vec<bool> = later["keys"].as_array().unwrap().iter().map(|k| k["draggable"] == true).collect();
    assert!(moved.contains(&false), "{moved:?}");
}

#[test]
fn render_is_softex_render() {
    let mut s = Session::new();
    s.load(DEFAULT_SCENE_TOML, "default.toml", false, 0.0, 640, 480).unwrap();
    let stats = json(&s.render(r#"{"width": 64, "height": 48}"#).unwrap());
    assert_eq!((stats["width"].as_u64(), stats["height"].as_u64()), (Some(64), Some(48)));
    let rgba = s.rgba();
    assert_eq!(rgba.len(), 64 * 48 * 4);

    let scene = softex::parse_scene(DEFAULT_SCENE_TOML, "d", SceneSyntax::Toml).unwrap();
    let want = softex::render(&scene, &softex::RenderRequest::for_scene(&scene).with_size(64, 48), &|_| {})
        .unwrap()
        .image
        .to_srgb8_with_alpha(false);
    let rgb: Vec<u8> = rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    assert_eq!(rgb, want);
    assert!(s.png().unwrap().starts_with(b"\x89PNG"));

    // The texture filter, as `softex render --texture-filter` sets it.
    s.render(r#"{"width": 64, "height": 48, "texture_filter": "none"}"#).unwrap();
    let none = softex::RenderRequest::for_scene(&scene)
        .with_size(64, 48)
        .with_texture_filter(softex::TextureFilter::None);
    let want_none = softex::render(&scene, &none, &|_| {}).unwrap().image.to_srgb8_with_alpha(false);
    let rgb_none: Vec<u8> = s.rgba().chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    assert_eq!(rgb_none, want_none);
    assert_ne!(rgb_none, rgb, "filtering changed nothing on the default scene's stripes");
    let bad = s.render(r#"{"width": 8, "height": 8, "texture_filter": "gauss"}"#);
    assert!(json(&bad.unwrap_err())[0]["message"]
        .as_str()
        .unwrap()
        .contains("unknown texture filter `gauss`"));

    // A camera of the page's, checked as a scene file's.
    let bad = s.render(r#"{"width": 8, "height": 8, "camera": {"position": [0,0,1], "look_at": [0,0,1], "up": [0,1,0], "fov": 30}}"#);
    assert!(json(&bad.unwrap_err())[0]["message"].as_str().unwrap().contains("look_at"));
}

#[test]
fn the_glb_is_softex_mesh_glb() {
    let mut s = Session::new();
    s.load(DEFAULT_SCENE_TOML, "default.toml", false, 0.0, 640, 480).unwrap();
    let stats = json(&s.polygonize(3.0).unwrap());
    assert!((stats["cell"].as_f64().unwrap() - 0.1875 / 3.0).abs() < 1e-15);
    let mut want = Vec::new();
    softex::write_mesh(s.mesh(), softex::MeshFormat::Glb, &softex::ExportOptions::default(), &mut want)
        .unwrap();
    assert_eq!(s.glb().unwrap(), want);
    assert!(s.mesh().colors.is_some());
}
