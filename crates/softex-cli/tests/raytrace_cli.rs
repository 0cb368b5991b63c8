//! `softex render --renderer raytrace` end to end: outputs, the summary line, and every bad
//! combination of flags as a clear error that leaves no file behind.

mod common;

use common::{entries, examples, png_size, softex, stderr, summary_json};

#[test]
fn raytrace_writes_the_png_and_the_aovs_with_a_summary_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("shot.png");
    let scene = examples().join("ellipsoid-and-capsule.toml");
    let o = softex(&[
        "render",
        scene.to_str().unwrap(),
        "--renderer",
        "raytrace",
        "--samples",
        "9",
        "--shadows",
        "--aov",
        "--alpha",
        "--size",
        "64x48",
        "-o",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    let line = err.lines().last().unwrap();
    assert!(line.contains("64×48, 9 samples/pixel, raytrace with shadows"), "{line}");
    assert!(line.contains("camera rays") && line.contains("shadow rays"), "{line}");
    assert!(line.contains("trace ") && line.contains(" s, total ") && line.contains("AOVs in"), "{line}");
    assert_eq!(png_size(&out), (64, 48));
    let exr = std::fs::read(dir.path().join("shot.exr")).unwrap();
    assert_eq!(&exr[..4], &[0x76, 0x2f, 0x31, 0x01], "not an OpenEXR file");
    assert_eq!(entries(dir.path()), vec!["shot.exr", "shot.png"]);
}

#[test]
fn the_default_scene_ray_traces_with_the_scene_s_samples() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    let o = softex(&["render", "--renderer", "raytrace", "--size", "80x60", "-o", out.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("80×60, 16 samples/pixel, raytrace,"), "{err}");
    assert_eq!(png_size(&out), (80, 60));
    // Every n×n up to 8×8.
    for n in ["1", "4", "25", "36", "49", "64"] {
        let o = softex(&[
            "render",
            "--renderer",
            "raytrace",
            "--samples",
            n,
            "--aa-threshold",
            "0",
            "--size",
            "16x12",
            "-o",
            out.to_str().unwrap(),
            "--summary",
            "json",
        ]);
        let v = summary_json(&o);
        assert_eq!(v["stats"]["samples"].as_u64(), n.parse().ok(), "{v}");
        assert_eq!(v["stats"]["renderer"], "raytrace", "{v}");
        assert!(
            v["stats"]["mesh"].is_null() && v["stats"]["trace"]["primary_rays"].as_u64() > Some(0),
            "{v}"
        );
    }
}

/// `softex render -o X.png --size 16x12 ARGS` fails: the exit code, no panic, the message
/// contains `needle`, and no file appears.
fn assert_fails(args: &[&str], code: i32, needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    let mut all = vec!["render", "-o", out.to_str().unwrap(), "--size", "16x12"];
    all.extend_from_slice(args);
    common::assert_fails(&all, code, &[needle]);
    assert!(entries(dir.path()).is_empty(), "{args:?} left files behind");
}

#[test]
fn bad_flags_are_clear_errors() {
    // Sample counts: parsed for both renderers, then checked against the one chosen.
    assert_fails(&["--samples", "10"], 2, "1, 4, 9, 16, 25, 36, 49 or 64");
    assert_fails(&["--renderer", "raytrace", "--samples", "0"], 2, "n×n for n = 1 to 8");
    assert_fails(&["--samples", "9"], 1, "not supported by the rasterizer: use 1, 4, 16 or 64");
    // Ray-tracer-only flags with the rasterizer.
    assert_fails(&["--shadows"], 1, "--shadows needs the ray tracer (--renderer raytrace)");
    assert_fails(&["--aa-threshold", "0.2"], 1, "--aa-threshold needs the ray tracer");
    assert_fails(&["--renderer", "raytrace", "--aa-threshold", "-1"], 2, "finite number >= 0");
    assert_fails(&["--renderer", "raytrace", "--aa-threshold", "nan"], 2, "finite number >= 0");
    assert_fails(&["--renderer", "povray"], 2, "raytrace");
    assert_fails(&["--renderer", "raytrace", "--cell", "0.1"], 1, "the ray tracer uses none");
}

/// `[render] renderer = "raytrace"` (with its `samples`, `shadows`, `aa_threshold`) is the
/// default the flags override.
#[test]
fn the_scene_can_choose_the_ray_tracer() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(
        &scene,
        "[render]\nrenderer = \"raytrace\"\nsamples = 9\nshadows = true\nwidth = 40\nheight = 30\n\
         [[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n",
    )
    .unwrap();
    let out = dir.path().join("a.png");
    let o = softex(&["render", scene.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("raytrace with shadows") && e.contains("9 samples/pixel") && e.contains("40×30"),
        "{e}"
    );
    let o = softex(&["render", scene.to_str().unwrap(), "-o", out.to_str().unwrap(), "--renderer", "raster"]);
    let e = stderr(&o);
    assert!(!o.status.success() && e.contains("9"), "raster takes 1, 4, 16 or 64 samples: {e}");
    let o = softex(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--renderer",
        "raster",
        "--samples",
        "4",
    ]);
    let e = stderr(&o);
    assert!(o.status.success() && e.contains("triangles") && !e.contains("raytrace"), "{e}");
}

/// `--texture-filter` on render and animate: `none` gives the same image as the scene's own
/// `[render] texture_filter = "none"`, `box` the default's, the two differ on a striped scene,
/// and a bad name is a usage error.
#[test]
fn texture_filter_flag_overrides_the_scene() {
    let dir = tempfile::tempdir().unwrap();
    let fig4 = std::fs::read_to_string(examples().join("fig4-offset.toml")).unwrap();
    let plain = dir.path().join("plain.toml");
    let none = dir.path().join("none.toml");
    std::fs::write(&plain, &fig4).unwrap();
    std::fs::write(&none, format!("{fig4}\n[render]\ntexture_filter = \"none\"\n")).unwrap();
    let png = |name: &str, scene: &std::path::Path, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args =
            vec!["render", scene.to_str().unwrap(), "--size", "96x72", "-o", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = softex(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(out).unwrap()
    };
    let default = png("default.png", &plain, &[]);
    let scene_none = png("scene-none.png", &none, &[]);
    let flag_none = png("flag-none.png", &plain, &["--texture-filter", "none"]);
    let flag_box = png("flag-box.png", &none, &["--texture-filter", "box"]);
    assert_eq!(flag_none, scene_none, "--texture-filter none differs from the scene's none");
    assert_eq!(flag_box, default, "--texture-filter box differs from the default");
    assert_ne!(default, scene_none, "filtering changed nothing on stripes");
    // The ray tracer takes it too.
    png("rt.png", &plain, &["--renderer", "raytrace", "--samples", "1", "--texture-filter", "none"]);
    // animate: `--texture-filter none` makes the frame the scene's `none` makes.
    let frame = |scene: &std::path::Path, extra: &[&str], dir_name: &str| {
        let frames = dir.path().join(dir_name);
        let out = format!("{}/", frames.display());
        let mut args =
            vec!["animate", scene.to_str().unwrap(), "--size", "96x72", "--frames", "1", "-o", &out];
        args.extend_from_slice(extra);
        let o = softex(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(entries(&frames), vec!["frame_00001.png"]);
        std::fs::read(frames.join("frame_00001.png")).unwrap()
    };
    let animated_none = frame(&none, &[], "a");
    assert_eq!(frame(&plain, &["--texture-filter", "none"], "b"), animated_none);
    assert_ne!(frame(&plain, &[], "c"), animated_none);
    assert_fails(&["--texture-filter", "gauss"], 2, "`gauss` is not a texture filter: use `box` or `none`");
}
