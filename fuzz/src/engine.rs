//! The driver's loop: seeded mutation of a pool of inputs (the corpus, then every input whose
//! outcome class was new), each input run under `catch_unwind` and a watchdog, with an abort
//! handler that saves the input a stack overflow kills the process on.
//!
//! Stable Rust, no compiler instrumentation: the feedback is the targets' outcome classes, not
//! edge coverage (cargo-fuzz's libFuzzer needs a nightly compiler, which a fresh CI machine
//! does not have). Runs are reproducible from `(seed, corpus)` and the execution count.

use std::collections::HashSet;
use std::hash::{Hash, Hasher};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::{Limits, Target};

/// How one campaign runs.
#[derive(Debug, Clone)]
pub struct Config {
    /// Stop after this many executions (corpus replays included).
    pub runs: u64,
    /// Stop after this long.
    pub time: Duration,
    /// The seed of the mutations.
    pub seed: u64,
    /// An input taking more CPU time than this is a hang: it is saved and the process exits.
    pub timeout: Duration,
    /// What the targets may generate.
    pub limits: Limits,
    /// The seed corpus: `CORPUS/TARGET/*` (missing folders are empty).
    pub corpus: PathBuf,
    /// Where failing inputs are written: `ARTIFACTS/TARGET/{crash,hang,abort}-HASH`.
    pub artifacts: PathBuf,
    /// Print a progress line this often (none when zero).
    pub progress: Duration,
}

/// What one campaign did.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Inputs run.
    pub runs: u64,
    /// Wall time.
    pub seconds: f64,
    /// Distinct outcome classes seen.
    pub outcomes: usize,
    /// Inputs in the pool at the end.
    pub pool: usize,
    /// Slowest input, seconds.
    pub slowest: f64,
    /// Inputs slower than a quarter of the timeout: the saved input's path and its seconds.
    pub slow: Vec<(PathBuf, f64)>,
    /// Each failure: the saved input's path and the panic message.
    pub failures: Vec<(PathBuf, String)>,
}

impl Report {
    /// Executions per second.
    #[must_use]
    pub fn rate(&self) -> f64 {
        self.runs as f64 / self.seconds.max(1e-9)
    }
}

/// The seed corpus of `target`: every file in `corpus/NAME/`, sorted by name.
#[must_use]
pub fn load_corpus(corpus: &Path, target: Target) -> Vec<Vec<u8>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(corpus.join(target.name()))
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect())
        .unwrap_or_default();
    files.sort();
    files.into_iter().filter_map(|p| std::fs::read(p).ok()).collect()
}

fn hash(data: &[u8]) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    data.hash(&mut h);
    h.finish()
}

/// Write `data` as `dir/KIND-HASH`; the path.
fn save(dir: &Path, kind: &str, data: &[u8]) -> PathBuf {
    let _ = std::fs::create_dir_all(dir);
    let path = dir.join(format!("{kind}-{:016x}", hash(data)));
    let _ = std::fs::write(&path, data);
    path
}

/// Where the last panic happened (the panic hook's record).
static LOCATION: Mutex<String> = Mutex::new(String::new());

/// The input being run, for the watchdog and the abort handler.
struct Current {
    /// Nanoseconds since `epoch` at which the input started; 0 while none runs.
    started: AtomicU64,
    /// The watchdog cancelled the input (it ran past the timeout).
    hung: AtomicBool,
    input: Mutex<Vec<u8>>,
}

#[cfg(unix)]
mod abort {
    //! On SIGABRT (a stack overflow, or a panic while panicking), write the input being run to
    //! the prepared path before the process dies. Only async-signal-safe calls in the handler.
    use std::ffi::CString;
    use std::sync::atomic::{AtomicPtr, AtomicUsize, Ordering};

    static INPUT: AtomicPtr<u8> = AtomicPtr::new(std::ptr::null_mut());
    static LEN: AtomicUsize = AtomicUsize::new(0);
    static PATH: AtomicPtr<libc::c_char> = AtomicPtr::new(std::ptr::null_mut());

    extern "C" fn on_abort(_: libc::c_int) {
        let path = PATH.load(Ordering::SeqCst);
        let input = INPUT.load(Ordering::SeqCst);
        if !path.is_null() && !input.is_null() {
            // SAFETY: open/write/close are async-signal-safe; the path is a leaked CString and
            // the input a live Vec that the fuzz loop does not touch while the input runs.
            unsafe {
                let fd = libc::open(path, libc::O_CREAT | libc::O_WRONLY | libc::O_TRUNC, 0o644);
                if fd >= 0 {
                    libc::write(fd, input.cast(), LEN.load(Ordering::SeqCst));
                    libc::close(fd);
                }
                let msg = b"\nsoftex-fuzz: the process aborted; its input is saved beside the artifacts\n";
                libc::write(2, msg.as_ptr().cast(), msg.len());
            }
        }
        // SAFETY: back to the default action, then die of the same signal.
        unsafe {
            libc::signal(libc::SIGABRT, libc::SIG_DFL);
            libc::raise(libc::SIGABRT);
        }
    }

    /// Install the handler, writing to `path`.
    pub fn install(path: &std::path::Path) {
        let c = CString::new(path.as_os_str().as_encoded_bytes()).unwrap_or_default();
        PATH.store(c.into_raw(), Ordering::SeqCst);
        // SAFETY: a plain handler for SIGABRT; std's own stack-overflow handler (SIGSEGV,
        // SIGBUS) is left in place and ends in abort(), which lands here.
        unsafe {
            libc::signal(libc::SIGABRT, on_abort as *const () as libc::sighandler_t);
        }
    }

    /// The input about to run.
    pub fn set(input: &[u8]) {
        LEN.store(input.len(), Ordering::SeqCst);
        INPUT.store(input.as_ptr().cast_mut(), Ordering::SeqCst);
    }
}

#[cfg(not(unix))]
mod abort {
    pub fn install(_: &std::path::Path) {}
    pub fn set(_: &[u8]) {}
}

/// The process's CPU time, nanoseconds (wall time since `epoch` where there is no such clock):
/// the per-input limit counts work, not waiting for a shared machine's cores.
fn cpu_nanos(epoch: Instant) -> u64 {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: a valid clock id and a valid out-pointer.
        if unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) } == 0 {
            return ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64;
        }
    }
    epoch.elapsed().as_nanos() as u64
}

/// The watchdog: checks the running input every 50 ms; past `timeout`, sets [`crate::CANCEL`]
/// (the polygonizer and renderers stop; the input is reported as a hang); past twice the
/// timeout, saves the input and exits the process (nothing else can stop a computation).
fn watchdog(current: Arc<Current>, epoch: Instant, timeout: Duration, dir: PathBuf, done: Arc<AtomicBool>) {
    std::thread::spawn(move || {
        while !done.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(50));
            let started = current.started.load(Ordering::SeqCst);
            if started == 0 {
                continue;
            }
            let over = cpu_nanos(epoch).saturating_sub(started);
            if over > timeout.as_nanos() as u64 && !crate::CANCEL.swap(true, Ordering::SeqCst) {
                // First ask the polygonizer and renderers to stop (the campaign goes on) ...
                current.hung.store(true, Ordering::SeqCst);
            } else if over > 2 * timeout.as_nanos() as u64 {
                // ... and where that does not help, save the input and end the process.
                let input = current.input.lock().map(|i| i.clone()).unwrap_or_default();
                let path = save(&dir, "hang", &input);
                eprintln!(
                    "softex-fuzz: an input took more than {:.1} s of CPU time (a hang) and did not stop when \
                     cancelled; saved as {}",
                    2.0 * timeout.as_secs_f64(),
                    path.display()
                );
                std::process::exit(3);
            }
        }
    });
}

/// One mutation of `data` (in place), drawing from `rng`, the pool (splicing) and the
/// target's dictionary.
fn mutate(rng: &mut fastrand::Rng, data: &mut Vec<u8>, pool: &[Vec<u8>], target: Target) {
    let words = target.dictionary();
    let len = data.len();
    match rng.u32(0..10) {
        0 if len > 0 => {
            let i = rng.usize(0..len);
            data[i] ^= 1 << rng.u32(0..8);
        }
        1 if len > 0 => {
            let i = rng.usize(0..len);
            let any = rng.u8(..);
            data[i] = *rng
                .choice(&[0u8, 0xff, 0x7f, 0x80, b'\n', b'"', b'[', b'0', b'9', b'-', b'.', b'e', any])
                .unwrap_or(&0);
        }
        2 => {
            let i = rng.usize(0..=len);
            let n = rng.usize(1..=8);
            let bytes: Vec<u8> = (0..n).map(|_| rng.u8(..)).collect();
            data.splice(i..i, bytes);
        }
        3 if len > 0 => {
            let i = rng.usize(0..len);
            let n = rng.usize(1..=16.min(len - i));
            data.drain(i..i + n);
        }
        4 if len > 0 => {
            // Repeat a chunk: nesting, long lines, many keys.
            let i = rng.usize(0..len);
            let n = rng.usize(1..=32.min(len - i));
            let chunk = data[i..i + n].to_vec();
            let times = if rng.u32(0..4) == 0 { rng.usize(1..=256) } else { rng.usize(1..=4) };
            let at = rng.usize(0..=len);
            let rep: Vec<u8> = chunk.iter().copied().cycle().take(n * times).collect();
            data.splice(at..at, rep);
        }
        5 if !pool.is_empty() => {
            let other = &pool[rng.usize(0..pool.len())];
            let a = rng.usize(0..=len);
            let b = rng.usize(0..=other.len());
            data.truncate(a);
            data.extend_from_slice(&other[b..]);
        }
        6 | 7 if !words.is_empty() => {
            let w = words[rng.usize(0..words.len())].as_bytes();
            let i = rng.usize(0..=len);
            if rng.bool() || len == 0 {
                data.splice(i..i, w.iter().copied());
            } else {
                // Overwrite what is there (a number, a name) with the word.
                let n = rng.usize(1..=8.min(len - i.min(len - 1)));
                let i = i.min(len - 1);
                data.splice(i..(i + n).min(len), w.iter().copied());
            }
        }
        8 if len > 0 => data.truncate(rng.usize(0..len)),
        _ => {
            let i = rng.usize(0..=len);
            data.insert(i, rng.u8(..));
        }
    }
}

/// Run `target` under `config`; panics are caught and saved, a hang or an abort ends the
/// process (see [`Config`]).
pub fn campaign(target: Target, config: &Config) -> Report {
    let dir = config.artifacts.join(target.name());
    let epoch = Instant::now();
    let current = Arc::new(Current {
        started: AtomicU64::new(0),
        hung: AtomicBool::new(false),
        input: Mutex::new(Vec::new()),
    });
    let done = Arc::new(AtomicBool::new(false));
    watchdog(current.clone(), epoch, config.timeout, dir.clone(), done.clone());
    abort::install(&dir.join("abort-last-input"));
    let _ = std::fs::create_dir_all(&dir);

    let mut rng = fastrand::Rng::with_seed(config.seed ^ hash(target.name().as_bytes()));
    let mut pool = load_corpus(&config.corpus, target);
    let seeds = pool.len();
    let mut seen = HashSet::new();
    let mut report = Report::default();
    let mut failed_messages = HashSet::new();
    let mut last_progress = Instant::now();
    let max_len = target.max_len();
    let mut input = Vec::new();
    // Panics are reported once each, below, with the location the hook records.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|info| {
        if let Ok(mut l) = LOCATION.lock() {
            *l = info.location().map(|l| l.to_string()).unwrap_or_default();
        }
    }));
    while report.runs < config.runs && epoch.elapsed() < config.time {
        // The corpus once as it is, then mutants (sometimes of nothing: fresh random bytes).
        let i = report.runs as usize;
        if i < seeds {
            input.clone_from(&pool[i]);
        } else if pool.is_empty() || rng.u32(0..64) == 0 {
            input.clear();
            input.extend((0..rng.usize(0..256)).map(|_| rng.u8(..)));
        } else {
            input.clone_from(&pool[rng.usize(0..pool.len())]);
            for _ in 0..1 + rng.u32(0..4).saturating_sub(1) + u32::from(rng.u32(0..4) == 0) * 4 {
                mutate(&mut rng, &mut input, &pool, target);
            }
            input.truncate(max_len);
        }
        if let Ok(mut c) = current.input.lock() {
            c.clone_from(&input);
        }
        abort::set(&input);
        crate::CANCEL.store(false, Ordering::SeqCst);
        current.hung.store(false, Ordering::SeqCst);
        let cpu0 = cpu_nanos(epoch);
        current.started.store(cpu_nanos(epoch).max(1), Ordering::SeqCst);
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| target.run(&input, config.limits)));
        current.started.store(0, Ordering::SeqCst);
        let took = (cpu_nanos(epoch) - cpu0) as f64 * 1e-9;
        report.slowest = report.slowest.max(took);
        // Slow inputs (a quarter of the timeout) are kept for a look, a few of them.
        if took > config.timeout.as_secs_f64() / 4.0 && report.slow.len() < 16 {
            report.slow.push((save(&dir, "slow", &input), took));
        }
        report.runs += 1;
        let result = if current.hung.load(Ordering::SeqCst) {
            Err(Box::new(format!(
                "hang: more than {:.1} s of CPU time (cancelled)",
                config.timeout.as_secs_f64()
            )) as Box<dyn std::any::Any + Send>)
        } else {
            result
        };
        match result {
            Ok(outcome) => {
                if seen.insert(outcome) && i >= seeds {
                    if pool.len() < 4096 {
                        pool.push(input.clone());
                    } else {
                        let j = rng.usize(0..pool.len());
                        pool[j].clone_from(&input);
                    }
                }
            }
            Err(payload) => {
                let msg = payload
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| payload.downcast_ref::<&str>().map(|s| (*s).to_string()))
                    .unwrap_or_else(|| "(a panic without a message)".into());
                let hang = msg.starts_with("hang:");
                let msg = if hang {
                    msg
                } else {
                    format!("{msg} (at {})", LOCATION.lock().map(|l| l.clone()).unwrap_or_default())
                };
                // One saved input per place and kind of message (numbers and names dropped).
                let key = crate::class("", &msg);
                let key = format!("{key} {}", LOCATION.lock().map(|l| l.clone()).unwrap_or_default());
                if failed_messages.insert(key) {
                    let path = save(&dir, if hang { "hang" } else { "crash" }, &input);
                    eprintln!("softex-fuzz: {}: {msg}\n  input saved as {}", target.name(), path.display());
                    report.failures.push((path, msg));
                }
            }
        }
        if !config.progress.is_zero() && last_progress.elapsed() >= config.progress {
            last_progress = Instant::now();
            eprintln!(
                "softex-fuzz: {}: {} runs, {:.0}/s, {} outcomes, pool {}, slowest {:.3} s, {} failures",
                target.name(),
                report.runs,
                report.runs as f64 / epoch.elapsed().as_secs_f64(),
                seen.len(),
                pool.len(),
                report.slowest,
                report.failures.len()
            );
        }
    }
    std::panic::set_hook(hook);
    done.store(true, Ordering::SeqCst);
    report.seconds = epoch.elapsed().as_secs_f64();
    report.outcomes = seen.len();
    report.pool = pool.len();
    report
}

/// Run each of `files` once on `target` (no catching: a failure shows as it would in softex).
/// The outcome classes.
#[must_use]
pub fn replay(target: Target, files: &[PathBuf], limits: Limits) -> Vec<String> {
    files
        .iter()
        .map(|f| {
            let data = std::fs::read(f).unwrap_or_else(|e| panic!("cannot read {}: {e}", f.display()));
            target.run(&data, limits)
        })
        .collect()
}
