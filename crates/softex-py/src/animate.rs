//! `Scene.animate`: the command line's animation engine ([`softex_cli::animate::run`]) on a
//! thread of its own, its progress shown from the calling thread, stopped by Ctrl-C.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use pyo3::exceptions::{PyFileNotFoundError, PyKeyboardInterrupt, PyTypeError};
use pyo3::prelude::*;
use softex_cli::animate::{self, AnimateProgress, Job, Output};
use softex_cli::CliError;

use crate::error::value_error;
use crate::options::RenderArgs;
use crate::run::interruptible;
use crate::scene::Inner;

/// `progress=`: show a counter on standard error (`True`), say nothing (`False` or `None`), or
/// call `progress(done, total)`.
#[derive(FromPyObject)]
pub enum Progress {
    /// `True` or `False`.
    Show(bool),
    /// A callable.
    Call(Py<PyAny>),
}

/// The keyword arguments of `Scene.animate` besides the render options.
pub struct Request<'py> {
    pub output: PathBuf,
    pub frames: Option<Bound<'py, PyAny>>,
    pub fps: Option<f64>,
    pub resume: bool,
    pub shard: Option<(u64, u64)>,
    pub progress: Progress,
}

/// What the engine reports, read by the calling thread while it waits.
#[derive(Default)]
struct Watch {
    total: AtomicUsize,
    done: AtomicUsize,
    warnings: Mutex<Vec<String>>,
}

impl AnimateProgress for Watch {
    fn start(&self, frames: usize) {
        self.total.store(frames, Ordering::Relaxed);
    }

    fn written(&self, _k: u64) {
        self.done.fetch_add(1, Ordering::Relaxed);
    }

    fn warning(&self, message: &str) {
        self.warnings.lock().unwrap_or_else(std::sync::PoisonError::into_inner).push(message.to_string());
    }
}

/// `frames=`: `N`, or `(A, B)` (inclusive), as `softex animate --frames`.
fn frame_range(frames: Option<&Bound<'_, PyAny>>) -> PyResult<Option<(u64, u64)>> {
    let Some(f) = frames.filter(|f| !f.is_none()) else { return Ok(None) };
    if let Ok(n) = f.extract::<u64>() {
        return Ok(Some((n, n)));
    }
    if let Ok((a, b)) = f.extract::<(u64, u64)>() {
        return Ok(Some((a, b)));
    }
    Err(value_error(format!(
        "frames must be a frame number N or a pair (A, B): frames A through B, numbered from 0; got {}",
        f.repr()?
    )))
}

/// `Scene.animate`: check the output and the options, run the engine, return its summary.
pub fn animate<'py>(
    py: Python<'py>,
    inner: &Arc<Inner>,
    args: &RenderArgs<'_>,
    request: Request<'py>,
) -> PyResult<Bound<'py, PyAny>> {
    let Some(animation) = &inner.animation else {
        return Err(value_error("a scene from Scene.at is a single moment: animate the scene it came from"));
    };
    if let Progress::Call(f) = &request.progress {
        if !f.bind(py).is_none() && !f.bind(py).is_callable() {
            return Err(PyTypeError::new_err(
                "progress must be True, False or a callable progress(done, total)",
            ));
        }
    }
    let frames = frame_range(request.frames.as_ref())?;
    let overrides = args.overrides(false)?;
    let output = Output::new(&request.output, request.resume, request.shard).map_err(|e| engine_error(&e))?;
    let job = Job { animation, scene_name: &inner.name, output, frames, fps: request.fps, overrides };
    // Frames reuse the memory the last one freed instead of faulting in fresh pages (as the
    // `softex` binary does).
    softex_cli::memory::keep_freed_memory();
    let watch = Watch::default();
    let cancel = AtomicBool::new(false);
    let mut shown = usize::MAX;
    let mut report = |py: Python<'_>, last: bool| -> PyResult<()> {
        let (done, total) = (watch.done.load(Ordering::Relaxed), watch.total.load(Ordering::Relaxed));
        // Each count once; the last report only ends the line when its count was shown.
        let new = done != shown;
        if !new && !last {
            return Ok(());
        }
        shown = done;
        match &request.progress {
            Progress::Show(false) => Ok(()),
            Progress::Call(f) if f.bind(py).is_none() => Ok(()),
            Progress::Show(true) => {
                let stderr = py.import("sys")?.getattr("stderr")?;
                let line = if new {
                    format!("\r{}: {done}/{total} frames", job.output.name())
                } else {
                    String::new()
                };
                let end = if last { "\n" } else { "" };
                stderr.call_method1("write", (format!("{line}{end}"),))?;
                stderr.call_method0("flush").map(|_| ())
            }
            Progress::Call(_) if !new => Ok(()),
            Progress::Call(f) => f.call1(py, (done, total)).map(|_| ()),
        }
    };
    let job_ref = &job;
    let (watch_ref, cancel_ref) = (&watch, &cancel);
    let result = interruptible(
        py,
        &cancel,
        |py| report(py, false),
        move || animate::run(job_ref, watch_ref, cancel_ref),
    );
    let warnings: Vec<String> =
        watch.warnings.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone();
    if !warnings.is_empty() {
        let w = py.import("warnings")?;
        for m in warnings {
            w.call_method1("warn", (m, py.get_type::<pyo3::exceptions::PyRuntimeWarning>(), 2))?;
        }
    }
    let summary = match result? {
        Ok(summary) => summary,
        // Only an interrupt (already raised above) or a progress callback's error sets the flag.
        Err(e) if e.is_cancelled() => return Err(PyKeyboardInterrupt::new_err(e.to_string())),
        Err(e) => return Err(engine_error(&e)),
    };
    if watch.total.load(Ordering::Relaxed) > 0 {
        report(py, true)?;
    }
    crate::to_python(py, &summary)
}

/// The engine's error: `FileNotFoundError` where the output's directory is missing, else
/// `ValueError`, with the command line's words.
fn engine_error(e: &CliError) -> PyErr {
    let text = e.to_string();
    if text.contains("does not exist (create it first)") {
        PyFileNotFoundError::new_err(text)
    } else {
        value_error(text)
    }
}
