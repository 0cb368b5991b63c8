//! `--summary json` on `mesh`, `render` and `animate`: one JSON object on one line of standard
//! output, no human line, and figures that agree with the files written; and the human line's
//! wording, built from the same figures.

mod common;

use std::path::Path;

use common::{ffprobe, have_ffmpeg, path_str, png_size, softex, stderr, summary_json};
use serde_json::Value;

/// `softex ARGS --summary json`: the summary, after checking that standard error holds
/// warnings at most (no human line).
fn json(args: &[&str]) -> Value {
    let mut all = args.to_vec();
    all.extend(["--summary", "json"]);
    let o = softex(&all);
    let v = summary_json(&o);
    let first = format!("{{\"command\":\"{}\",", args[0]);
    assert!(common::stdout(&o).starts_with(&first), "the command comes first: {}", common::stdout(&o));
    let err = stderr(&o);
    assert!(err.lines().all(|l| l.contains(": warning: ")), "no human line with --summary json: {err}");
    v
}

/// `v[key]` as an unsigned number.
fn uint(v: &Value, key: &str) -> u64 {
    v[key].as_u64().unwrap_or_else(|| panic!("`{key}` is not a whole number in {v}"))
}

/// `v[key]` as a number of seconds (finite, ≥ 0).
fn seconds(v: &Value, key: &str) -> f64 {
    let s = v[key].as_f64().unwrap_or_else(|| panic!("`{key}` is not a number in {v}"));
    assert!(s.is_finite() && s >= 0.0, "{key} = {s}");
    s
}

/// Whether the object has exactly these keys (in any order: `Value` sorts them).
fn has_keys(v: &Value, want: &[&str]) -> bool {
    let mut want = want.to_vec();
    want.sort_unstable();
    v.as_object().unwrap().keys().map(String::as_str).eq(want)
}

/// `element NAME N` of a PLY header.
fn ply_count(path: &Path, element: &str) -> u64 {
    let bytes = std::fs::read(path).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    let line = text.lines().find(|l| l.starts_with(&format!("element {element} "))).unwrap();
    line.rsplit(' ').next().unwrap().parse().unwrap()
}

#[test]
fn mesh_json_matches_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let scene = common::example("fig3-merging-slices.toml");
    let out = dir.path().join("m.ply");
    let v = json(&["mesh", &scene, "-o", path_str(&out), "--colors", "--time", "1"]);
    assert!(
        has_keys(
            &v,
            &[
                "command",
                "scene",
                "time",
                "output",
                "format",
                "encoding",
                "colors",
                "vertices",
                "triangles",
                "components",
                "cell",
                "empty",
                "mesh_s",
                "total_s",
                "stats"
            ]
        ),
        "{v}"
    );
    assert_eq!(v["command"], "mesh");
    assert_eq!(v["scene"], scene.as_str());
    assert_eq!(v["time"], 1.0);
    assert_eq!(v["output"], path_str(&out));
    assert_eq!((v["format"].as_str(), v["encoding"].as_str()), (Some("ply"), Some("binary")));
    assert_eq!((v["colors"].as_bool(), v["empty"].as_bool()), (Some(true), Some(false)));
    let (vertices, triangles) = (uint(&v, "vertices"), uint(&v, "triangles"));
    assert_eq!(ply_count(&out, "vertex"), vertices);
    assert_eq!(ply_count(&out, "face"), triangles);
    assert!(uint(&v, "components") >= 1);
    assert!(seconds(&v, "total_s") >= seconds(&v, "mesh_s"));
    let st = &v["stats"];
    assert_eq!((uint(st, "vertices"), uint(st, "triangles")), (vertices, triangles));
    assert_eq!(st["components"], v["components"]);
    assert_eq!(st["cell"], v["cell"]);
    assert!(uint(st, "cells_visited") > 0 && uint(st, "corner_evaluations") > 0, "{st}");

    // Encoding: `ascii` for ASCII PLY, null for the other formats.
    let ascii = json(&["mesh", &scene, "-o", path_str(&dir.path().join("a.ply")), "--ascii"]);
    assert_eq!(ascii["encoding"], "ascii");
    assert_eq!(ascii["colors"], false);
    let glb = json(&["mesh", &scene, "-o", path_str(&dir.path().join("g.glb"))]);
    assert_eq!((glb["format"].as_str(), glb["encoding"].is_null()), (Some("glb"), true));
}

#[test]
fn render_json_matches_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.png");
    let v = json(&["render", "-o", path_str(&out), "--size", "64x48", "--samples", "4", "--aov", "--png16"]);
    assert!(
        has_keys(&v, &["command", "scene", "time", "output", "aov", "png16", "alpha", "total_s", "stats"]),
        "{v}"
    );
    assert_eq!(v["command"], "render");
    assert_eq!(v["scene"], "<default scene>");
    assert_eq!(v["output"], path_str(&out));
    let exr = dir.path().join("r.exr");
    assert_eq!(v["aov"], path_str(&exr));
    assert!(exr.is_file());
    assert_eq!((v["png16"].as_bool(), v["alpha"].as_bool()), (Some(true), Some(false)));
    let st = &v["stats"];
    assert!(
        has_keys(
            st,
            &[
                "renderer",
                "width",
                "height",
                "samples",
                "mesh",
                "trace",
                "visible_triangles",
                "mesh_s",
                "raster_s",
                "shade_s",
                "trace_s"
            ]
        ),
        "{st}"
    );
    assert_eq!(st["renderer"], "raster");
    assert_eq!((uint(st, "width") as u32, uint(st, "height") as u32), png_size(&out));
    assert_eq!(uint(st, "samples"), 4);
    assert!(uint(&st["mesh"], "triangles") > 0, "{st}");
    let visible = uint(st, "visible_triangles");
    assert!(visible > 0 && visible <= uint(&st["mesh"], "triangles"), "{st}");
    assert!(st["trace"].is_null());
    let stages = seconds(st, "mesh_s") + seconds(st, "raster_s") + seconds(st, "shade_s");
    assert!(seconds(&v, "total_s") >= stages, "{v}");

    // The ray tracer: its counts, no mesh; no AOVs asked, so `aov` is null.
    let rt =
        json(&["render", "-o", path_str(&out), "--size", "32x24", "--renderer", "raytrace", "--shadows"]);
    let st = &rt["stats"];
    assert!(rt["aov"].is_null());
    assert_eq!((st["renderer"].as_str(), st["mesh"].is_null()), (Some("raytrace"), true));
    assert!(st["visible_triangles"].is_null());
    assert!(uint(&st["trace"], "primary_rays") >= 32 * 24, "{st}");
    assert!(uint(&st["trace"], "shadow_rays") > 0, "{st}");
    assert!(seconds(&rt, "total_s") >= seconds(st, "trace_s"));
}

#[test]
fn animate_json_matches_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let gif_path = dir.path().join("a.gif");
    let args =
        ["animate", "-o", path_str(&gif_path), "--size", "40x30", "--samples", "1", "--frames", "2..6"];
    let v = json(&args);
    assert!(
        has_keys(
            &v,
            &[
                "command", "scene", "output", "kind", "fps", "frames", "resume", "shard", "width", "height",
                "padded", "samples", "renderer", "render_s", "total_s"
            ]
        ),
        "{v}"
    );
    assert_eq!(v["command"], "animate");
    assert_eq!(v["scene"], "<default animation>");
    assert_eq!((v["output"].as_str(), v["kind"].as_str()), (Some(path_str(&gif_path)), Some("gif")));
    let f = &v["frames"];
    assert!(has_keys(f, &["first", "last", "total", "rendered", "skipped"]), "{f}");
    assert_eq!((uint(f, "first"), uint(f, "last"), uint(f, "rendered"), uint(f, "skipped")), (2, 6, 5, 0));
    let timing = softex::Animation::default_animation().timing();
    assert_eq!(uint(f, "total"), timing.frame_count(timing.fps));
    assert_eq!(v["fps"].as_f64(), Some(timing.fps));
    assert_eq!((uint(&v, "width"), uint(&v, "height"), uint(&v, "samples")), (40, 30, 1));
    assert_eq!((v["renderer"].as_str(), v["padded"].is_null()), (Some("raster"), true));
    assert_eq!((v["resume"].as_bool(), v["shard"].is_null()), (Some(false), true));
    assert!(seconds(&v, "total_s") >= seconds(&v, "render_s"));
    // The GIF has those frames at that size.
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(std::fs::File::open(&gif_path).unwrap()).unwrap();
    assert_eq!((u64::from(d.width()), u64::from(d.height())), (40, 30));
    let mut frames = 0;
    while d.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    assert_eq!(frames, 5);

    // A directory: one file per frame rendered.
    let frames_dir = dir.path().join("frames");
    let v = json(&[
        "animate",
        "-o",
        path_str(&frames_dir),
        "--size",
        "16x12",
        "--samples",
        "1",
        "--frames",
        "0..3",
    ]);
    assert_eq!(v["kind"], "frames");
    assert_eq!(common::entries(&frames_dir).len() as u64, uint(&v["frames"], "rendered"));

    // A video with odd sides says how it was padded.
    if have_ffmpeg("animate_json_matches_the_files") {
        let mp4 = dir.path().join("odd.mp4");
        let v =
            json(&["animate", "-o", path_str(&mp4), "--size", "15x11", "--samples", "1", "--frames", "0..2"]);
        assert_eq!(v["kind"], "mp4");
        assert_eq!(v["padded"], serde_json::json!({"width": 16, "height": 12}));
        assert_eq!(ffprobe(&mp4), (3, 16, 12, "yuv420p".to_string()));
    }
}

/// The human summary lines, word for word, from the figures `--summary json` reports for the
/// same run (renders and meshes are deterministic; only the seconds differ).
#[test]
fn human_lines_state_the_same_figures() {
    let dir = tempfile::tempdir().unwrap();
    let human = |args: &[&str]| -> String {
        let o = softex(args);
        assert!(o.status.success() && o.stdout.is_empty(), "{}", stderr(&o));
        let err = stderr(&o);
        assert_eq!(err.lines().count(), 1, "{err}");
        err.trim_end().to_string()
    };
    // The seconds: `N.NN`.
    let strip_secs = |line: &str, before: &str| -> String {
        let at = line.rfind(before).unwrap_or_else(|| panic!("no `{before}` in {line}")) + before.len();
        let (secs, rest) = line[at..].split_once(' ').unwrap_or((&line[at..], ""));
        assert!(secs.parse::<f64>().is_ok() && secs.split('.').nth(1).map(str::len) == Some(2), "{line}");
        format!("{}S {rest}", &line[..at]).trim_end().to_string()
    };

    let mesh = dir.path().join("m.obj");
    let args = ["mesh", "-o", path_str(&mesh)];
    let v = json(&args);
    let c = uint(&v, "components");
    let want = format!(
        "{}: OBJ, {} vertices, {} triangles, {c} component{}, S s",
        path_str(&mesh),
        uint(&v, "vertices"),
        uint(&v, "triangles"),
        if c == 1 { "" } else { "s" }
    );
    assert_eq!(strip_secs(&human(&args), ", "), want);

    let png = dir.path().join("r.png");
    let args = ["render", "-o", path_str(&png), "--size", "64x48", "--samples", "4"];
    let v = json(&args);
    let st = &v["stats"];
    let line = human(&args);
    let want = format!(
        "{}: 64×48, 4 samples/pixel, {} triangles (cell {:.6}), mesh ",
        path_str(&png),
        uint(&st["mesh"], "triangles"),
        st["mesh"]["cell"].as_f64().unwrap()
    );
    assert!(line.starts_with(&want), "{line}\nwant: {want}");
    assert!(
        line.contains(" s, raster ") && line.contains(" s, shade ") && line.contains(" s, total "),
        "{line}"
    );

    let gif_path = dir.path().join("a.gif");
    let args =
        ["animate", "-o", path_str(&gif_path), "--size", "40x30", "--samples", "1", "--frames", "1..2"];
    let v = json(&args);
    let want = format!(
        "{}: GIF, 2 frames rendered, frames 1..2 of 0..{}, 40×30, {} fps, 1 samples/pixel, S s",
        path_str(&gif_path),
        uint(&v["frames"], "total") - 1,
        v["fps"].as_f64().unwrap()
    );
    // The line after the GIF frame-delay warning (24 fps is not a whole number of hundredths).
    let o = softex(&args);
    let err = stderr(&o);
    let line = err.lines().last().unwrap();
    assert!(err.lines().next().unwrap().contains("warning: GIF frame delays"), "{err}");
    assert_eq!(strip_secs(line, "samples/pixel, "), want);
}

#[test]
fn the_summary_format_is_human_or_json() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.ply");
    let o = softex(&["mesh", "-o", path_str(&out), "--summary", "human"]);
    assert!(
        o.status.success() && o.stdout.is_empty() && stderr(&o).contains(" vertices, "),
        "{}",
        stderr(&o)
    );
    for cmd in ["mesh", "render", "animate"] {
        let o = softex(&[cmd, "-o", path_str(&out), "--summary", "xml"]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains("possible values: human, json"), "{}", stderr(&o));
    }
}
