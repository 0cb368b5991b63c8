//! `field-bench`: times field evaluation of one scene, for `bench/field.py`.
//!
//! Workloads, each run in a rayon pool of `--threads` threads: `Field::sample_grid` over the
//! `res³` lattice spanning the unit cube (origin 0, spacing 1/(res − 1)), `Field::values` over
//! the near-surface points, and `Field::value_brute_force` per point (in parallel over the same
//! pool) on subsamples: every `--brute-stride`-th lattice point along each axis, and the first
//! `--brute-points` points. Each indexed workload is run `--warmup` times and then `--reps`
//! times; brute force `--brute-reps` times (no warm-up: the pool and caches are warm by then).
//! Medians are reported.
//!
//! Prints one JSON object: timings, samples/s and checksums (sums in index order, so they are
//! identical for every thread count; brute-force vs indexed maximum differences), and the mean
//! number of keys the index offers per point.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use glam::DVec3;
use rayon::prelude::*;
use serde_json::json;
use softex::{GridSpec, Scene};

#[derive(Parser, Debug)]
#[command(about = "Time softex field evaluation on one scene; prints JSON")]
struct Args {
    /// Scene file (TOML).
    #[arg(long)]
    scene: PathBuf,
    /// Lattice points per axis over [0, 1]³.
    #[arg(long, default_value_t = 256)]
    res: usize,
    /// Points: little-endian f64 triples (x, y, z).
    #[arg(long)]
    points: PathBuf,
    /// Threads in the rayon pool.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Timed repetitions (median reported).
    #[arg(long, default_value_t = 5)]
    reps: usize,
    /// Untimed warm-up runs before the timed ones.
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    /// Brute force: every this-many-th lattice point along each axis (5 on 256³: 52³ points,
    /// exactly on the benchmark lattice).
    #[arg(long, default_value_t = 5)]
    brute_stride: usize,
    /// Brute force: the first this-many points.
    #[arg(long, default_value_t = 100_000)]
    brute_points: usize,
    /// Timed brute-force repetitions (median reported).
    #[arg(long, default_value_t = 3)]
    brute_reps: usize,
    /// Write the grid values here (little-endian f64, x fastest).
    #[arg(long)]
    dump_grid: Option<PathBuf>,
    /// Write the point values here (little-endian f64).
    #[arg(long)]
    dump_points: Option<PathBuf>,
}

/// Run `f` `warmup` times untimed, then `reps` times timed; the times in seconds.
fn measure(warmup: usize, reps: usize, mut f: impl FnMut()) -> Vec<f64> {
    for _ in 0..warmup {
        f();
    }
    (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect()
}

fn median(times: &[f64]) -> f64 {
    let mut t = times.to_vec();
    t.sort_by(f64::total_cmp);
    let n = t.len();
    if n % 2 == 1 {
        t[n / 2]
    } else {
        0.5 * (t[n / 2 - 1] + t[n / 2])
    }
}

fn report(samples: usize, times: &[f64]) -> serde_json::Value {
    let m = median(times);
    json!({
        "samples": samples,
        "median_s": m,
        "times_s": times,
        "samples_per_s": samples as f64 / m,
    })
}

fn read_points(path: &Path) -> Result<Vec<DVec3>> {
    let bytes = fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    if bytes.len() % 24 != 0 {
        bail!("{}: {} bytes is not a whole number of f64 triples", path.display(), bytes.len());
    }
    let f = |b: &[u8]| f64::from_le_bytes(b.try_into().expect("8 bytes"));
    Ok(bytes.chunks_exact(24).map(|c| DVec3::new(f(&c[0..8]), f(&c[8..16]), f(&c[16..24]))).collect())
}

fn write_f64s(path: &Path, values: &[f64]) -> Result<()> {
    let file = fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    for v in values {
        w.write_all(&v.to_le_bytes())?;
    }
    w.flush()?;
    Ok(())
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

fn main() -> Result<()> {
    let args = Args::parse();
    if args.res < 2 {
        bail!("--res must be at least 2");
    }
    let src = fs::read_to_string(&args.scene).with_context(|| format!("reading {}", args.scene.display()))?;
    let scene =
        Scene::from_toml_str(&src, &args.scene.display().to_string()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let points = read_points(&args.points)?;

    let t = Instant::now();
    let field = scene.model.field();
    let compile_s = t.elapsed().as_secs_f64();

    let n = args.res;
    let grid = GridSpec { origin: DVec3::ZERO, spacing: DVec3::splat(1.0 / (n - 1) as f64), dims: [n; 3] };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("building the thread pool")?;

    // Brute-force subsamples: lattice points (i, j, k) with every index a multiple of the
    // stride, and the first points.
    let stride = args.brute_stride.max(1);
    let sub: Vec<usize> = (0..n).step_by(stride).collect();
    let mut brute_lattice = Vec::with_capacity(sub.len().pow(3));
    let mut brute_lattice_index = Vec::with_capacity(sub.len().pow(3));
    for &k in &sub {
        for &j in &sub {
            for &i in &sub {
                brute_lattice.push(grid.point(i, j, k));
                brute_lattice_index.push(i + n * (j + n * k));
            }
        }
    }
    let brute_pts = &points[..args.brute_points.min(points.len())];

    let mut grid_out = vec![0.0; grid.len()];
    let mut pts_out = vec![0.0; points.len()];
    let mut brute_grid_out = vec![0.0; brute_lattice.len()];
    let mut brute_pts_out = vec![0.0; brute_pts.len()];

    let (grid_t, pts_t, brute_grid_t, brute_pts_t) = pool.install(|| {
        let grid_t = measure(args.warmup, args.reps, || field.sample_grid(&grid, &mut grid_out));
        let pts_t = measure(args.warmup, args.reps, || field.values(&points, &mut pts_out));
        let brute = |pts: &[DVec3], out: &mut [f64]| {
            out.par_chunks_mut(1024).zip(pts.par_chunks(1024)).for_each(|(o, p)| {
                for (o, p) in o.iter_mut().zip(p) {
                    *o = field.value_brute_force(*p);
                }
            });
        };
        let brute_grid_t = measure(0, args.brute_reps, || brute(&brute_lattice, &mut brute_grid_out));
        let brute_pts_t = measure(0, args.brute_reps, || brute(brute_pts, &mut brute_pts_out));
        (grid_t, pts_t, brute_grid_t, brute_pts_t)
    });

    // Index efficiency: keys tested per point (untimed).
    let candidates: usize = points.iter().map(|p| field.index().candidates(*p).len()).sum();
    let grid_at_brute: Vec<f64> = brute_lattice_index.iter().map(|&i| grid_out[i]).collect();
    let checksums = json!({
        "grid_sum": grid_out.iter().sum::<f64>(),
        "points_sum": pts_out.iter().sum::<f64>(),
        "brute_grid_max_abs_diff": max_abs_diff(&grid_at_brute, &brute_grid_out),
        "brute_points_max_abs_diff": max_abs_diff(&pts_out[..brute_pts.len()], &brute_pts_out),
    });
    if let Some(p) = &args.dump_grid {
        write_f64s(p, &grid_out)?;
    }
    if let Some(p) = &args.dump_points {
        write_f64s(p, &pts_out)?;
    }

    let out = json!({
        "scene": args.scene.display().to_string(),
        "keys": field.key_count(),
        "threads": args.threads,
        "res": n,
        "reps": args.reps,
        "warmup": args.warmup,
        "field_compile_s": compile_s,
        "mean_candidates_per_point": candidates as f64 / points.len().max(1) as f64,
        "grid": report(grid.len(), &grid_t),
        "points": report(points.len(), &pts_t),
        "brute_grid": report(brute_lattice.len(), &brute_grid_t),
        "brute_points": report(brute_pts.len(), &brute_pts_t),
        "checksums": checksums,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
