//! Long work without the GIL, stopped by Ctrl-C: [`interruptible`].
//!
//! Python runs signal handlers only on the main thread, and only while that thread is
//! attached to the interpreter, so a call that simply released the GIL for a whole render
//! would not see Ctrl-C until the render ended. Instead the work runs on a thread of its own
//! while the calling thread waits detached, waking every [`POLL`] to attach briefly and run
//! the pending signal handlers ([`Python::check_signals`]). When one raises
//! (`KeyboardInterrupt`), the cancel flag is set, the work stops at its next check (the
//! polygonizer reads it once per brick, the renderers between and within stages, the
//! animation engine before each frame), its temporary files are dropped, and the exception
//! is raised with nothing half-written left behind.
//!
//! The work itself never touches Python objects; other Python threads run meanwhile, and
//! rayon's global pool is shared by every call.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// How often the waiting thread looks for signals (and reports progress).
pub const POLL: Duration = Duration::from_millis(50);

/// Run `work` on a thread of its own while this thread waits without the GIL, checking for
/// signals every [`POLL`] and then calling `poll` (progress reports; it may return an error
/// to stop the work, like a signal handler). On an error from either, `cancel` is set, the
/// work is waited for (it stops within milliseconds) and the error is returned; the work's
/// own result is dropped. A panic in `work` (a bug) becomes a `RuntimeError` with its message,
/// which `except Exception` catches (PyO3's own `PanicException` is a `BaseException`).
pub fn interruptible<T: Send>(
    py: Python<'_>,
    cancel: &AtomicBool,
    mut poll: impl FnMut(Python<'_>) -> PyResult<()>,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    std::thread::scope(|s| {
        let (tx, rx) = mpsc::sync_channel(1);
        let worker = s.spawn(move || {
            let out = work();
            // The receiver is gone only if this thread's caller returned early, which it
            // does not: it always waits below.
            let _ = tx.send(out);
        });
        // The receiver is `Send` but not `Sync`: move it into each detached wait and back.
        let mut rx = Some(rx);
        let outcome = loop {
            let r = rx.take().expect("the receiver is put back after each wait");
            let (got, r) = py.detach(move || (r.recv_timeout(POLL), r));
            rx = Some(r);
            match got {
                Ok(out) => break Ok(out),
                // The worker dropped its sender without sending: it panicked (joined below).
                Err(mpsc::RecvTimeoutError::Disconnected) => break Err(None),
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(e) = py.check_signals().and_then(|()| poll(py)) {
                        cancel.store(true, Ordering::Relaxed);
                        break Err(Some(e));
                    }
                }
            }
        };
        // Wait for the worker (after a cancel it stops at its next check) and surface a panic.
        let joined = py.detach(move || worker.join());
        if let Err(payload) = joined {
            return Err(internal_error(payload.as_ref()));
        }
        match outcome {
            Ok(out) => Ok(out),
            Err(Some(e)) => Err(e),
            Err(None) => unreachable!("a worker that sent nothing has panicked, and was reported"),
        }
    })
}

/// A panic's message as a `RuntimeError`.
pub fn internal_error(payload: &(dyn std::any::Any + Send)) -> PyErr {
    let message = payload
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| payload.downcast_ref::<&str>().copied())
        .unwrap_or("a panic without a message");
    PyRuntimeError::new_err(format!("internal error in softex (please report it): {message}"))
}

/// Run `work` without the GIL, on this thread (for work too short to need interrupting); a
/// panic becomes a `RuntimeError`, as in [`interruptible`].
pub fn detached<T: Send>(py: Python<'_>, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)))
        .map_err(|p| internal_error(p.as_ref()))
}

/// Nothing to report while waiting.
pub fn quiet(_py: Python<'_>) -> PyResult<()> {
    Ok(())
}
