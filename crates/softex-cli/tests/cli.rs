//! The `softex` binary: check, eval and schema, including exit codes and error output.

mod common;

use common::{example, softex_with_input as softex};

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn scene_file(dir: &tempfile::TempDir, name: &str, body: &str) -> String {
    let p = dir.path().join(name);
    std::fs::write(&p, body).unwrap();
    p.display().to_string()
}

#[test]
fn check_prints_a_one_line_summary() {
    let out = softex(&["check", &example("minimal.toml")], "");
    assert!(out.status.success(), "{}", text(&out.stderr));
    let s = text(&out.stdout);
    assert_eq!(s.lines().count(), 1, "{s}");
    assert!(s.contains("ok: 2 keys"), "{s}");
    let out = softex(&["check"], "");
    assert!(out.status.success());
    assert!(text(&out.stdout).starts_with("<default scene>: ok"));
}

#[test]
fn check_takes_the_scene_at_a_time() {
    // fig8: twelve keys gathered at the centre spread onto a ring; the bounds grow.
    let scene = example("fig8-sphere-to-torus.toml");
    let at = |t: &str| {
        let out = softex(&["check", &scene, "--time", t], "");
        assert!(out.status.success(), "{}", text(&out.stderr));
        text(&out.stdout)
    };
    assert_eq!(at("0"), text(&softex(&["check", &scene], "").stdout));
    assert_ne!(at("0"), at("3"));
    let out = softex(&["check", &scene, "--time", "nan"], "");
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn check_reports_errors_with_location_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    let f = scene_file(&dir, "bad.toml", "[[key]]\nposition = [0.0, 0.8, 0.0]\nradius = -1.5\n");
    let out = softex(&["check", &f], "");
    assert_eq!(out.status.code(), Some(1));
    let e = text(&out.stderr);
    assert!(e.starts_with(&format!("{f}:3:10: error: in `key[0].radius`: expected a number > 0")), "{e}");
    let out = softex(&["check", "/nonexistent/scene.toml"], "");
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("cannot read the scene file"), "{}", text(&out.stderr));
    let out = softex(&["check", dir.path().to_str().unwrap()], "");
    assert!(text(&out.stderr).contains("is a directory"));
    let bin = scene_file(&dir, "bin.toml", "");
    std::fs::write(&bin, [0xff, 0xfe, 0x00]).unwrap();
    let out = softex(&["check", &bin], "");
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("not UTF-8"), "{}", text(&out.stderr));
}

#[test]
fn json_scenes_are_recognised_by_extension() {
    let out = softex(&["check", &example("kernels.json")], "");
    assert!(out.status.success(), "{}", text(&out.stderr));
    let dir = tempfile::tempdir().unwrap();
    let f = scene_file(&dir, "s.JSON", "{\"key\": [{\"position\": [0, 0, 0], \"radius\": 0}]}");
    let out = softex(&["check", &f], "");
    assert!(text(&out.stderr).contains(":1:44: error: in `key[0].radius`"), "{}", text(&out.stderr));
}

#[test]
fn eval_writes_one_json_object_per_point() {
    let out = softex(&["eval", &example("minimal.toml")], "0 0 0\n\n# comment\n0 0.8 0.75\n9 9 9\n");
    assert!(out.status.success(), "{}", text(&out.stderr));
    let lines: Vec<serde_json::Value> =
        text(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 3);
    // Both keys at distance 0.8 from the origin, H maps y and y − 1.5: h = −0.75.
    assert!((lines[0]["fhc"][1].as_f64().unwrap() + 0.75).abs() < 1e-12);
    assert_eq!(lines[0]["gradient"].as_array().unwrap().len(), 3);
    // On the upper key's sphere of radius R/2 = 0.75, away from the lower key: F = magic.
    assert!((lines[1]["field"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    assert_eq!(lines[1]["fhc"][2].as_f64().unwrap(), 0.75);
    assert_eq!(lines[2]["field"].as_f64().unwrap(), 0.0);
    assert!(lines[2]["fhc"].is_null());
}

#[test]
fn eval_names_the_malformed_line() {
    let out = softex(&["eval", &example("minimal.toml")], "0 0 0\n1 2\n3 4 5\n");
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("<stdin>:2: error: expected three numbers"), "{}", text(&out.stderr));
    let out = softex(&["eval", &example("minimal.toml")], "0 0 zero\n");
    assert!(text(&out.stderr).contains("<stdin>:1: error: `zero` is not a number (coordinate z)"));
    // A time that is not a finite number is a usage error, as for every command with --time.
    let out = softex(&["eval", "--time", "inf"], "0 0 0\n");
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("'--time <T>': the time must be a finite number of seconds, got inf"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn eval_matches_the_library() {
    let points = "0.1 0.2 0.3\n-0.4 0.5 0.1\n0.0 -1.2 0.3\n";
    let out = softex(&["eval", &example("ellipsoid-and-capsule.toml")], points);
    assert!(out.status.success());
    let src = std::fs::read_to_string(example("ellipsoid-and-capsule.toml")).unwrap();
    let field = softex::Scene::from_toml_str(&src, "x").unwrap().model.field();
    for (line, p) in text(&out.stdout).lines().zip(points.lines()) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let c: Vec<f64> = p.split(' ').map(|s| s.parse().unwrap()).collect();
        let s = field.sample(glam::DVec3::new(c[0], c[1], c[2]));
        assert_eq!(v["field"].as_f64().unwrap(), s.value, "JSON keeps every bit");
        assert_eq!(v["gradient"][0].as_f64().unwrap(), s.gradient.x);
    }
}

#[test]
fn schema_is_json_and_describes_keys() {
    let out = softex(&["schema"], "");
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_str(&text(&out.stdout)).unwrap();
    assert!(v["properties"]["key"].is_object(), "{v}");
    assert!(v.to_string().contains("radius"));
}

#[test]
fn usage_errors_exit_non_zero() {
    let out = softex(&["frobnicate"], "");
    assert_eq!(out.status.code(), Some(2));
    let out = softex(&["eval", "--time", "soon"], "");
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn render_caps_are_errors_naming_the_flags_and_leave_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("capped.png");
    let r = softex(&["render", "-o", out.to_str().unwrap(), "--size", "64x48", "--max-triangles", "10"], "");
    assert_eq!(r.status.code(), Some(1), "{}", text(&r.stderr));
    let e = text(&r.stderr);
    assert!(e.contains("--max-triangles") && e.contains("--cell"), "{e}");
    assert!(!out.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "no temporary file left");
    let r = softex(&["render", "-o", out.to_str().unwrap(), "--size", "64x48", "--max-cells", "0"], "");
    assert_eq!(r.status.code(), Some(2), "0 is not a valid cap: {}", text(&r.stderr));
}

/// Every step of docs/tutorial.md renders (the animated steps at their end, 2 s), and the
/// surface is in the picture.
#[test]
fn every_tutorial_step_renders() {
    let dir = tempfile::tempdir().unwrap();
    for step in ["01-one-key", "02-two-keys", "03-texture", "04-texture-space", "05-animate", "06-finishing"]
    {
        let out = dir.path().join(format!("{step}.png"));
        let o = softex(
            &[
                "render",
                &example(&format!("tutorial/{step}.toml")),
                "-o",
                out.to_str().unwrap(),
                "--size",
                "64x48",
                "--time",
                "2",
                "--alpha",
            ],
            "",
        );
        assert!(o.status.success(), "{step}: {}", text(&o.stderr));
        let bytes = std::fs::read(&out).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (64, 48));
        let covered = buf.chunks(4).filter(|p| p[3] > 128).count();
        assert!(covered > 64, "{step}: the surface covers {covered} pixels");
    }
}

#[test]
fn render_writes_a_16_bit_png_and_the_aov_exr() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("shot.png");
    let r = softex(&["render", "-o", out.to_str().unwrap(), "--size", "64x48", "--png16", "--aov"], "");
    assert!(r.status.success(), "{}", text(&r.stderr));
    let png = std::fs::read(&out).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR: width, height (big-endian), then bit depth and colour type.
    assert_eq!(&png[12..16], b"IHDR");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 64);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 48);
    assert_eq!(png[24], 16, "bit depth");
    let exr = std::fs::read(dir.path().join("shot.exr")).unwrap();
    assert_eq!(&exr[..4], &[0x76, 0x2f, 0x31, 0x01], "not an OpenEXR file");
    for name in ["fhc.X", "fhc.Y", "fhc.Z", "N.X", "N.Y", "N.Z", "Z", "A"] {
        let needle = format!("{name}\0");
        assert!(exr.windows(needle.len()).any(|w| w == needle.as_bytes()), "no channel {name}");
    }
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["shot.exr", "shot.png"]);
}

#[test]
fn render_refuses_other_formats_and_impossible_sizes_leaving_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let jpg = dir.path().join("shot.jpg");
    let r = softex(&["render", "-o", jpg.to_str().unwrap()], "");
    assert_eq!(r.status.code(), Some(1), "{}", text(&r.stderr));
    assert!(text(&r.stderr).contains(".png"), "{}", text(&r.stderr));
    let out = dir.path().join("big.png");
    for size in ["0x10", "20000x10"] {
        let r = softex(&["render", "-o", out.to_str().unwrap(), "--size", size], "");
        assert_eq!(r.status.code(), Some(2), "{size}: {}", text(&r.stderr));
        assert!(text(&r.stderr).contains("1 to 16384"), "{}", text(&r.stderr));
    }
    // Each side allowed, the whole too large: refused before any work, with the limit.
    let r = softex(&["render", "-o", out.to_str().unwrap(), "--size", "16384x16384"], "");
    assert_eq!(r.status.code(), Some(1), "{}", text(&r.stderr));
    assert!(text(&r.stderr).contains("33554432 pixels"), "{}", text(&r.stderr));
    let scene = scene_file(
        &dir,
        "big.toml",
        "[render]\nwidth = 16384\nheight = 16384\n\n[[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n",
    );
    let r = softex(&["render", &scene, "-o", out.to_str().unwrap()], "");
    assert_eq!(r.status.code(), Some(1), "{}", text(&r.stderr));
    let e = text(&r.stderr);
    assert!(e.contains("big.toml:3:10") && e.contains("render.height") && e.contains("33554432"), "{e}");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, ["big.toml"], "no output or temporary file left");
}
