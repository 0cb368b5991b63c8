//! The engine as another front end uses it (the `softex_cli` library, no clap): the same
//! bytes as `softex animate`, progress in order, and a cancel that leaves no partial file.

mod common;

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};

use common::{entries, path_str, softex};
use softex::RenderOverrides;
use softex_cli::animate::{self, AnimateProgress, Job, Output, Quiet};
use softex_cli::load;

/// Small frames, few samples.
fn small() -> RenderOverrides {
    let mut o = RenderOverrides::NONE;
    o.size = Some((32, 24));
    o.samples = Some(1);
    o
}

#[test]
fn the_engine_writes_what_the_command_writes() {
    let dir = tempfile::tempdir().unwrap();
    let scene = common::example("fig3-merging-slices.toml");
    let (name, anim) = load::load_animation(Some(scene.as_ref())).unwrap();
    for file in ["a.gif", "a.png", "frames/"] {
        let ours = dir.path().join(format!("lib-{file}"));
        let job = Job {
            animation: &anim,
            scene_name: &name,
            output: Output::new(&ours, false, None).unwrap(),
            frames: Some((0, 4)),
            fps: None,
            overrides: small(),
        };
        let summary = animate::run(&job, &Quiet, &AtomicBool::new(false)).unwrap();
        assert_eq!(summary.frames.rendered, 5);

        let theirs = dir.path().join(format!("cli-{file}"));
        let o = softex(&[
            "animate",
            &scene,
            "-o",
            path_str(&theirs),
            "--size",
            "32x24",
            "--samples",
            "1",
            "--frames",
            "0..4",
        ]);
        assert!(o.status.success(), "{}", common::stderr(&o));
        if file.ends_with('/') {
            let names = entries(&ours);
            assert_eq!(names, entries(&theirs));
            for n in names {
                assert_eq!(
                    std::fs::read(ours.join(&n)).unwrap(),
                    std::fs::read(theirs.join(&n)).unwrap(),
                    "{n}"
                );
            }
        } else {
            assert_eq!(std::fs::read(&ours).unwrap(), std::fs::read(&theirs).unwrap(), "{file}");
        }
    }
}

/// The frames go out in order and the same whichever pool runs the engine: the global one
/// (the binary's), or a front end's own, of one thread (where the thread that writes must also
/// render) or three (more frames in flight than frames).
#[test]
fn a_front_ends_own_thread_pool_writes_the_same_frames_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let (name, anim) = load::default_animation();
    let run = |out: &std::path::Path| {
        let job = Job {
            animation: &anim,
            scene_name: &name,
            output: Output::new(out, false, None).unwrap(),
            frames: Some((2, 6)),
            fps: None,
            overrides: small(),
        };
        let cancel = AtomicBool::new(false);
        let rec = Recorder { events: RefCell::new(Vec::new()), cancel: &cancel, cancel_after: usize::MAX };
        animate::run(&job, &rec, &cancel).unwrap();
        let written: Vec<String> =
            rec.events.borrow().iter().filter(|e| e.starts_with("written")).cloned().collect();
        assert_eq!(written, (2..=6).map(|k| format!("written {k}")).collect::<Vec<_>>());
    };
    run(&dir.path().join("global/"));
    for threads in [1, 3] {
        let out = dir.path().join(format!("pool{threads}/"));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run(&out));
        let names = entries(&out);
        assert_eq!(names, entries(&dir.path().join("global")));
        for n in names {
            assert_eq!(
                std::fs::read(out.join(&n)).unwrap(),
                std::fs::read(dir.path().join("global").join(&n)).unwrap(),
                "{threads} threads: {n}"
            );
        }
    }
}

/// Records what the engine reports, and cancels after `cancel_after` frames.
struct Recorder<'a> {
    events: RefCell<Vec<String>>,
    cancel: &'a AtomicBool,
    cancel_after: usize,
}

impl AnimateProgress for Recorder<'_> {
    fn opening(&self, output: &Output) -> Result<(), softex_cli::CliError> {
        self.events.borrow_mut().push(format!("opening {}", output.kind().name));
        Ok(())
    }

    fn start(&self, frames: usize) {
        self.events.borrow_mut().push(format!("start {frames}"));
    }

    fn written(&self, k: u64) {
        let mut events = self.events.borrow_mut();
        events.push(format!("written {k}"));
        if events.iter().filter(|e| e.starts_with("written")).count() >= self.cancel_after {
            self.cancel.store(true, Ordering::Relaxed);
        }
    }

    fn finishing(&self) {
        self.events.borrow_mut().push("finishing".to_string());
    }
}

#[test]
fn progress_comes_in_order_and_cancel_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let (name, anim) = load::default_animation();
    let frames = anim.timing().frame_count(anim.timing().fps);

    // Uncancelled: opening, start, every frame in order, finishing.
    let cancel = AtomicBool::new(false);
    let rec = Recorder { events: RefCell::new(Vec::new()), cancel: &cancel, cancel_after: usize::MAX };
    let out = dir.path().join("whole.gif");
    let job = Job {
        animation: &anim,
        scene_name: &name,
        output: Output::new(&out, false, None).unwrap(),
        frames: Some((3, 7)),
        fps: None,
        overrides: small(),
    };
    animate::run(&job, &rec, &cancel).unwrap();
    let want: Vec<String> = ["opening gif".to_string(), "start 5".to_string()]
        .into_iter()
        .chain((3..=7).map(|k| format!("written {k}")))
        .chain(["finishing".to_string()])
        .collect();
    assert_eq!(*rec.events.borrow(), want);

    // Cancelled after the first frame written: an error that says so, and no file at all.
    for file in ["cut.gif", "cut.png"] {
        let cancel = AtomicBool::new(false);
        let rec = Recorder { events: RefCell::new(Vec::new()), cancel: &cancel, cancel_after: 1 };
        let out = dir.path().join(file);
        let job = Job {
            animation: &anim,
            scene_name: &name,
            output: Output::new(&out, false, None).unwrap(),
            frames: None,
            fps: None,
            overrides: small(),
        };
        let e = animate::run(&job, &rec, &cancel).unwrap_err();
        assert!(e.is_cancelled(), "{e}");
        assert_eq!(e.to_string(), format!("{}: error: interrupted: no output written", out.display()));
        assert!(rec.events.borrow().len() < frames as usize + 3, "stopped early");
        assert!(!rec.events.borrow().contains(&"finishing".to_string()));
    }
    assert_eq!(entries(dir.path()), ["whole.gif"], "no partial or temporary file");

    // A directory keeps the frames finished before the cancel.
    let cancel = AtomicBool::new(true);
    let out = dir.path().join("frames");
    let job = Job {
        animation: &anim,
        scene_name: &name,
        output: Output::new(&out, true, Some((1, 2))).unwrap(),
        frames: None,
        fps: None,
        overrides: small(),
    };
    let e = animate::run(&job, &Quiet, &cancel).unwrap_err();
    assert!(e.is_cancelled() && e.message().contains("rerun with --resume"), "{e}");
    assert!(entries(&out).is_empty());
}

#[test]
fn outputs_and_jobs_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let e = Output::new(dir.path().join("x.avi"), false, None).unwrap_err();
    assert!(e.message().starts_with("unknown output extension `.avi`"), "{e}");
    let e = Output::new(dir.path().join("x.gif"), true, None).unwrap_err();
    assert!(e.message().starts_with("--resume needs a directory output"), "{e}");
    let e = Output::new(dir.path().join("f/"), false, Some((0, 2))).unwrap_err();
    assert!(e.message().contains("K must be 1 to N"), "{e}");
    let (name, anim) = load::default_animation();
    let job = |frames, fps| Job {
        animation: &anim,
        scene_name: &name,
        output: Output::new(dir.path().join("j.gif"), false, None).unwrap(),
        frames,
        fps,
        overrides: small(),
    };
    let e = animate::run(&job(Some((5, 2)), None), &Quiet, &AtomicBool::new(false)).unwrap_err();
    assert!(e.message().contains("A must not exceed B"), "{e}");
    let e = animate::run(&job(None, Some(0.0)), &Quiet, &AtomicBool::new(false)).unwrap_err();
    assert!(e.message().contains("frame rate must be a finite number"), "{e}");
    let e = animate::run(&job(Some((0, 1_000_000)), None), &Quiet, &AtomicBool::new(false)).unwrap_err();
    assert!(
        e.to_string().starts_with("<default animation>: error: --frames: frames 0..1000000 are outside"),
        "{e}"
    );
    assert!(entries(dir.path()).is_empty());
}
