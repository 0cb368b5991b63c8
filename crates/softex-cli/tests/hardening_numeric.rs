//! Regression tests for the numeric findings of issue 18 (items 4, 5, 6 and 9's `eval`), one per
//! finding, named after it: the numeric-range rule (docs/limits.md), scale-free framing, and
//! meshing far from the origin.

mod common;

use std::path::{Path, PathBuf};

use common::*;

/// A one-key scene file in `dir`.
fn one_key(dir: &Path, name: &str, position: &str, radius: &str, extra: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("[[key]]\nposition = [{position}]\nradius = {radius}\n{extra}")).unwrap();
    path
}

/// The decoded RGBA bytes of a PNG.
fn pixels(path: &Path) -> Vec<u8> {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    buf
}

/// Finding 4: values that used to pass `check` and panic in `render` (camera.rs "a valid
/// camera") are refused by `check` itself, at the value, with the allowed range; `render`
/// refuses them the same way (exit 1, never 101).
#[test]
fn huge_values_are_refused_at_check_instead_of_panicking_in_render() {
    let dir = tempfile::tempdir().unwrap();
    for (name, position, radius, extra, field) in [
        ("radius", "0, 0, 0", "1e160", "", "key[0].radius"),
        ("radius_1e39", "0, 0, 0", "1e39", "", "key[0].radius"),
        ("position", "1e308, 0, 0", "1", "", "key[0].position"),
        ("axes", "0, 0, 0", "1", "axes = [1e300, 1, 1]\n", "key[0].axes"),
        ("tiny", "0, 0, 0", "1e-31", "", "key[0].radius"),
        ("strength", "0, 0, 0", "1", "strength = 1e31\n", "key[0].strength"),
        // Each number alone is in range; the extent R·axis is not.
        ("extent", "0, 0, 0", "1e20", "axes = [1e20, 1, 1]\n", "key[0].axes"),
    ] {
        let path = one_key(dir.path(), name, position, radius, extra);
        let p = path_str(&path);
        let err =
            assert_fails(&["check", p], 1, &[field, "outside softex's numeric range", "docs/limits.md"]);
        assert!(err.contains("1e-30..1e30") || err.contains("-1e30..1e30"), "{err}");
        let out = dir.path().join(format!("{name}.png"));
        for renderer in ["raster", "raytrace"] {
            assert_fails(
                &["render", p, "-o", path_str(&out), "--size", "16x12", "--renderer", renderer],
                1,
                &[field],
            );
        }
        assert!(!out.exists());
    }
    // A camera far outside the range is refused at its value too.
    let path = one_key(dir.path(), "camera", "0, 0, 0", "1", "[camera]\nposition = [1e300, 0, 5]\n");
    assert_fails(&["check", path_str(&path)], 1, &["camera.position", "numeric range"]);
}

/// Finding 4: a track that grows a radius past the range passes no longer: `check` reports the
/// time and the track, and so does `animate` (it used to crash after frame 0).
#[test]
fn a_track_leaving_the_numeric_range_is_refused_by_check_at_its_time() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grow.toml");
    std::fs::write(
        &path,
        "duration = 2.0\nfps = 4\n[[key]]\nname = \"a\"\nposition = [0, 0, 0]\nradius = 1\n\
         [[track]]\ntarget = \"key.a.radius\"\nvelocity = 1e30\n",
    )
    .unwrap();
    let p = path_str(&path);
    assert_fails(&["check", p], 1, &["track[0]", "at t = ", "key[0].radius", "numeric range"]);
    let out = dir.path().join("frames");
    assert_fails(&["animate", p, "-o", &format!("{}/", path_str(&out)), "--size", "16x12"], 1, &["track[0]"]);
    // A keyframe value out of range is refused where it is written.
    std::fs::write(
        &path,
        "[[key]]\nname = \"a\"\nposition = [0, 0, 0]\nradius = 1\n\
         [[track]]\ntarget = \"key.a.radius\"\nkeys = [[0, 1], [1, 1e200]]\n",
    )
    .unwrap();
    assert_fails(&["check", p], 1, &["track[0].keys", "numeric range"]);
}

/// Finding 6: auto-framing makes scale irrelevant: one key of radius 1e-30, 1e-12, 1, 1e12 or
/// 1e30 renders the same picture, byte for byte, with either renderer (it was blank at 1e-12).
#[test]
fn a_scene_renders_the_same_picture_at_any_scale() {
    let dir = tempfile::tempdir().unwrap();
    for renderer in ["raster", "raytrace"] {
        let mut first: Option<Vec<u8>> = None;
        for r in ["1", "1e-30", "1e-12", "1e12", "1e30"] {
            let path = one_key(dir.path(), &format!("r{r}"), "0, 0, 0", r, "");
            let out = dir.path().join(format!("r{r}-{renderer}.png"));
            let o = softex(&[
                "render",
                path_str(&path),
                "-o",
                path_str(&out),
                "--size",
                "40x30",
                "--renderer",
                renderer,
            ]);
            assert!(o.status.success() && !stderr(&o).contains("warning"), "{r}: {}", stderr(&o));
            let px = pixels(&out);
            match &first {
                None => first = Some(px),
                Some(f) => assert!(*f == px, "radius {r} ({renderer}) renders a different picture"),
            }
        }
    }
}

/// Finding 6: a key too far from the origin for its size (x ≥ 1e16 for radius 1 rendered a
/// blank ray-traced image) is refused with the ratio and the remedy.
#[test]
fn a_key_too_far_for_its_size_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = one_key(dir.path(), "far", "1e16, 0, 0", "1", "");
    assert_fails(&["check", path_str(&path)], 1, &["key[0].position", "1e12", "nearer the origin"]);
    // 1e12 extents away is still accepted (and renders: the next test).
    let path = one_key(dir.path(), "near_enough", "1e12, 0, 0", "1", "");
    assert!(softex(&["check", path_str(&path)]).status.success());
}

/// Finding 5: a radius-1 key far from the origin (x = 2049 failed with "below f32 resolution")
/// meshes and renders: the mesh is made relative to a local origin, PLY and OBJ carry world
/// positions in double, and the raster picture matches the one at the origin.
#[test]
fn objects_far_from_the_origin_mesh_in_a_local_frame() {
    let dir = tempfile::tempdir().unwrap();
    let near = one_key(dir.path(), "near", "0, 0, 0", "1", "");
    let near_png = dir.path().join("near.png");
    let o = softex(&["render", path_str(&near), "-o", path_str(&near_png), "--size", "40x30"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for x in ["2049", "1e6", "1e9"] {
        let far = one_key(dir.path(), &format!("x{x}"), &format!("{x}, 0, 0"), "1", "");
        let obj = dir.path().join(format!("x{x}.obj"));
        let o = softex(&["mesh", path_str(&far), "-o", path_str(&obj), "--cell", "0.01"]);
        assert!(o.status.success(), "x = {x}: {}", stderr(&o));
        let cx: f64 = x.parse().unwrap();
        let text = std::fs::read_to_string(&obj).unwrap();
        let mut n = 0;
        for line in text.lines().filter(|l| l.starts_with("v ")) {
            let p: Vec<f64> = line.split_whitespace().skip(1).take(3).map(|v| v.parse().unwrap()).collect();
            // On the sphere of radius 1/2 (one key alone, magic 0.5), to far better than a cell.
            let d = ((p[0] - cx).powi(2) + p[1].powi(2) + p[2].powi(2)).sqrt();
            assert!((d - 0.5).abs() < 1e-4, "x = {x}: vertex at distance {d}");
            n += 1;
        }
        assert!(n > 1000, "x = {x}: {n} vertices");
        let ply = dir.path().join(format!("x{x}.ply"));
        let o = softex(&["mesh", path_str(&far), "-o", path_str(&ply), "--cell", "0.01"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let head = std::fs::read(&ply).unwrap();
        assert!(String::from_utf8_lossy(&head[..400]).contains("property double x"));
        let png = dir.path().join(format!("x{x}.png"));
        let o = softex(&["render", path_str(&far), "-o", path_str(&png), "--size", "40x30"]);
        assert!(o.status.success() && !stderr(&o).contains("warning"), "{}", stderr(&o));
        // The same picture up to the lattice's alignment: few pixels differ, none by much.
        let (a, b) = (pixels(&near_png), pixels(&png));
        let differ = a.iter().zip(&b).filter(|(p, q)| p.abs_diff(**q) > 24).count();
        assert!(differ * 100 < a.len(), "x = {x}: {differ} of {} bytes differ", a.len());
    }
    // Near the origin nothing changes: positions stay f32 world coordinates.
    let ply = dir.path().join("near.ply");
    assert!(softex(&["mesh", path_str(&near), "-o", path_str(&ply)]).status.success());
    assert!(String::from_utf8_lossy(&std::fs::read(&ply).unwrap()[..400]).contains("property float x"));
}

/// Finding 9 (eval): at the largest radius allowed the field is exact (1 at the key's centre,
/// the kernel's value at R/2), and the radius of the report (1e155: field 0 and `null`) is
/// refused by the range rule.
#[test]
fn eval_is_exact_at_the_largest_radius_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let path = one_key(dir.path(), "big", "0, 0, 0", "1e30", "");
    let o = softex_with_input(&["eval", path_str(&path)], "0 0 0\n5e29 0 0\n");
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> =
        stdout(&o).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines[0]["field"], 1.0);
    assert!(lines[0]["fhc"].is_array(), "{}", lines[0]);
    // Wyvill at u = (d/R)² = 1/4: 1 − 4/9·u³ + 17/9·u² − 22/9·u.
    let u: f64 = 0.25;
    let want = 1.0 - 4.0 / 9.0 * u.powi(3) + 17.0 / 9.0 * u.powi(2) - 22.0 / 9.0 * u;
    let got = lines[1]["field"].as_f64().unwrap();
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    let path = one_key(dir.path(), "huge", "0, 0, 0", "1e155", "");
    let o = softex_with_input(&["eval", path_str(&path)], "0 0 0\n");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("numeric range"), "{}", stderr(&o));
}

/// Finding 5 with filtered textures (on by default): striped keys far from the origin, whose
/// meshes are stored relative to a local origin, show the stripes they show at the origin.
#[test]
fn filtered_textures_far_from_the_origin_match_the_origin() {
    let dir = tempfile::tempdir().unwrap();
    let stripes = "[textures.s]\ntype = \"stripes\"\naxis = \"h\"\nperiod = 0.13\n\
                   colors = [\"#d9482b\", \"#f2e3c6\", \"#3a6ea5\"]\n[surface]\ncolor = \"s\"\n";
    let render = |name: &str, x: &str| {
        let path = one_key(dir.path(), name, &format!("{x}, 0, 0"), "1", stripes);
        let png = dir.path().join(format!("{name}.png"));
        let o =
            softex(&["render", path_str(&path), "-o", path_str(&png), "--size", "320x240", "--cell", "0.05"]);
        assert!(o.status.success(), "x = {x}: {}", stderr(&o));
        pixels(&png)
    };
    let near = render("near", "0");
    // Only the lattice's alignment differs: at x = 1e9 about 0.1 % of the bytes by more than
    // 4 (the raster's own error against a ray trace, which is the same there as here, moves
    // with it), mean 0.02; before the filter worked in the mesh's local frame, the far mesh
    // fell back to linear <f,h,c> (0.5 %, mean 0.09), and took f32 world positions at x = 1e9
    // (64 apart) for its fragments.
    for (x, most) in [("1e6", 0.0015), ("1e9", 0.0015)] {
        let far = render(&format!("x{x}"), x);
        let d: Vec<u8> = near.iter().zip(&far).map(|(p, q)| p.abs_diff(*q)).collect();
        let off = d.iter().filter(|&&v| v > 4).count();
        let mean = d.iter().map(|&v| f64::from(v)).sum::<f64>() / d.len() as f64;
        assert!((off as f64) < most * d.len() as f64, "x = {x}: {off} of {} bytes differ by > 4", d.len());
        assert!(mean < 0.03, "x = {x}: mean |Δ| {mean:.3}");
    }
}
