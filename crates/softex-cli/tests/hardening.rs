//! Regression tests for the hostile-input findings (issue 18), one per finding, named after it.

mod common;

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use common::*;

/// Finding 2: an error about a huge one-line scene prints a window of the line, not the line.
#[test]
fn error_messages_do_not_echo_a_huge_line() {
    let dir = tempfile::tempdir().unwrap();
    let mut keys: Vec<String> = (0..60_000)
        .map(|i| format!("{{\"position\": [{}, 0, 0], \"radius\": 1.0}}", i as f64 * 0.1))
        .collect();
    keys.push("{\"position\": [0, 0, 0], \"radius\": -1}".into());
    let path = dir.path().join("big.json");
    std::fs::write(&path, format!("{{\"key\": [{}]}}", keys.join(", "))).unwrap();
    let o = softex(&["check", path_str(&path)]);
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(err.len() < 1000, "{} bytes of error", err.len());
    assert!(err.contains("key[60000].radius") && err.contains("\"radius\": -1}]}"), "{err}");
    // The caret still sits under the offending value.
    let lines: Vec<&str> = err.lines().collect();
    let (shown, carets) = (lines[2], lines[3]);
    let at = carets.find('^').unwrap();
    let under: String = shown.chars().skip(at).take(2).collect();
    assert_eq!(under, "-1", "{err}");
}

/// Finding 2: a long `fhc` expression is quoted by its head and tail.
#[test]
fn error_messages_clip_a_long_expression() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long.toml");
    let expr = "x+".repeat(100_000);
    std::fs::write(&path, format!("[[key]]\nposition = [0, 0, 0]\nradius = 1\nfhc = \"{expr}((\"\n"))
        .unwrap();
    let o = softex(&["check", path_str(&path)]);
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(err.len() < 1000, "{} bytes of error", err.len());
    assert!(err.contains("key[0].fhc") && err.contains('…'), "{err}");
}

/// Finding 2 (eval): a 20 MB input line gets a short error, found without reading it all.
#[test]
fn eval_refuses_a_runaway_line_with_a_short_error() {
    let o = softex_with_input(&["eval"], &"1 ".repeat(10_000_000));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.len() < 300 && err.contains("<stdin>:1") && err.contains("longer than 64 KiB"), "{err}");
    let o = softex_with_input(&["eval"], &format!("1 2 {}\n", "x".repeat(5000)));
    assert!(stderr(&o).len() < 300, "{}", stderr(&o));
}

/// Finding 3: `eval` answers a line while its input stays open.
#[test]
fn eval_answers_each_line_before_the_input_ends() {
    let mut child = Command::new(SOFTEX)
        .arg("eval")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let stdout = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            if tx.send(line.unwrap()).is_err() {
                break;
            }
        }
    });
    for point in ["0 0 0", "0.5 0 0"] {
        writeln!(input, "{point}").unwrap();
        input.flush().unwrap();
        let answer = rx.recv_timeout(Duration::from_secs(30)).expect("an answer while the input is open");
        assert!(answer.starts_with("{\"field\":"), "{answer}");
    }
    drop(input);
    assert!(child.wait().unwrap().success());
}

/// Finding 11: a scene "file" without a size (a device, a pipe) is read through the limit.
#[test]
fn check_dev_zero_stops_at_the_size_limit() {
    let o = softex(&["check", "/dev/zero"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("/dev/zero") && err.contains("limited to 67108864 bytes"), "{err}");
}

/// Finding 11: an output path equal to the scene's path is refused, and the scene survives.
#[test]
fn an_output_path_equal_to_the_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = "[[key]]\nposition = [0, 0, 0]\nradius = 1\n";
    // A scene file whose name has the output's extension (read as TOML), named the same way or
    // by another spelling of the same path.
    for (command, name) in [("render", "s.png"), ("mesh", "s.ply"), ("animate", "s.gif")] {
        let scene = dir.path().join(name);
        std::fs::write(&scene, text).unwrap();
        let other = format!("{}/./{name}", dir.path().display());
        for out in [path_str(&scene), other.as_str()] {
            let o = softex(&[command, path_str(&scene), "-o", out]);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{command} {out}: {err}");
            assert!(err.contains("is the scene file being read"), "{command} {out}: {err}");
            assert_eq!(std::fs::read_to_string(&scene).unwrap(), text, "{command} {out}");
        }
    }
}

/// Finding 6: a render that shows no surface says so (exit 0, a warning with the reason).
#[test]
fn render_warns_when_the_image_is_empty() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("empty.png");
    let o = softex(&["render", &example("droplets.toml"), "--cell", "2", "-o", path_str(&out)]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("warning: the image is empty: the mesh has no triangles at cell 2"), "{err}");
    let o = softex(&["render", &example("droplets.toml"), "--size", "64x48", "-o", path_str(&out)]);
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
}

/// Finding 12: `render`'s polygonizer errors name the command's options, once, and no
/// internal names.
#[test]
fn render_errors_name_options_not_internals() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    let o = softex(&["render", &example("droplets.toml"), "--cell", "0.0005", "-o", path_str(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("PolygonizeOptions"), "{err}");
    assert_eq!(err.matches("--max-cells").count(), 1, "{err}");
    assert!(err.contains("use a larger --cell"), "{err}");
    assert!(!out.exists());
}

/// Finding 12: a typo anywhere in a track's target is reported at `target`, with a suggestion.
#[test]
fn track_target_typos_are_reported_at_target_with_a_suggestion() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.toml");
    for (target, suggestion) in [("kye.upper.position", "`key`"), ("key.upper.positon", "`position`")] {
        std::fs::write(
            &path,
            format!(
                "duration = 1\n[[key]]\nname = \"upper\"\nposition = [0, 0, 0]\nradius = 1\n\n\
                 [[track]]\ntarget = \"{target}\"\nkeys = [[0, [0, 0, 0]], [1, [1, 0, 0]]]\n"
            ),
        )
        .unwrap();
        let o = softex(&["check", path_str(&path)]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(":8:10: error: in `track[0].target`"), "{target}: {err}");
        assert!(err.contains(&format!("did you mean {suggestion}?")), "{target}: {err}");
    }
}

/// Finding 11: the hidden temporary file a killed run left beside its output is removed by the
/// next run writing that output (a running process's temporary file stays).
#[test]
fn leftovers_of_a_killed_run_are_removed_by_the_next_one() {
    let dir = tempfile::tempdir().unwrap();
    let dead = dir.path().join(".out.png.4000000000.Ab12Cd.tmp");
    let alive = dir.path().join(format!(".out.png.{}.Xy34Zw.tmp", std::process::id()));
    let other = dir.path().join(".notes.txt.4000000000.Ab12Cd.tmp");
    for p in [&dead, &alive, &other] {
        std::fs::write(p, "partial").unwrap();
    }
    let out = dir.path().join("out.png");
    let o = softex(&["render", "--size", "32x24", "-o", path_str(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.exists() && !dead.exists(), "{:?}", entries(dir.path()));
    assert!(alive.exists() && other.exists(), "{:?}", entries(dir.path()));
}

/// A scene of one key whose surface colour is `color`, with the texture definitions `textures`.
fn textured_scene(textures: &str, color: &str) -> String {
    format!(
        "[camera]\nposition = [0.0, 0.0, 6.0]\nfov = 40\n{textures}\n[surface]\ncolor = \"{color}\"\n\n\
         [[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.5\n"
    )
}

/// Finding 1: textures that each `mix` the previous one with itself, 30 deep (2³⁰ evaluations
/// per pixel without sharing), render at once: shared sub-trees are evaluated once per point.
#[test]
fn shared_texture_subtrees_render_without_hanging() {
    let dir = tempfile::tempdir().unwrap();
    let mut t = String::from("[textures.t0]\ntype = \"stripes\"\naxis = \"h\"\nperiod = 0.3\n");
    for i in 1..=30 {
        t += &format!(
            "[textures.t{i}]\ntype = \"mix\"\na = \"t{}\"\nb = \"t{}\"\nby = \"t{}\"\n",
            i - 1,
            i - 1,
            i - 1
        );
    }
    let scene = dir.path().join("mix.toml");
    std::fs::write(&scene, textured_scene(&t, "t30")).unwrap();
    let out = dir.path().join("mix.png");
    let o = softex(&["render", path_str(&scene), "-o", path_str(&out), "--size", "64x48"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Where sharing cannot help, `check` refuses the tree and names it.
    let mut t = String::from("[textures.t0]\ntype = \"noise\"\n");
    for i in 1..=20 {
        t += &format!(
            "[textures.t{i}]\ntype = \"mix\"\na = \"t{p}\"\nb = {{ type = \"transform\", texture = \"t{p}\", rotation = [0, 0, 10] }}\n",
            p = i - 1
        );
    }
    std::fs::write(&scene, textured_scene(&t, "t20")).unwrap();
    let err =
        assert_fails(&["check", path_str(&scene)], 1, &["node evaluations per point, the limit is 10000"]);
    assert!(err.contains("mix.toml:") && err.contains("in `textures.t1"), "{err}");
}

/// Finding 8: a chain of 6000 named textures, unused, is refused with the depth limit and its
/// location by `check` and `render` (it overflowed the stack).
#[test]
fn deep_texture_chains_are_refused_not_overflowed() {
    let dir = tempfile::tempdir().unwrap();
    let mut t = String::from("[textures.c0]\ntype = \"noise\"\n");
    for i in 1..6000 {
        t += &format!("[textures.c{i}]\ntype = \"mix\"\na = \"c{}\"\nb = 0\n", i - 1);
    }
    t += "[textures.plain]\ntype = \"noise\"\n";
    let scene = dir.path().join("chain.toml");
    std::fs::write(&scene, textured_scene(&t, "plain")).unwrap();
    for cmd in ["check", "render"] {
        let out = dir.path().join("chain.png");
        let args: &[&str] = if cmd == "check" {
            &[cmd, path_str(&scene)]
        } else {
            &[cmd, path_str(&scene), "-o", path_str(&out)]
        };
        let err = assert_fails(args, 1, &["more than 256 levels deep", "chain.toml:"]);
        assert!(err.len() < 2000, "{err}");
    }
}

/// Finding 8: a reference cycle through 100 000 textures gives the cycle error (it overflowed
/// the stack), its chain abbreviated.
#[test]
fn long_reference_cycles_give_the_cycle_error() {
    let dir = tempfile::tempdir().unwrap();
    let n = 100_000;
    let t: String = (0..n)
        .map(|i| format!("[textures.y{i}]\ntype = \"transform\"\ntexture = \"y{}\"\n", (i + 1) % n))
        .collect();
    let scene = dir.path().join("cycle.toml");
    std::fs::write(&scene, textured_scene(&t, "y0")).unwrap();
    let err = assert_fails(
        &["check", path_str(&scene)],
        1,
        &["reference cycle: `y", "more) …", "a texture cannot contain itself"],
    );
    assert!(err.len() < 2000, "{err}");
}

/// Finding 8: nesting that a user controls elsewhere is bounded too, each with a located
/// error: parentheses in an `fhc` expression, inline textures in TOML and in JSON.
#[test]
fn deep_nesting_elsewhere_is_refused_with_a_located_error() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("parens.toml");
    let e = format!("{}x{}", "(".repeat(4999), ")".repeat(4999));
    std::fs::write(
        &scene,
        format!("[[key]]\nposition = [0, 0, 0]\nradius = 1\nfhc = [\"{e}\", \"y\", \"z\"]\n"),
    )
    .unwrap();
    assert_fails(
        &["check", path_str(&scene)],
        1,
        &["parens.toml:4:", "nested too deeply: at most 256 levels"],
    );
    let inline = format!(
        "{}{{ type = \"noise\" }}{}",
        "{ type = \"transform\", texture = ".repeat(3000),
        " }".repeat(3000)
    );
    std::fs::write(
        &scene,
        format!("[surface]\ncolor = {inline}\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n"),
    )
    .unwrap();
    assert_fails(&["check", path_str(&scene)], 1, &["parens.toml:2:"]);
    let scene = dir.path().join("nest.json");
    let inline = format!(
        "{}{{\"type\": \"noise\"}}{}",
        "{\"type\": \"transform\", \"texture\": ".repeat(3000),
        "}".repeat(3000)
    );
    std::fs::write(
        &scene,
        format!(
            "{{\"surface\": {{\"color\": {inline}}}, \"key\": [{{\"position\": [0, 0, 0], \"radius\": 1}}]}}"
        ),
    )
    .unwrap();
    assert_fails(&["check", path_str(&scene)], 1, &["nest.json:1:"]);
}

/// Finding 9: `check` applies `animate`'s frame limit, with its error (it printed a clamped
/// "1000000 frames").
#[test]
fn check_refuses_animations_that_animate_refuses() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("long.toml");
    std::fs::write(
        &scene,
        "duration = 100000\nfps = 1000\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n\n[[track]]\n\
         target = \"key[0].radius\"\nkeys = [[0, 1], [1, 2]]\n",
    )
    .unwrap();
    let message = "100000 s at 1000 fps is 100000000 frames; an animation has at most 1000000";
    assert_fails(&["check", path_str(&scene)], 1, &[message]);
    let out = dir.path().join("frames");
    assert_fails(&["animate", path_str(&scene), "-o", path_str(&out)], 1, &[message]);
    // At the limit, both accept (check says how many frames).
    std::fs::write(&scene, std::fs::read_to_string(&scene).unwrap().replace("100000\n", "1000\n")).unwrap();
    let o = softex(&["check", path_str(&scene)]);
    assert!(stdout(&o).contains("(1000000 frames)"), "{}", stderr(&o));
}

/// Finding 10: long work reports progress in plain lines when standard error is not a terminal
/// (here a pipe; the interval shortened from 2 s with `SOFTEX_PROGRESS_SECONDS`), and stops
/// before the summary line.
#[test]
fn long_work_prints_progress_lines_without_a_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("frames");
    let o = Command::new(env!("CARGO_BIN_EXE_softex"))
        .args(["animate", &example("fig8-sphere-to-torus.toml"), "-o", path_str(&out), "--size", "320x240"])
        .args(["--renderer", "raytrace"])
        .env("SOFTEX_PROGRESS_SECONDS", "0.1")
        .stderr(Stdio::piped())
        .stdout(Stdio::piped())
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("softex animate: frame ")).collect();
    assert!(!lines.is_empty(), "{err}");
    assert!(lines.iter().all(|l| l.contains(" s elapsed") && l.contains('/')), "{err}");
    // No bar drawing (carriage returns, escapes) in a pipe, and the summary comes last.
    assert!(!err.contains('\r') && !err.contains('\u{1b}'), "{err:?}");
    assert!(!err.lines().last().unwrap().starts_with("softex animate: frame "), "{err}");
}

/// Finding 7: a texture coordinate that is not finite (`sqrt(y)` below the key's centre) is an
/// error naming the key, the component and its expression — the same for both renderers,
/// `--aov`, `mesh` and (per point, the stream going on) `eval` — and no output is written.
#[test]
fn non_finite_texture_coordinates_name_the_key_and_expression() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("nan.toml");
    std::fs::write(
        &scene,
        "[[key]]\nname = \"drop\"\nposition = [0, 0, 0]\nradius = 1\nfhc = [\"x\", \"sqrt(y)\", \"z\"]\n",
    )
    .unwrap();
    let s = path_str(&scene);
    let named = "key[0] (`drop`).fhc[1] = \"sqrt(y)\" is not finite at (";
    let rule = "(texture coordinates must be finite; see docs/limits.md)";
    let png = dir.path().join("x.png");
    let ply = dir.path().join("x.ply");
    for args in [
        vec!["render", s, "--size", "64x48", "-o", path_str(&png)],
        vec!["render", s, "--size", "64x48", "--aov", "-o", path_str(&png)],
        vec!["render", s, "--size", "64x48", "--renderer", "raytrace", "-o", path_str(&png)],
        vec!["render", s, "--size", "64x48", "--renderer", "raytrace", "--aov", "-o", path_str(&png)],
        vec!["mesh", s, "-o", path_str(&ply)],
    ] {
        let o = softex(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(named) && err.contains("NaN") && err.contains(rule), "{args:?}: {err}");
        assert!(!err.contains("cannot polygonize"), "{args:?}: {err}");
        assert!(entries(dir.path()) == ["nan.toml"], "{args:?}: {:?}", entries(dir.path()));
    }
    // `eval`: the bad point's answer is an error line in its place; the others are answered.
    let o = softex_with_input(&["eval", s], "0 0.5 0\n0 -0.5 0\n0 0.25 0\n");
    let out = stdout(&o);
    let lines: Vec<serde_json::Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 3, "{out}");
    assert_eq!(lines[0]["fhc"][1].as_f64(), Some(0.5f64.sqrt()), "{out}");
    let e = lines[1]["error"].as_str().unwrap();
    assert!(
        e.starts_with("<stdin>:2: key[0] (`drop`).fhc[1] = \"sqrt(y)\" is not finite at (0, -0.5, 0): NaN"),
        "{e}"
    );
    assert_eq!(lines[2]["fhc"][1].as_f64(), Some(0.5), "{out}");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("1 point had no finite texture coordinates"), "{}", stderr(&o));
}
