//! `softex mesh` end to end: the built binary, real files, exit codes and messages.
//!
//! The exports' content is checked in depth by the writers' unit tests and by the independent
//! readers of `tests/python`; here: the file appears (complete) exactly when the command
//! succeeds, and every bad input is a clear error with a non-zero exit, never a panic.

mod common;

use std::path::Path;
use std::process::Command;

use common::{entries, examples, fails, softex, stderr, summary_json, SOFTEX};

/// A failure: non-zero exit, no panic, the message contains `needle`, and `dir` is as before.
fn assert_fails(args: &[&str], needle: &str, dir: &Path, before: &[String]) {
    fails(args, &[needle]);
    assert_eq!(entries(dir), before, "{args:?} left files behind");
}

fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap())
}

/// `softex mesh ARGS --summary json`, which must succeed: its `(vertices, triangles)` and the
/// whole summary.
fn mesh_json(args: &[&str]) -> ((usize, usize), serde_json::Value) {
    let mut all = vec!["mesh"];
    all.extend_from_slice(args);
    all.extend(["--summary", "json"]);
    let v = summary_json(&softex(&all));
    let count = |k: &str| v[k].as_u64().unwrap_or_else(|| panic!("no `{k}` in {v}")) as usize;
    ((count("vertices"), count("triangles")), v)
}

#[test]
fn unknown_extension_is_an_error_naming_the_allowed_ones() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["out.stl", "out", "out.gltf"] {
        let out = dir.path().join(name);
        assert_fails(&["mesh", "-o", out.to_str().unwrap()], ".ply, .obj or .glb", dir.path(), &[]);
    }
}

#[test]
fn missing_output_directory_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("missing/sub/out.ply");
    assert_fails(&["mesh", "-o", out.to_str().unwrap()], "does not exist", dir.path(), &[]);
    // A directory as the output.
    assert_fails(&["mesh", "-o", dir.path().to_str().unwrap()], "mesh format", dir.path(), &[]);
    let as_dir = dir.path().join("d.ply");
    std::fs::create_dir(&as_dir).unwrap();
    assert_fails(&["mesh", "-o", as_dir.to_str().unwrap()], "is a directory", dir.path(), &["d.ply".into()]);
}

#[test]
fn ascii_is_for_ply_only() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["out.obj", "out.glb"] {
        let out = dir.path().join(name);
        assert_fails(
            &["mesh", "-o", out.to_str().unwrap(), "--ascii"],
            "--ascii applies to PLY only",
            dir.path(),
            &[],
        );
    }
}

#[test]
fn bad_option_values_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.ply");
    let out = out.to_str().unwrap();
    for cell in ["0", "-1", "nan", "inf", "-inf", "abc", ""] {
        assert_fails(&["mesh", "-o", out, "--cell", cell], "--cell", dir.path(), &[]);
    }
    for time in ["nan", "inf", "x"] {
        assert_fails(&["mesh", "-o", out, "--time", time], "--time", dir.path(), &[]);
    }
    for (opt, v) in [("--max-triangles", "0"), ("--max-cells", "-3"), ("--max-cells", "1.5")] {
        assert_fails(&["mesh", "-o", out, opt, v], opt, dir.path(), &[]);
    }
    // A bad scene: an error before anything is written.
    let scene = dir.path().join("bad.toml");
    std::fs::write(&scene, "magic = -1\n").unwrap();
    assert_fails(&["mesh", scene.to_str().unwrap(), "-o", out], "magic", dir.path(), &["bad.toml".into()]);
    assert_fails(
        &["mesh", "no-such-scene.toml", "-o", out],
        "no-such-scene.toml",
        dir.path(),
        &["bad.toml".into()],
    );
}

#[test]
fn default_scene_writes_a_valid_file_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    for (name, extra) in [("d.glb", None), ("d.PLY", None), ("d.obj", None), ("a.ply", Some("--ascii"))] {
        let out = dir.path().join(name);
        let mut args = vec!["mesh", "-o", out.to_str().unwrap()];
        args.extend(extra);
        let o = softex(&args);
        let err = stderr(&o);
        assert!(o.status.success(), "{args:?}: {err}");
        assert!(o.stdout.is_empty(), "the summary goes to stderr");
        assert_eq!(err.lines().count(), 1, "one summary line: {err}");
        assert!(err.contains(" component") && err.trim_end().ends_with(" s"), "{err}");
        // The same counts, as JSON (the mesh is the same at every run).
        let ((v, t), _) = mesh_json(&args[1..]);
        assert!(err.contains(&format!(", {v} vertices, {t} triangles, ")), "{err}");
        assert!(v > 100 && t > 100, "{err}");
        let bytes = std::fs::read(&out).unwrap();
        match name {
            "d.glb" => {
                assert_eq!(&bytes[0..4], b"glTF");
                assert_eq!(u32_at(&bytes, 4), 2);
                assert_eq!(u32_at(&bytes, 8) as usize, bytes.len());
                assert!(err.contains("GLB"), "{err}");
            }
            "d.PLY" | "a.ply" => {
                let text = String::from_utf8_lossy(&bytes);
                let enc = if extra.is_some() { "ascii" } else { "binary_little_endian" };
                assert!(text.starts_with(&format!("ply\nformat {enc} 1.0\n")), "{name}");
                assert!(text.contains(&format!("\nelement vertex {v}\n")));
                assert!(text.contains(&format!("\nelement face {t}\n")));
                if extra.is_none() {
                    let header = text.find("end_header\n").unwrap() + "end_header\n".len();
                    assert_eq!(bytes.len(), header + 36 * v + 13 * t, "binary body size");
                }
            }
            _ => {
                let text = String::from_utf8(bytes).unwrap();
                let count = |tag: &str| text.lines().filter(|l| l.starts_with(tag)).count();
                assert_eq!((count("v "), count("vn "), count("vt "), count("f ")), (v, v, v, t));
            }
        }
    }
    assert_eq!(entries(dir.path()), ["a.ply", "d.PLY", "d.glb", "d.obj"], "no temporary files left");
}

#[test]
fn example_scene_with_options() {
    let dir = tempfile::tempdir().unwrap();
    let scene = examples().join("droplets.toml");
    let out = dir.path().join("drop.obj");
    let run = |cell: &str| {
        let (counts, v) = mesh_json(&[
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--cell",
            cell,
            "--time",
            "-2.5",
        ]);
        assert_eq!(v["cell"].as_f64(), cell.parse().ok());
        assert_eq!(v["time"].as_f64(), Some(-2.5));
        counts
    };
    let coarse = run("0.2");
    let fine = run("0.05");
    assert!(fine.1 > coarse.1, "a smaller cell gives more triangles: {coarse:?} vs {fine:?}");
    assert_eq!(entries(dir.path()), ["drop.obj"]);
}

#[test]
fn a_failed_run_leaves_no_output_and_keeps_an_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("keep.glb");
    std::fs::write(&out, "previous content").unwrap();
    let o = softex(&["mesh", "-o", out.to_str().unwrap(), "--max-triangles", "1"]);
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous content");
    assert_eq!(entries(dir.path()), ["keep.glb"], "no temporary file left");
    // A new name: nothing at all.
    let fresh = dir.path().join("fresh.ply");
    let o = softex(&["mesh", "-o", fresh.to_str().unwrap(), "--max-cells", "1"]);
    assert!(!o.status.success(), "{}", stderr(&o));
    assert_eq!(entries(dir.path()), ["keep.glb"]);
}

#[test]
fn empty_mesh_is_a_valid_file_and_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("weak.toml");
    std::fs::write(
        &scene,
        "magic = 0.5\n\n[[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\nstrength = 0.4\n",
    )
    .unwrap();
    for name in ["e.ply", "e.obj", "e.glb"] {
        let out = dir.path().join(name);
        let o = softex(&["mesh", scene.to_str().unwrap(), "-o", out.to_str().unwrap(), "--summary", "json"]);
        let err = stderr(&o);
        // The warning goes to standard error whatever the summary's format.
        assert!(err.contains("warning: the mesh is empty"), "{err}");
        let v = summary_json(&o);
        assert_eq!(
            (v["vertices"].as_u64(), v["triangles"].as_u64(), v["empty"].as_bool()),
            (Some(0), Some(0), Some(true))
        );
        let bytes = std::fs::read(&out).unwrap();
        match name {
            "e.ply" => {
                let t = String::from_utf8_lossy(&bytes);
                assert!(t.contains("element vertex 0\n") && t.ends_with("end_header\n"), "{t}");
            }
            "e.obj" => assert!(String::from_utf8(bytes).unwrap().lines().all(|l| l.starts_with('#'))),
            _ => {
                assert_eq!(&bytes[0..4], b"glTF");
                assert_eq!(u32_at(&bytes, 8) as usize, bytes.len());
            }
        }
    }
}

/// Ctrl-C while the mesh is being made: exit status 130, and neither the output nor the
/// temporary file remains. Runs ever finer meshes until one is slow enough to interrupt.
#[cfg(unix)]
#[test]
fn interrupt_leaves_nothing_behind() {
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("big.glb");
    let scene = examples().join("droplets.toml");
    let mut interrupted = false;
    for cell in ["0.02", "0.01", "0.005", "0.0025", "0.00125"] {
        let mut child = Command::new(SOFTEX)
            .args(["mesh", scene.to_str().unwrap(), "-o", out.to_str().unwrap(), "--cell", cell])
            .args(["--max-cells", "100000000000", "--max-triangles", "100000000000"])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Wait for the temporary file, then interrupt.
        let start = Instant::now();
        let mut sent = false;
        while start.elapsed() < Duration::from_secs(20) {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            if entries(dir.path()).iter().any(|n| n.ends_with(".tmp")) {
                let ok = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
                assert!(ok.success());
                sent = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        if !sent {
            let _ = child.kill();
        }
        let status = child.wait().unwrap();
        let mut err = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
        assert!(!entries(dir.path()).iter().any(|n| n.ends_with(".tmp")), "temporary file left: {err}");
        if status.code() == Some(130) {
            assert!(sent);
            assert!(err.contains("interrupted"), "{err}");
            assert!(entries(dir.path()).is_empty(), "no output after an interrupt");
            interrupted = true;
            break;
        }
        // Finished before the signal could land: then the output must be complete.
        assert!(status.success(), "cell {cell}: {status:?}: {err}");
        let bytes = std::fs::read(&out).unwrap();
        assert_eq!(u32_at(&bytes, 8) as usize, bytes.len());
        std::fs::remove_file(&out).unwrap();
    }
    assert!(interrupted, "no run was slow enough to interrupt");
}
