//! `softex-fuzz`: run softex's fuzz targets (docs/fuzzing.md).
//!
//! ```text
//! softex-fuzz [TARGET ...] [--runs N] [--seconds S] [--seed N] [--timeout S] [--known] [--moderate]
//!             [--corpus DIR] [--artifacts DIR] [--threads N]
//! softex-fuzz TARGET [--show] --replay FILE ...
//! ```
//!
//! Targets run one after the other (all when none is named); each prints one summary line. The
//! exit status is 0 when no input panicked, 1 when one did (its input is saved under the
//! artifacts folder), 3 on a hang (also saved), and the abort's when the process aborted.

use std::path::PathBuf;
use std::time::Duration;

use softex_fuzz::engine::{campaign, replay, Config};
use softex_fuzz::{Limits, Target};

fn usage() -> ! {
    let names: Vec<&str> = Target::ALL.iter().map(|t| t.name()).collect();
    eprintln!(
        "usage: softex-fuzz [TARGET ...] [--runs N] [--seconds S] [--seed N] [--timeout S] [--known] [--moderate] \
         [--corpus DIR] [--artifacts DIR] [--threads N]\n       softex-fuzz TARGET [--show] --replay FILE ...\n\
         targets: {}",
        names.join(", ")
    );
    std::process::exit(2)
}

fn value<T: std::str::FromStr>(args: &mut impl Iterator<Item = String>, flag: &str) -> T {
    let v = args.next().unwrap_or_else(|| {
        eprintln!("softex-fuzz: {flag} needs a value");
        usage()
    });
    v.parse().unwrap_or_else(|_| {
        eprintln!("softex-fuzz: {flag}: `{v}` is not a valid value");
        usage()
    })
}

fn main() {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut config = Config {
        runs: u64::MAX,
        time: Duration::from_secs(60),
        seed: std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs()),
        timeout: Duration::from_secs(2),
        limits: Limits::DEFAULT,
        corpus: here.join("corpus"),
        artifacts: here.join("artifacts"),
        progress: Duration::from_secs(30),
    };
    let mut targets = Vec::new();
    let mut replays = Vec::new();
    let mut threads = 1;
    let mut show = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => config.runs = value(&mut args, "--runs"),
            "--seconds" => config.time = Duration::from_secs_f64(value(&mut args, "--seconds")),
            "--seed" => config.seed = value(&mut args, "--seed"),
            "--timeout" => config.timeout = Duration::from_secs_f64(value(&mut args, "--timeout")),
            "--known" => config.limits.known = true,
            "--moderate" => config.limits.moderate = true,
            "--corpus" => config.corpus = value(&mut args, "--corpus"),
            "--artifacts" => config.artifacts = value(&mut args, "--artifacts"),
            "--threads" => threads = value(&mut args, "--threads"),
            "--show" => show = true,
            "--replay" => replays.extend(args.by_ref().map(PathBuf::from)),
            "-h" | "--help" => usage(),
            name => match Target::from_name(name) {
                Some(t) => targets.push(t),
                None => {
                    eprintln!("softex-fuzz: unknown target or option `{name}`");
                    usage()
                }
            },
        }
    }
    // The renderers' parallel loops on `threads` threads (one by default: a campaign is one
    // core's work, and a shared machine keeps the other).
    let _ = rayon::ThreadPoolBuilder::new().num_threads(threads).build_global();
    if !replays.is_empty() {
        let [target] = targets[..] else {
            eprintln!("softex-fuzz: --replay needs exactly one target");
            usage()
        };
        if show {
            for file in &replays {
                let data = std::fs::read(file).unwrap_or_default();
                println!("{}:\n{}", file.display(), target.show(&data, config.limits));
            }
        }
        for (file, outcome) in replays.iter().zip(replay(target, &replays, config.limits)) {
            println!("{}: {outcome}", file.display());
        }
        return;
    }
    if targets.is_empty() {
        targets = Target::ALL.to_vec();
    }
    println!(
        "seed {}, {} s and at most {} runs a target, timeout {} s, known-bug ranges {}",
        config.seed,
        config.time.as_secs_f64(),
        config.runs,
        config.timeout.as_secs_f64(),
        if config.limits.known { "included" } else { "left out" }
    );
    let mut failed = false;
    for target in targets {
        let r = campaign(target, &config);
        println!(
            "{:<11} {:>9} runs {:>8.1} s {:>8.0}/s  slowest {:.3} s  {} outcomes  {} failures",
            target.name(),
            r.runs,
            r.seconds,
            r.rate(),
            r.slowest,
            r.outcomes,
            r.failures.len()
        );
        for (path, secs) in &r.slow {
            println!("  slow ({secs:.2} s): {}", path.display());
        }
        for (path, msg) in &r.failures {
            println!("  {}: {}", path.display(), msg.lines().next().unwrap_or(""));
        }
        failed |= !r.failures.is_empty();
    }
    std::process::exit(i32::from(failed));
}
