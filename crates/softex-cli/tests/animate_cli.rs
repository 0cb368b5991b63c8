//! `softex animate` end to end: every output kind read back by an independent decoder (the
//! `gif` and `png` crates, ffprobe), frame selection, `--resume` and `--shard` on directories,
//! and every bad input as a precise error with a non-zero exit that leaves nothing behind.
//!
//! The video tests need ffmpeg and ffprobe (scripts/setup-test-tools.sh installs them): where
//! they are missing, those tests fail and say how to install them, unless opted out with
//! `SOFTEX_SKIP_VIDEO_TESTS=1` (never under CI): then they print a note and skip the video
//! checks.

mod common;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use common::{
    assert_fails, entries, ffprobe, ffprobe_colour, have_ffmpeg, path_str, png_size, softex, stderr,
    summary_json, SOFTEX,
};

/// 48 frames: 2 s at 24 fps (the interrupt tests).
const LONG: &str = "duration = 2.0\nfps = 24\n\n[[key]]\nposition = [0.0, 0.7, 0.0]\nradius = 1.5\n\n\
    [[key]]\nposition = [0.0, -0.7, 0.0]\nradius = 1.5\n";

/// Five frames: 0.25 s at 20 fps, frame k at k/20 s.
const FIVE_FRAMES: &str = "magic = 0.5\nduration = 0.25\nfps = 20\n\n\
    [[key]]\nposition = [0.0, 0.8, 0.0]\nradius = 1.5\n\n\
    [[key]]\nposition = [0.0, -0.8, 0.0]\nradius = 1.5\nfhc = [\"x\", \"y - R\", \"z\"]\n";

/// A temporary directory holding the five-frame scene, and the scene's path.
fn setup() -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("five.toml");
    std::fs::write(&scene, FIVE_FRAMES).unwrap();
    let s = scene.display().to_string();
    (dir, s)
}

/// `softex animate SCENE ARGS... --size 64x48 --samples 4`, which must succeed; its stderr.
fn animate_ok(scene: &str, args: &[&str]) -> String {
    let mut all = vec!["animate", scene, "--size", "64x48", "--samples", "4"];
    all.extend_from_slice(args);
    let o = softex(&all);
    let err = stderr(&o);
    assert!(o.status.success(), "{all:?}: {err}");
    err
}

/// The same with `--summary json`: the summary.
fn animate_json(scene: &str, args: &[&str]) -> serde_json::Value {
    let mut all = vec!["animate", scene, "--size", "64x48", "--samples", "4", "--summary", "json"];
    all.extend_from_slice(args);
    summary_json(&softex(&all))
}

/// The frame indices present in a directory of `frame_NNNNN.png`, and no other files.
fn frame_indices(dir: &Path) -> BTreeSet<u64> {
    entries(dir)
        .iter()
        .map(|n| {
            let k = n.strip_prefix("frame_").and_then(|n| n.strip_suffix(".png"));
            k.unwrap_or_else(|| panic!("unexpected file {n}")).parse().unwrap()
        })
        .collect()
}

#[test]
fn gif_has_every_frame_and_loops() {
    let (dir, scene) = setup();
    let out = dir.path().join("five.gif");
    let err = animate_ok(&scene, &["-o", path_str(&out)]);
    let line = err.lines().last().unwrap();
    assert!(line.contains("GIF, 5 frames rendered, 64×48, 20 fps, 4 samples/pixel"), "{line}");
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(std::fs::File::open(&out).unwrap()).unwrap();
    assert_eq!((d.width(), d.height()), (64, 48));
    let mut frames = 0;
    while let Some(f) = d.read_next_frame().unwrap() {
        assert_eq!((f.width, f.height, f.delay), (64, 48, 5), "1/20 s = 5 hundredths");
        frames += 1;
    }
    assert_eq!(frames, 5);
    assert_eq!(d.repeat(), gif::Repeat::Infinite);
    assert_eq!(entries(dir.path()), ["five.gif", "five.toml"], "no temporary file left");
    assert!(!err.contains("warning"), "20 fps is 5 hundredths exactly: {err}");
}

#[test]
fn gif_rounds_a_rate_that_hundredths_cannot_give_and_warns() {
    let (dir, scene) = setup();
    // (asked fps, delay in hundredths, the rate it plays at as the warning prints it)
    for (fps, delay, shown) in [("24", 4, "25.0000"), ("30", 3, "33.3333"), ("60", 2, "50.0000")] {
        let out = dir.path().join(format!("r{fps}.gif"));
        let err = animate_ok(&scene, &["-o", path_str(&out), "--fps", fps, "--frames", "0..1"]);
        let want = format!(
            "warning: GIF frame delays are whole hundredths of a second: {fps} fps plays at {shown} fps"
        );
        assert!(err.contains(&want), "{fps} fps: {err}");
        let mut d = gif::DecodeOptions::new().read_info(std::fs::File::open(&out).unwrap()).unwrap();
        while let Some(f) = d.read_next_frame().unwrap() {
            assert_eq!(f.delay, delay, "{fps} fps: round(100 / fps) hundredths");
        }
    }
    // Within 1% of a whole number of hundredths: no warning (25.2 fps, 4 hundredths = 25 fps).
    let out = dir.path().join("close.gif");
    let err = animate_ok(&scene, &["-o", path_str(&out), "--fps", "25.2", "--frames", "0..1"]);
    assert!(!err.contains("warning"), "{err}");
}

#[test]
fn apng_has_every_frame_with_its_delay() {
    let (dir, scene) = setup();
    let out = dir.path().join("five.png");
    let err = animate_ok(&scene, &["-o", path_str(&out)]);
    assert!(err.contains("animated PNG, 5 frames rendered"), "{err}");
    let mut r =
        png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&out).unwrap())).read_info().unwrap();
    let info = r.info();
    assert_eq!((info.width, info.height), (64, 48));
    let actl = info.animation_control.expect("animated");
    assert_eq!((actl.num_frames, actl.num_plays), (5, 0), "5 frames, looping");
    let fctl = info.frame_control.expect("the first image is a frame");
    assert_eq!((fctl.delay_num, fctl.delay_den), (1, 20));
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    for _ in 0..5 {
        r.next_frame(&mut buf).unwrap();
    }
    assert!(r.next_frame(&mut buf).is_err(), "exactly 5 frames");
}

#[test]
fn directory_gets_one_png_per_frame() {
    let (dir, scene) = setup();
    let out = dir.path().join("frames");
    let err = animate_ok(&scene, &["-o", path_str(&out)]);
    assert!(err.contains("PNG frames, 5 frames rendered"), "{err}");
    assert_eq!(
        entries(&out),
        ["frame_00000.png", "frame_00001.png", "frame_00002.png", "frame_00003.png", "frame_00004.png"]
    );
    for n in entries(&out) {
        assert_eq!(png_size(&out.join(n)), (64, 48));
    }
    // A trailing slash makes a directory of a name with a dot; an existing directory is one.
    let dotted = format!("{}/", dir.path().join("v1.0").display());
    animate_ok(&scene, &["-o", &dotted, "--frames", "0"]);
    assert_eq!(frame_indices(&dir.path().join("v1.0")), BTreeSet::from([0]));
}

#[test]
fn fps_changes_the_frame_count() {
    let (dir, scene) = setup();
    let out = dir.path().join("ten");
    let v = animate_json(&scene, &["-o", path_str(&out), "--fps", "40"]);
    assert_eq!((v["frames"]["rendered"].as_u64(), v["fps"].as_f64()), (Some(10), Some(40.0)), "{v}");
    assert_eq!(frame_indices(&out), (0..10).collect());
}

#[test]
fn frames_selects_an_inclusive_range() {
    let (dir, scene) = setup();
    let out = dir.path().join("some");
    let err = animate_ok(&scene, &["-o", path_str(&out), "--frames", "1..3"]);
    assert!(err.contains("3 frames rendered, frames 1..3 of 0..4,"), "{err}");
    assert_eq!(frame_indices(&out), BTreeSet::from([1, 2, 3]));
    animate_ok(&scene, &["-o", path_str(&out), "--frames", "4"]);
    assert_eq!(frame_indices(&out), BTreeSet::from([1, 2, 3, 4]));
}

#[cfg(unix)]
#[test]
fn resume_renders_only_the_missing_frames() {
    use std::os::unix::fs::MetadataExt;
    let (dir, scene) = setup();
    let out = dir.path().join("frames");
    animate_ok(&scene, &["-o", path_str(&out)]);
    for k in [1, 3] {
        std::fs::remove_file(out.join(format!("frame_0000{k}.png"))).unwrap();
    }
    // Inode (a rewrite renames a new file in), modification time and bytes of the kept frames.
    let kept = |k: u64| {
        let p = out.join(format!("frame_0000{k}.png"));
        let m = std::fs::metadata(&p).unwrap();
        (m.ino(), m.modified().unwrap(), std::fs::read(&p).unwrap())
    };
    let before: Vec<_> = [0, 2, 4].map(kept).into();
    std::thread::sleep(std::time::Duration::from_millis(20));
    let err = animate_ok(&scene, &["-o", path_str(&out), "--resume"]);
    assert!(err.contains("2 frames rendered, 3 skipped (already there)"), "{err}");
    assert_eq!(frame_indices(&out), (0..5).collect());
    let after: Vec<_> = [0, 2, 4].map(kept).into();
    assert!(before == after, "kept frames were rewritten");
    // The re-rendered frames are the ones a full render makes.
    assert_eq!(png_size(&out.join("frame_00003.png")), (64, 48));
    let v = animate_json(&scene, &["-o", path_str(&out), "--resume"]);
    assert_eq!(v["frames"]["rendered"], 0);
    assert_eq!(v["frames"]["skipped"], 5);
    assert_eq!(v["resume"], true);
}

#[test]
fn shards_cover_every_frame_exactly_once() {
    let (dir, scene) = setup();
    let (a, b, both) = (dir.path().join("a"), dir.path().join("b"), dir.path().join("both"));
    let err = animate_ok(&scene, &["-o", path_str(&a), "--shard", "1/2"]);
    assert!(err.contains("3 frames rendered, shard 1/2"), "{err}");
    let v = animate_json(&scene, &["-o", path_str(&a), "--shard", "1/2"]);
    assert_eq!(v["shard"], serde_json::json!({"index": 1, "count": 2}));
    assert_eq!(v["frames"]["rendered"], 3);
    animate_ok(&scene, &["-o", path_str(&b), "--shard", "2/2"]);
    let (fa, fb) = (frame_indices(&a), frame_indices(&b));
    assert_eq!(fa, BTreeSet::from([0, 2, 4]));
    assert_eq!(fb, BTreeSet::from([1, 3]));
    assert!(fa.is_disjoint(&fb));
    assert_eq!(fa.union(&fb).copied().collect::<BTreeSet<_>>(), (0..5).collect());
    // Into one directory, they make the whole animation; shards apply within --frames.
    animate_ok(&scene, &["-o", path_str(&both), "--shard", "1/2"]);
    animate_ok(&scene, &["-o", path_str(&both), "--shard", "2/2"]);
    assert_eq!(frame_indices(&both), (0..5).collect());
    let part = dir.path().join("part");
    animate_ok(&scene, &["-o", path_str(&part), "--shard", "2/2", "--frames", "2..4"]);
    assert_eq!(frame_indices(&part), BTreeSet::from([3]));
}

/// No silent skip: without ffmpeg a video test fails and says how to install it, unless
/// explicitly opted out with exactly `SOFTEX_SKIP_VIDEO_TESTS=1`, which CI may not do.
#[test]
fn video_tests_fail_without_ffmpeg_unless_opted_out() {
    use common::video_checks;
    use std::ffi::OsStr;
    let one = Some(OsStr::new("1"));
    assert_eq!(video_checks("t", true, None, true), Ok(true));
    assert_eq!(video_checks("t", true, one, false), Ok(true), "the tools there: the checks run");
    assert_eq!(video_checks("t", false, one, false), Ok(false));
    for (skip, ci, needle) in [
        (None, false, "bash scripts/setup-test-tools.sh"),
        (None, true, "bash scripts/setup-test-tools.sh"),
        (one, true, "CI is set"),
        (Some(OsStr::new("0")), false, "is not an opt-out"),
        (Some(OsStr::new("")), false, "is not an opt-out"),
    ] {
        let e = video_checks("t", false, skip, ci).unwrap_err();
        assert!(e.contains(needle) && e.contains("ffmpeg"), "{skip:?} {ci}: {e}");
    }
}

#[test]
fn mp4_has_every_frame_at_the_size() {
    if !have_ffmpeg("mp4_has_every_frame_at_the_size") {
        return;
    }
    let (dir, scene) = setup();
    let out = dir.path().join("five.mp4");
    let err = animate_ok(&scene, &["-o", path_str(&out)]);
    assert!(err.contains("H.264 MP4, 5 frames rendered, 64×48, 20 fps"), "{err}");
    assert_eq!(ffprobe(&out), (5, 64, 48, "yuv420p".to_string()));
    assert_eq!(ffprobe_colour(&out), ["bt709", "bt709", "bt709", "tv"], "primaries, transfer, matrix, range");
    assert_eq!(entries(dir.path()), ["five.mp4", "five.toml"], "no temporary file left");
    // Odd sides are padded to even ones (yuv420p), and the summary says so.
    let odd = dir.path().join("odd.mp4");
    let o = softex(&["animate", &scene, "-o", path_str(&odd), "--size", "63x47", "--samples", "1"]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("63×47 (padded to 64×48: yuv420p needs even sides)"), "{err}");
    assert_eq!(ffprobe(&odd), (5, 64, 48, "yuv420p".to_string()));
}

#[test]
fn webm_has_every_frame_at_the_size() {
    if !have_ffmpeg("webm_has_every_frame_at_the_size") {
        return;
    }
    let (dir, scene) = setup();
    let out = dir.path().join("five.webm");
    let err = animate_ok(&scene, &["-o", path_str(&out), "--frames", "1..4"]);
    assert!(err.contains("VP9 WebM, 4 frames rendered"), "{err}");
    assert_eq!(ffprobe(&out), (4, 64, 48, "yuv420p".to_string()));
    assert_eq!(ffprobe_colour(&out), ["bt709", "bt709", "bt709", "tv"], "primaries, transfer, matrix, range");
}

#[test]
fn the_default_animation_needs_no_scene_file() {
    let timing = softex::Animation::default_animation().timing();
    let total = timing.frame_count(timing.fps);
    let (last, past) = ((total - 1).to_string(), total.to_string());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let o =
        softex(&["animate", "-o", path_str(&out), "--frames", &last, "--size", "32x24", "--samples", "1"]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains(&format!("1 frame rendered, frames {last}..{last} of 0..{last},")), "{err}");
    assert_eq!(frame_indices(&out), BTreeSet::from([total - 1]));
    assert_fails(
        &["animate", "-o", path_str(&out), "--frames", &past],
        1,
        &[&format!(
            "<default animation>: error: --frames: frame {past} is outside the animation, which has {total} \
         frames, 0..{last} ({} s at {} fps)",
            timing.duration, timing.fps
        )],
    );
}

#[test]
fn bad_frame_ranges_state_the_valid_range() {
    let (dir, scene) = setup();
    let out = dir.path().join("x");
    let o = path_str(&out);
    assert_fails(&["animate", &scene, "-o", o, "--frames", "3..9"], 1, &[&format!(
        "{scene}: error: --frames: frames 3..9 are outside the animation, which has 5 frames, 0..4 (0.25 s at 20 fps)"
    )]);
    assert_fails(
        &["animate", &scene, "-o", o, "--frames", "3..1"],
        2,
        &["`3..1` is empty: in A..B, A must not exceed B"],
    );
    assert_fails(
        &["animate", &scene, "-o", o, "--frames", "one"],
        2,
        &["write A..B (frames A through B, numbered from 0) or N"],
    );
    // --fps changes the range.
    assert_fails(&["animate", &scene, "-o", o, "--frames", "5", "--fps", "20"], 1, &["0..4"]);
    assert_fails(&["animate", &scene, "-o", o, "--fps", "0"], 2, &["frame rate must be a finite number"]);
    // A still scene (no duration) has one frame.
    let still = dir.path().join("still.toml");
    std::fs::write(&still, "[[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n").unwrap();
    assert_fails(
        &["animate", path_str(&still), "-o", o, "--frames", "0..1"],
        1,
        &["which has 1 frame, 0 (a still: give the scene a `duration` to animate it)"],
    );
    assert!(!out.exists(), "nothing created");
}

#[test]
fn shard_and_resume_need_a_directory() {
    let (dir, scene) = setup();
    for name in ["x.mp4", "x.webm", "x.gif", "x.png"] {
        let out = dir.path().join(name);
        assert_fails(
            &["animate", &scene, "-o", path_str(&out), "--shard", "1/2"],
            1,
            &["--shard needs a directory output", "written by one process in one go"],
        );
        assert_fails(
            &["animate", &scene, "-o", path_str(&out), "--resume"],
            1,
            &["--resume needs a directory output"],
        );
    }
    for bad in ["0/2", "3/2", "2"] {
        assert_fails(&["animate", &scene, "-o", "x/", "--shard", bad], 2, &["write K/N with 1 ≤ K ≤ N"]);
    }
    assert_eq!(entries(dir.path()), ["five.toml"], "nothing created");
}

#[test]
fn unknown_extensions_list_the_accepted_ones() {
    let (dir, scene) = setup();
    let out = dir.path().join("movie.avi");
    assert_fails(&["animate", &scene, "-o", path_str(&out)], 1, &[
        "unknown output extension `.avi`",
        ".mp4 (H.264, needs ffmpeg), .webm (VP9, needs ffmpeg), .gif, .png or .apng (animated PNG), or a directory",
    ]);
    assert_eq!(entries(dir.path()), ["five.toml"]);
}

#[test]
fn video_without_ffmpeg_is_a_clear_error_before_rendering() {
    let (dir, scene) = setup();
    let empty = dir.path().join("empty-path");
    std::fs::create_dir(&empty).unwrap();
    for name in ["x.mp4", "x.WEBM"] {
        let out = dir.path().join(name);
        let o = Command::new(SOFTEX)
            .args(["animate", &scene, "-o", path_str(&out)])
            .env("PATH", &empty)
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("writing video needs the `ffmpeg` program, which is not on PATH"), "{err}");
        assert!(err.contains("write a .gif, an animated .png or a directory of PNG frames"), "{err}");
        assert!(!out.exists());
    }
    assert_eq!(entries(dir.path()), ["empty-path", "five.toml"], "nothing written");
}

#[test]
fn a_failing_frame_names_the_frame_and_leaves_no_output() {
    let (dir, scene) = setup();
    for name in ["capped.gif", "capped.png"] {
        let out = dir.path().join(name);
        assert_fails(
            &["animate", &scene, "-o", path_str(&out), "--size", "64x48", "--max-triangles", "10"],
            1,
            &["error: frame 0 (t = 0 s): ", "--max-triangles", "stopped at frame 0: nothing written"],
        );
        assert!(!out.exists());
    }
    assert_eq!(entries(dir.path()), ["five.toml"], "no temporary file left");
    let frames = dir.path().join("frames");
    assert_fails(
        &["animate", &scene, "-o", path_str(&frames), "--frames", "2..4", "--max-triangles", "10"],
        1,
        &["error: frame 2 (t = 0.1 s): ", "rerun with --resume"],
    );
    assert!(entries(&frames).iter().all(|n| !n.ends_with(".tmp")), "no half-written frame");
}

#[test]
fn render_options_are_checked_as_for_render() {
    let (dir, scene) = setup();
    let out = dir.path().join("x.gif");
    let o = path_str(&out);
    assert_fails(&["animate", &scene, "-o", o, "--shadows"], 1, &["--shadows needs the ray tracer"]);
    assert_fails(&["animate", &scene, "-o", o, "--samples", "9"], 1, &["not supported by the rasterizer"]);
    assert_fails(&["animate", &scene, "-o", o, "--size", "0x10"], 2, &["each side must be 1 to"]);
    assert_fails(&["animate", &scene, "-o", o, "--renderer", "raytrace", "--cell", "0.1"], 1, &["--cell"]);
    assert!(!out.exists());
    // The ray tracer renders animations too.
    let rt = dir.path().join("rt");
    let v = animate_json(
        &scene,
        &["-o", path_str(&rt), "--renderer", "raytrace", "--shadows", "--frames", "0..1"],
    );
    assert_eq!(
        (v["frames"]["rendered"].as_u64(), v["renderer"].as_str()),
        (Some(2), Some("raytrace")),
        "{v}"
    );
    assert_eq!(frame_indices(&rt), BTreeSet::from([0, 1]));
}

/// Run `softex ARGS`, and send SIGINT once `ready(dir)` holds (and `delay` has passed). Its
/// stderr when it was interrupted (exit 130); `None` when it finished first (successfully).
#[cfg(unix)]
fn interrupt_when(args: &[&str], dir: &Path, delay_ms: u64, ready: impl Fn(&Path) -> bool) -> Option<String> {
    use std::time::{Duration, Instant};
    let mut child = Command::new(SOFTEX).args(args).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let start = Instant::now();
    let mut sent = false;
    while start.elapsed() < Duration::from_secs(60) {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if ready(dir) {
            std::thread::sleep(Duration::from_millis(delay_ms));
            let ok = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
            assert!(ok.success());
            sent = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    if !sent {
        let _ = child.kill();
    }
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    if status.code() == Some(130) {
        assert!(sent);
        return Some(err);
    }
    assert!(status.success(), "{args:?}: {status:?}: {err}");
    None
}

/// Ctrl-C during a video: exit 130, and neither the video nor its temporary file remains, also
/// a moment later (ffmpeg is killed before the file is removed, so it cannot bring it back).
#[cfg(unix)]
#[test]
fn interrupt_leaves_no_video_behind() {
    if !have_ffmpeg("interrupt_leaves_no_video_behind") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("long.toml");
    std::fs::write(&scene, LONG).unwrap();
    let out = dir.path().join("long.mp4");
    let has_temp = |d: &Path| entries(d).iter().any(|n| n.ends_with(".tmp"));
    for size in ["320x240", "960x720", "1920x1440"] {
        let args = ["animate", path_str(&scene), "-o", path_str(&out), "--size", size, "--samples", "1"];
        // Let some frames reach ffmpeg first.
        if let Some(err) = interrupt_when(&args, dir.path(), 150, has_temp) {
            assert!(err.contains("interrupted: no output written"), "{err}");
            std::thread::sleep(std::time::Duration::from_millis(500));
            assert_eq!(entries(dir.path()), ["long.toml"], "left after an interrupt");
            return;
        }
        // Finished before the signal landed: then the video must be complete.
        assert_eq!(ffprobe(&out).0, 48);
        std::fs::remove_file(&out).unwrap();
    }
    panic!("no run was slow enough to interrupt");
}

/// Ctrl-C while frames are written into a directory: every frame file left is a complete PNG,
/// no temporary file remains, and --resume renders exactly the missing frames.
#[cfg(unix)]
#[test]
fn interrupted_frames_are_whole_and_resume_completes_them() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("long.toml");
    std::fs::write(&scene, LONG).unwrap();
    let out = dir.path().join("frames");
    let started = |d: &Path| d.join("frames").read_dir().is_ok_and(|mut e| e.next().is_some());
    for size in ["320x240", "960x720", "1920x1440"] {
        let args = ["animate", path_str(&scene), "-o", path_str(&out), "--size", size, "--samples", "1"];
        let Some(err) = interrupt_when(&args, dir.path(), 0, started) else {
            std::fs::remove_dir_all(&out).unwrap();
            continue;
        };
        assert!(err.contains("interrupted: the frames finished so far are in"), "{err}");
        let names = entries(&out);
        assert!(names.iter().all(|n| n.starts_with("frame_") && n.ends_with(".png")), "{names:?}");
        for n in &names {
            let r = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(out.join(n)).unwrap()));
            let mut r = r.read_info().unwrap();
            let mut buf = vec![0; r.output_buffer_size().unwrap()];
            r.next_frame(&mut buf).unwrap_or_else(|e| panic!("{n} is not a whole PNG: {e}"));
        }
        let done = frame_indices(&out).len();
        assert!(done < 48, "interrupted before the end");
        let mut resume = args.to_vec();
        resume.push("--resume");
        resume.extend(["--summary", "json"]);
        let v = summary_json(&softex(&resume));
        assert_eq!(v["frames"]["rendered"], 48 - done, "{v}");
        assert_eq!(v["frames"]["skipped"], done, "{v}");
        assert_eq!(frame_indices(&out), (0..48).collect());
        return;
    }
    panic!("no run was slow enough to interrupt");
}

/// An ffmpeg that fails: the error quotes the end of its standard error, and no file is left.
#[cfg(unix)]
#[test]
fn a_failing_ffmpeg_is_quoted_and_leaves_no_output() {
    use std::os::unix::fs::PermissionsExt;
    let (dir, scene) = setup();
    let bin = dir.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    let fake = bin.join("ffmpeg");
    // Lists the encoders softex asks for, then fails after reading a little of the frames.
    std::fs::write(
        &fake,
        "#!/bin/sh\ncase \"$*\" in *-encoders*) echo ' V..... libx264 H.264'; echo ' V..... libvpx-vp9 VP9'; \
         exit 0;; esac\nhead -c 100 >/dev/null\necho 'first line' >&2\necho 'Unknown encoder flavour' >&2\nexit 3\n",
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    let out = dir.path().join("x.mp4");
    let o = Command::new(SOFTEX)
        .args(["animate", &scene, "-o", path_str(&out), "--size", "64x48", "--samples", "1"])
        .env("PATH", path)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("error: ffmpeg failed (exit status: 3):\nfirst line\nUnknown encoder flavour"),
        "{err}"
    );
    assert_eq!(entries(dir.path()), ["bin", "five.toml"], "no output or temporary file left");
}

/// `softex check` says how long an animated scene lasts.
#[test]
fn check_reports_the_animation_timing() {
    let o = softex(&["check", &common::example("fig8-sphere-to-torus.toml")]);
    let s = common::stdout(&o);
    assert!(o.status.success() && s.contains("animated: 3 s at 24 fps (72 frames)"), "{s}");
}
