//! Progress for long work when standard error is not a terminal (a pipe, a log file, CI): plain
//! lines such as `softex animate: frame 12/48, 6 s elapsed`, one every [`PlainTicker::EVERY`],
//! and none for work that ends sooner. On a terminal the commands draw an `indicatif` bar; a
//! log gets these lines instead, which need no cursor movement. They read the same bar, so the
//! commands count their work once.

use std::io::{IsTerminal, Write};
use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use indicatif::ProgressBar;

/// Prints `bar`'s progress as plain lines while it lives, when standard error is not a terminal.
#[derive(Debug)]
pub struct PlainTicker {
    stop: Option<Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl PlainTicker {
    /// Time between two lines (and before the first), unless `SOFTEX_PROGRESS_SECONDS` gives
    /// another (at least 0.1 s).
    pub const EVERY: Duration = Duration::from_secs(2);

    fn every() -> Duration {
        std::env::var("SOFTEX_PROGRESS_SECONDS")
            .ok()
            .and_then(|s| s.parse::<f64>().ok())
            .filter(|s| s.is_finite())
            .map_or(Self::EVERY, |s| Duration::from_secs_f64(s.clamp(0.1, 3600.0)))
    }

    /// Lines `COMMAND: UNIT POS/LEN MESSAGE, N s elapsed` (or `COMMAND: MESSAGE, N s elapsed`
    /// for a bar without a length) every [`EVERY`](Self::EVERY) until dropped; nothing when
    /// standard error is a terminal.
    #[must_use]
    pub fn start(command: &str, unit: &'static str, bar: &ProgressBar) -> PlainTicker {
        if std::io::stderr().is_terminal() {
            return PlainTicker { stop: None, thread: None };
        }
        Self::start_always(command, unit, bar)
    }

    /// As [`start`](Self::start), whatever standard error is.
    #[must_use]
    pub fn start_always(command: &str, unit: &'static str, bar: &ProgressBar) -> PlainTicker {
        let (stop, stopped) = mpsc::channel::<()>();
        let (command, bar) = (command.to_string(), bar.clone());
        let start = Instant::now();
        let every = Self::every();
        let thread = std::thread::Builder::new()
            .name("progress".into())
            .spawn(move || {
                // Woken every EVERY; the sender's drop ends it at once.
                while let Err(RecvTimeoutError::Timeout) = stopped.recv_timeout(every) {
                    let secs = start.elapsed().as_secs();
                    let msg = bar.message();
                    let line = match bar.length() {
                        Some(len) => {
                            let sep = if msg.is_empty() { "" } else { " " };
                            format!("{command}: {unit} {}/{len}{sep}{msg}, {secs} s elapsed", bar.position())
                        }
                        None if msg.is_empty() => format!("{command}: {secs} s elapsed"),
                        None => format!("{command}: {msg}, {secs} s elapsed"),
                    };
                    let _ = writeln!(std::io::stderr().lock(), "{line}");
                }
            })
            .ok();
        PlainTicker { stop: Some(stop), thread }
    }
}

impl Drop for PlainTicker {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
