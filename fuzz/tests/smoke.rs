//! The bounded fuzz run of `cargo test` (and so of scripts/test.sh and CI): every target for a
//! fixed number of inputs from the committed corpus, with a fixed seed and [`Limits::SMOKE`]; no input may panic, hang (more
//! than 2 s of CPU time; the watchdog ends the process) or abort. docs/fuzzing.md has the long
//! campaigns.
//!
//! Each target runs a fixed number of inputs (about 8 s here; `SOFTEX_FUZZ_SCALE` multiplies
//! them), at most `SOFTEX_FUZZ_SECONDS` (default 60) each; `SOFTEX_FUZZ_SEED` (default 18) is
//! the seed.

use std::path::PathBuf;
use std::time::Duration;

use softex_fuzz::engine::{campaign, load_corpus, Config};
use softex_fuzz::{Limits, Target};

fn env<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

#[test]
fn every_target_survives_a_bounded_run() {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let config = Config {
        runs: u64::MAX,
        time: Duration::from_secs_f64(env("SOFTEX_FUZZ_SECONDS", 60.0)),
        seed: env("SOFTEX_FUZZ_SEED", 18),
        timeout: Duration::from_secs(2),
        limits: Limits::SMOKE,
        corpus: here.join("corpus"),
        artifacts: PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-artifacts"),
        progress: Duration::ZERO,
    };
    let mut failures = Vec::new();
    for target in Target::ALL {
        let seeds = load_corpus(&config.corpus, target).len();
        assert!(seeds > 0, "fuzz/corpus/{} is empty", target.name());
        // A fixed number of runs a target (about 8 s each here), so that the run is the same
        // on every machine; the time is only a safety bound.
        let runs = match target {
            Target::SceneToml => 12_000,
            Target::SceneJson => 200_000,
            Target::Fhc | Target::EvalLines => 300_000,
            Target::Texture => 6_000,
            Target::Render => 8_000,
        };
        let scale = env("SOFTEX_FUZZ_SCALE", 1.0);
        let config = Config { runs: (runs as f64 * scale) as u64, ..config.clone() };
        let r = campaign(target, &config);
        eprintln!(
            "{:<11} {:>8} runs in {:.1} s ({:.0}/s), {} outcomes, slowest {:.3} s, {} failures",
            target.name(),
            r.runs,
            r.seconds,
            r.rate(),
            r.outcomes,
            r.slowest,
            r.failures.len()
        );
        // The whole corpus ran, and some mutants after it.
        assert!(r.runs > seeds as u64, "{}: only {} runs", target.name(), r.runs);
        failures.extend(
            r.failures.into_iter().map(|(p, m)| format!("{}: {m} (input: {})", target.name(), p.display())),
        );
    }
    assert!(failures.is_empty(), "fuzz failures (seed {}):\n{}", config.seed, failures.join("\n"));
}
