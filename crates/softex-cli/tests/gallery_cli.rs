//! `softex gallery` end to end (`--quick`): the page names every figure and references only
//! files that exist, every strip is a PNG of the expected size, videos are MP4 with ffmpeg and
//! GIF without; `--only` and its errors. Also the repository's documentation: every example
//! scene passes `softex check`, and every `examples/...` scene the docs name exists.
//!
//! The MP4 assertions need ffmpeg and ffprobe (scripts/setup-test-tools.sh installs them):
//! where they are missing, the test fails and says how to install them, unless opted out with
//! `SOFTEX_SKIP_VIDEO_TESTS=1` (never under CI). The GIF fallback is tested with ffmpeg
//! hidden from `PATH`.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{
    entries, ffprobe, have_ffmpeg, path_str, png_decoded_size as png_size, repo, softex, stderr, SOFTEX,
};

/// Every entry: id, heading, scene files, number of panels in its strip, animated.
const ENTRIES: &[(&str, &str, &[&str], u32, bool)] = &[
    ("fig1", "Figure 1 — a texture fixed in world space", &["fig1-world-texture.toml"], 3, true),
    ("fig2", "Figure 2 — a texture tied to the centre of gravity", &["fig2-centroid-split.toml"], 4, true),
    (
        "fig3",
        "Figure 3 — two keys with identical texture spaces merging",
        &["fig3-merging-slices.toml"],
        4,
        true,
    ),
    ("fig4", "Figure 4 — the lower key's H = y − R", &["fig4-offset.toml"], 4, true),
    ("fig5", "Figure 5 — droplets with several textures", &["fig5-textures.toml"], 3, true),
    ("fig6", "Figure 6 — a bump map", &["fig6-bumps.toml"], 1, false),
    ("fig7", "Figure 7 — bumps and colour together", &["fig7-bumps-and-colour.toml"], 1, false),
    ("fig8", "Figure 8 — a sphere in-betweened into a torus", &["fig8-sphere-to-torus.toml"], 4, true),
    (
        "fig9",
        "Figure 9 — turning with and without its texture space",
        &["fig9-rotating-ellipsoid.toml"],
        3,
        true,
    ),
    ("concrete", "Concrete being poured", &["concrete-pour.toml"], 4, true),
    (
        "blend",
        "Blending coordinates vs blending colours",
        &["blend-coordinates.toml", "blend-colours.toml"],
        2,
        false,
    ),
    ("ellipsoids", "Ellipsoidal keys", &["ellipsoids.toml"], 1, false),
    ("particles", "A marble that flows with the fluid", &["particles/swirl.toml"], 3, true),
];

/// `--quick` stage size.
const QUICK_STAGE: (u32, u32) = (160, 120);

/// `--quick` video frame rate.
const QUICK_FPS: f64 = 6.0;

/// Run `cmd`, which must succeed; its standard error.
fn ok(cmd: &mut Command) -> String {
    let o = cmd.output().expect("run softex");
    let err = stderr(&o);
    assert!(o.status.success(), "{cmd:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// Frames, width and height of a GIF.
fn gif_info(path: &Path) -> (u64, u32, u32) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (u32::from(d.width()), u32::from(d.height()));
    let mut frames = 0;
    while d.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    (frames, w, h)
}

/// A scene file's `duration = ...` line (seconds).
fn duration(file: &str) -> f64 {
    let text = std::fs::read_to_string(repo().join("examples").join(file)).unwrap();
    let line = text.lines().find(|l| l.trim_start().starts_with("duration")).expect("a duration");
    line.split('=').nth(1).unwrap().split('#').next().unwrap().trim().parse().unwrap()
}

/// Every `src="..."` and `href="..."` value of the page.
fn references(html: &str) -> Vec<String> {
    let mut refs = Vec::new();
    for attr in ["src=\"", "href=\""] {
        let mut rest = html;
        while let Some(i) = rest.find(attr) {
            rest = &rest[i + attr.len()..];
            let end = rest.find('"').expect("closing quote");
            refs.push(rest[..end].to_string());
            rest = &rest[end..];
        }
    }
    refs
}

/// The page is self-contained and every file it shows is in `dir`.
fn check_references(dir: &Path, html: &str) {
    assert!(!html.contains("http://") && !html.contains("https://"), "external resources");
    assert!(!html.contains("<link") && !html.contains("<script"), "not self-contained");
    for r in references(html) {
        if r.starts_with('#') {
            continue;
        }
        assert!(!r.contains('/') && !r.contains(".."), "{r}: not a file of the gallery");
        assert!(dir.join(&r).is_file(), "the page references {r}, which is not in {}", dir.display());
    }
}

#[test]
fn quick_gallery_renders_every_entry() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("gallery");
    let err = ok(Command::new(SOFTEX).args(["gallery", "--quick", "-o", path_str(&out)]));
    let summary = err.lines().last().unwrap();
    assert!(summary.contains("index.html: 13 entries, 37 stage images, "), "{summary}");
    assert!(summary.contains("stages 160×120, 4 samples/pixel"), "{summary}");

    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<title>softex gallery</title>"));
    assert_eq!(html.matches("<figure").count(), ENTRIES.len());
    for n in 1..=9 {
        assert!(html.contains(&format!("Figure {n}")), "Figure {n}");
    }
    check_references(&out, &html);
    // Captions are escaped: <f,h,c> and quotes in code.
    assert!(html.contains("&lt;f,h,c&gt;") && !html.contains("<f,h,c>"));
    assert!(html.contains("<code>texture_space = &quot;world&quot;</code>"));

    let mp4 = have_ffmpeg("quick_gallery_renders_every_entry");
    let mut expected = vec!["index.html".to_string()];
    let mut last = 0;
    for &(id, heading, files, panels, animated) in ENTRIES {
        // In page order.
        let at = html
            .find(&format!("<h2>{}</h2>", heading))
            .unwrap_or_else(|| panic!("{id}: no heading `{heading}`"));
        assert!(at > last, "{id} out of order");
        last = at;
        for f in files {
            assert!(html.contains(&format!("<code>examples/{f}</code>")), "{id}: scene {f}");
        }
        let command = if animated {
            format!("softex animate examples/{}", files[0])
        } else {
            format!("softex render examples/{}", files[0])
        };
        assert!(html.contains(&command), "{id}: `{command}`");

        let strip = out.join(format!("{id}.png"));
        assert_eq!(png_size(&strip), (QUICK_STAGE.0 * panels, QUICK_STAGE.1), "{id}.png");
        expected.push(format!("{id}.png"));
        if animated {
            let frames = (duration(files[0]) * QUICK_FPS).round() as u64;
            let video = out.join(format!("{id}.mp4"));
            let gif = out.join(format!("{id}.gif"));
            if video.is_file() {
                assert!(html.contains(&format!(
                    "<video controls loop muted playsinline width=\"160\" height=\"120\" src=\"{id}.mp4\">"
                )));
                if mp4 {
                    let (n, w, h, _) = ffprobe(&video);
                    assert_eq!((n, w, h), (frames, 160, 120), "{id}.mp4");
                }
                expected.push(format!("{id}.mp4"));
            } else {
                assert!(!mp4, "{id}: ffmpeg is here, but no MP4");
                assert_eq!(gif_info(&gif), (frames, 160, 120), "{id}.gif");
                expected.push(format!("{id}.gif"));
            }
        }
    }
    expected.sort();
    assert_eq!(entries(&out), expected, "exactly the gallery's files, no temporary ones");
}

#[test]
fn without_ffmpeg_animations_are_gifs() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty-path");
    std::fs::create_dir(&empty).unwrap();
    let out = dir.path().join("g");
    let err = ok(Command::new(SOFTEX)
        .args(["gallery", "--quick", "--only", "fig1,fig6", "-o", path_str(&out)])
        .env("PATH", &empty));
    let summary = err.lines().last().unwrap();
    assert!(summary.contains("1 GIF (ffmpeg with libx264 not found"), "{summary}");
    assert_eq!(entries(&out), ["fig1.gif", "fig1.png", "fig6.png", "index.html"]);
    assert_eq!(gif_info(&out.join("fig1.gif")), (12, 160, 120));
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("<img src=\"fig1.gif\""), "{html}");
    assert!(html.contains("ffmpeg was not found"));
    assert!(html.contains("softex animate examples/fig1-world-texture.toml -o fig1.gif"));
    assert!(!html.contains("<video"));
    check_references(&out, &html);
}

#[test]
fn only_renders_the_chosen_entries() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g");
    let err = ok(Command::new(SOFTEX).args([
        "gallery",
        "--quick",
        "--no-video",
        "--only",
        "blend,fig3",
        "-o",
        path_str(&out),
    ]));
    let summary = err.lines().last().unwrap();
    assert!(summary.contains("2 entries, 6 stage images, no videos (--no-video)"), "{summary}");
    assert_eq!(entries(&out), ["blend.png", "fig3.png", "index.html"]);
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(html.matches("<figure").count(), 2);
    // Gallery order, whatever the order asked.
    assert!(html.find("Figure 3").unwrap() < html.find("Blending coordinates").unwrap());
    assert!(!html.contains("Figure 1"));
    assert!(html.contains(
        "softex render examples/blend-colours.toml -o blend-colours.png --size 160x120 --samples 4"
    ));
    check_references(&out, &html);
    assert_eq!(png_size(&out.join("blend.png")), (320, 120));
    assert_eq!(png_size(&out.join("fig3.png")), (640, 120));
}

#[test]
fn size_sets_the_stage_size() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g");
    ok(Command::new(SOFTEX).args([
        "gallery",
        "--quick",
        "--no-video",
        "--only",
        "fig9",
        "--size",
        "90x50",
        "-o",
        path_str(&out),
    ]));
    assert_eq!(png_size(&out.join("fig9.png")), (270, 50));
}

#[test]
fn unknown_ids_and_bad_outputs_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g");
    let o = softex(&["gallery", "--quick", "--only", "fig3,fig10", "-o", path_str(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("unknown gallery entry `fig10`"), "{err}");
    assert!(
        err.contains(
            "fig1, fig2, fig3, fig4, fig5, fig6, fig7, fig8, fig9, concrete, blend, ellipsoids, particles"
        ),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");

    let file = dir.path().join("file");
    std::fs::write(&file, "").unwrap();
    let o = softex(&["gallery", "--quick", "-o", path_str(&file)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("exists and is not a directory"), "{err}");
}

/// The `.toml` and `.json` files of a directory.
fn scenes_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml" || e == "json"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_example_passes_check() {
    let examples = repo().join("examples");
    let tutorial = examples.join("tutorial");
    let (top, steps) = (scenes_in(&examples), scenes_in(&tutorial));
    assert!(top.len() >= 12, "{top:?}");
    assert_eq!(steps.len(), 6, "{steps:?}");
    for scene in top.iter().chain(&steps) {
        let o = softex(&["check", path_str(scene)]);
        assert!(o.status.success(), "{}: {}", scene.display(), stderr(&o));
    }
}

/// Every `examples/...(.toml|.json)` in `text`: the longest run of `[A-Za-z0-9_./-]` after
/// `examples/`, cut back to its last `.toml` or `.json`.
fn example_paths(text: &str) -> Vec<String> {
    let mut found = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("examples/") {
        let tail = &rest[i..];
        let run = tail
            .find(|c: char| !(c.is_ascii_alphanumeric() || "_./-".contains(c)))
            .map_or(tail, |end| &tail[..end]);
        let cut = [".toml", ".json"].iter().filter_map(|ext| run.rfind(ext).map(|k| k + ext.len())).max();
        if let Some(k) = cut {
            found.push(run[..k].to_string());
        }
        rest = &tail["examples/".len()..];
    }
    found
}

#[test]
fn every_scene_the_docs_name_exists() {
    let mut docs = vec![repo().join("README.md")];
    let mut md: Vec<PathBuf> = std::fs::read_dir(repo().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    md.sort();
    docs.extend(md);
    let mut checked = 0;
    for doc in &docs {
        let text = std::fs::read_to_string(doc).unwrap();
        for path in example_paths(&text) {
            assert!(repo().join(&path).is_file(), "{} names {path}, which does not exist", doc.display());
            checked += 1;
        }
    }
    assert!(checked > 0, "no example paths found in {docs:?}");
}

#[test]
fn example_paths_are_found() {
    let text = "see examples/fig1.toml. and [x](../examples/tutorial/01-one.toml), examples/k.json; \
                examples/ alone, examples/fig1 … fig9, examples/tutorial/0N-*.toml";
    assert_eq!(
        example_paths(text),
        ["examples/fig1.toml", "examples/tutorial/01-one.toml", "examples/k.json"]
    );
}
