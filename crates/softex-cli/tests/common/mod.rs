//! What the end-to-end tests share: running the built `softex`, its streams and its
//! `--summary json`, the files it leaves behind, PNG sizes, and the video tools some tests need
//! (ffmpeg and ffprobe; scripts/setup-test-tools.sh installs them).
#![allow(dead_code)] // each test file uses its own part

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// The binary under test.
pub const SOFTEX: &str = env!("CARGO_BIN_EXE_softex");

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The repository's `examples/`.
pub fn examples() -> PathBuf {
    repo().join("examples")
}

/// `examples/NAME`, as a string argument.
pub fn example(name: &str) -> String {
    examples().join(name).display().to_string()
}

/// Run `softex ARGS` with no input.
pub fn softex(args: &[&str]) -> Output {
    Command::new(SOFTEX).args(args).output().expect("run softex")
}

/// Run `softex ARGS` with `stdin` as its standard input.
pub fn softex_with_input(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(SOFTEX)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("softex runs");
    // A command that fails before reading its input closes the pipe: a broken pipe here is fine.
    if let Err(e) = child.stdin.take().unwrap().write_all(stdin.as_bytes()) {
        assert_eq!(e.kind(), std::io::ErrorKind::BrokenPipe, "{e}");
    }
    child.wait_with_output().unwrap()
}

/// Its standard error.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Its standard output.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The one JSON object a successful `--summary json` run printed on standard output.
pub fn summary_json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    let out = stdout(o);
    assert_eq!(out.lines().count(), 1, "one line of JSON: {out}");
    assert!(out.ends_with('\n'));
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("not JSON ({e}): {out}"))
}

/// A path as a string argument.
pub fn path_str(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The names in `dir`, sorted.
pub fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A failure: a non-zero exit, no panic, and every needle in the message; its standard error.
pub fn fails(args: &[&str], needles: &[&str]) -> (Option<i32>, String) {
    let o = softex(args);
    let err = stderr(&o);
    assert!(!o.status.success(), "{args:?} succeeded: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: expected `{n}` in: {err}");
    }
    (o.status.code(), err)
}

/// A failure with exit status `code` (1: an error, 2: a usage error), no panic, and every needle
/// in the message; its standard error.
pub fn assert_fails(args: &[&str], code: i32, needles: &[&str]) -> String {
    let (got, err) = fails(args, needles);
    assert_eq!(got, Some(code), "{args:?}: {err}");
    err
}

/// Width and height from a PNG's IHDR.
pub fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
    let be = |o: usize| u32::from_be_bytes(bytes[o..o + 4].try_into().unwrap());
    (be(16), be(20))
}

/// Width and height of a PNG, decoded in full by the `png` crate.
pub fn png_decoded_size(path: &Path) -> (u32, u32) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (info.width, info.height)
}

/// The one opt-out of the video checks: `SOFTEX_SKIP_VIDEO_TESTS=1` (docs/testing.md). CI never
/// sets it, and is refused if it does.
pub const SKIP_VIDEO: &str = "SOFTEX_SKIP_VIDEO_TESTS";

/// Whether a test runs its video checks, given whether ffmpeg and ffprobe run, the value of
/// [`SKIP_VIDEO`] and whether `CI` is set: `Ok(true)` with the tools; without them `Ok(false)`
/// only when explicitly opted out (exactly `1`, outside CI); otherwise the error to fail with.
pub fn video_checks(
    test: &str,
    tools: bool,
    skip: Option<&std::ffi::OsStr>,
    ci: bool,
) -> Result<bool, String> {
    let how = "install them with `bash scripts/setup-test-tools.sh` (apt-get install ffmpeg)";
    match (tools, skip) {
        (true, _) => Ok(true),
        (false, Some(v)) if v == "1" && !ci => Ok(false),
        (false, Some(v)) if v == "1" => {
            Err(format!("{test}: ffmpeg/ffprobe are not on PATH (or fail to run) and CI is set: CI runs every video check ({SKIP_VIDEO}=1 is not for CI); {how}"))
        }
        (false, Some(v)) => Err(format!(
            "{test}: ffmpeg/ffprobe are not on PATH (or fail to run): {how}; {SKIP_VIDEO}={v:?} is not an opt-out (only {SKIP_VIDEO}=1 skips the video checks)"
        )),
        (false, None) => Err(format!(
            "{test}: ffmpeg/ffprobe are not on PATH (or fail to run): {how}, or set {SKIP_VIDEO}=1 to skip the video checks on purpose"
        )),
    }
}

/// Whether ffmpeg and ffprobe are there. Without them the test fails with how to install them,
/// unless [`SKIP_VIDEO`]` = 1` opts out (never under CI): then it prints a note and skips its
/// video checks.
pub fn have_ffmpeg(test: &str) -> bool {
    let runs = |p: &str| Command::new(p).arg("-version").output().is_ok_and(|o| o.status.success());
    let tools = runs("ffmpeg") && runs("ffprobe");
    let run =
        video_checks(test, tools, std::env::var_os(SKIP_VIDEO).as_deref(), std::env::var_os("CI").is_some())
            .unwrap_or_else(|e| panic!("{e}"));
    if !run {
        // Straight to the stream: eprintln! output of a passing test is captured by the harness.
        let note =
            format!("note: {test}: video checks skipped ({SKIP_VIDEO}=1): ffmpeg/ffprobe are not on PATH (or fail to run)\n");
        let _ = std::io::stderr().write_all(note.as_bytes());
    }
    run
}

/// ffprobe's decoded frame count, width, height and pixel format of the first video stream.
pub fn ffprobe(path: &Path) -> (u64, u32, u32, String) {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args(["-show_entries", "stream=nb_read_frames,width,height,pix_fmt", "-of", "json"])
        .arg(path)
        .output()
        .unwrap();
    assert!(o.status.success(), "ffprobe: {}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let s = &v["streams"][0];
    let frames = s["nb_read_frames"].as_str().unwrap().parse().unwrap();
    let dim = |k: &str| s[k].as_u64().unwrap() as u32;
    (frames, dim("width"), dim("height"), s["pix_fmt"].as_str().unwrap().to_string())
}

/// The video stream's colour tags as ffprobe reads them: (primaries, transfer, matrix, range).
pub fn ffprobe_colour(path: &Path) -> [String; 4] {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=color_primaries,color_transfer,color_space,color_range",
            "-of",
            "json",
        ])
        .arg(path)
        .output()
        .unwrap();
    assert!(o.status.success(), "ffprobe: {}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let s = &v["streams"][0];
    ["color_primaries", "color_transfer", "color_space", "color_range"]
        .map(|k| s[k].as_str().unwrap_or("(none)").to_string())
}
