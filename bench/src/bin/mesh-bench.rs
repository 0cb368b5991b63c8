//! `mesh-bench`: times the polygonizer end to end on one scene, for `bench/mesh.py`.
//!
//! The lattice is the peers' lattice: `res` points per axis over the unit cube, spacing
//! `h = 1/(res − 1)`, points at `i·h`. softex lays its lattice over the clip box
//! ([`PolygonizeOptions::bounds`], intersected with the field's support grown by one cell) with
//! the box's inner corners centred in it, so the clip box given here is the lattice-aligned box
//! `[a·h − ε, b·h + ε]³` with `a = ⌊min/h⌋`, `b = ⌈max/h⌉` per axis (`min`, `max`: the field's
//! support; clamped to `0..=res − 1`; `ε = 1e-6·h` so that rounding cannot drop a cell). Its
//! lattice corners are then exactly the peers' points `i·h` with `a ≤ i ≤ b` (up to rounding in
//! the last bit), and it holds the whole support, so nothing is clipped: the peers' extra points
//! outside it have `F = 0`.
//!
//! Timed, end to end ("keys in, indexed mesh with normals and `<f,h,c>` out"): `Model::field`
//! (compiling the keys) then `polygonize_into` a reused [`Mesh`], in a rayon pool of
//! `--threads` threads; `--warmup` untimed runs, then `--reps` timed ones, medians reported
//! (`polygonize_into` alone too, and the CPU time the process's threads got in each run).
//!
//! Prints one JSON object: timings, triangles/s, the [`PolygonizeStats`], the largest
//! `|F(v) − magic|` over the vertices (f64 field at the f32 positions) and the largest
//! first-order distance to the surface it implies, `|F(v) − magic| / |∇F(v)|` in cells (with
//! the vertex where that occurs), the surface area, and
//! a hash of the mesh (identical for every thread count). `--dump-mesh PREFIX` writes
//! `PREFIX.pos.f32` (x, y, z per vertex) and `PREFIX.tri.u32` (three indices per triangle),
//! little-endian.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use glam::DVec3;
use rayon::prelude::*;
use serde_json::json;
use softex::{polygonize_into, Aabb, Mesh, PolygonizeOptions, PolygonizeStats, Scene};

#[derive(Parser, Debug)]
#[command(about = "Time the softex polygonizer on one scene; prints JSON")]
struct Args {
    /// Scene file (TOML).
    #[arg(long)]
    scene: PathBuf,
    /// Lattice points per axis over [0, 1]³ (cell = 1/(res − 1)).
    #[arg(long, default_value_t = 129)]
    res: usize,
    /// Threads in the rayon pool.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Timed repetitions (median reported).
    #[arg(long, default_value_t = 7)]
    reps: usize,
    /// Untimed warm-up runs before the timed ones.
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    /// Write the mesh to PREFIX.pos.f32 and PREFIX.tri.u32.
    #[arg(long)]
    dump_mesh: Option<PathBuf>,
}

/// CPU time this process's threads have run so far, in seconds (the sum of the first field
/// of `/proc/self/task/*/schedstat`, in ns; `NaN` where that is unavailable). Shows how much
/// of a wall-clock run the threads actually had a core, on a shared machine.
fn cpu_time() -> f64 {
    let Ok(tasks) = fs::read_dir("/proc/self/task") else { return f64::NAN };
    let mut ns = 0u64;
    for t in tasks.flatten() {
        let Ok(s) = fs::read_to_string(t.path().join("schedstat")) else { return f64::NAN };
        let Some(Ok(v)) = s.split_whitespace().next().map(str::parse::<u64>) else { return f64::NAN };
        ns += v;
    }
    ns as f64 * 1e-9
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

/// The lattice-aligned clip box holding `support`, for lattice spacing `h` over [0, 1]³ with
/// `res` points per axis (see the module docs).
fn aligned_bounds(support: &Aabb, h: f64, res: usize) -> Aabb {
    let eps = 1e-6 * h;
    let top = (res - 1) as f64;
    let mut min = DVec3::ZERO;
    let mut max = DVec3::ZERO;
    for a in 0..3 {
        let mut lo = (support.min[a] / h).floor().clamp(0.0, top);
        // The box must stay inside the support grown by one cell, or the intersection moves
        // its edge off the lattice; give up the sliver (F ≈ 0 there) instead.
        if lo * h - eps < support.min[a] - h + eps {
            lo += 1.0;
        }
        let mut hi = (support.max[a] / h).ceil().clamp(0.0, top);
        if hi * h + eps > support.max[a] + h - eps {
            hi -= 1.0;
        }
        min[a] = lo * h - eps;
        max[a] = hi * h + eps;
    }
    Aabb::new(min, max)
}

/// FNV-1a over the positions' bits and the triangles.
fn mesh_hash(mesh: &Mesh) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |x: u32| {
        for b in x.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for p in &mesh.positions {
        p.iter().for_each(|c| eat(c.to_bits()));
    }
    for t in &mesh.triangles {
        t.iter().for_each(|&i| eat(i));
    }
    h
}

fn to_d(p: [f32; 3]) -> DVec3 {
    DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

fn area(mesh: &Mesh) -> f64 {
    let p = |i: u32| to_d(mesh.positions[i as usize]);
    mesh.triangles.iter().map(|t| 0.5 * (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0])).length()).sum()
}

fn dump(mesh: &Mesh, prefix: &Path) -> Result<()> {
    let write = |suffix: &str, words: &mut dyn Iterator<Item = [u8; 4]>| -> Result<()> {
        let path = PathBuf::from(format!("{}.{suffix}", prefix.display()));
        let file = fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        for b in words {
            w.write_all(&b)?;
        }
        w.flush()?;
        Ok(())
    };
    write("pos.f32", &mut mesh.positions.iter().flatten().map(|c| c.to_le_bytes()))?;
    write("tri.u32", &mut mesh.triangles.iter().flatten().map(|i| i.to_le_bytes()))?;
    Ok(())
}

fn stats_json(s: &PolygonizeStats) -> serde_json::Value {
    json!({
        "cell": s.cell,
        "vertices": s.vertices,
        "triangles": s.triangles,
        "components": s.components,
        "cells_visited": s.cells_visited,
        "surface_cells": s.surface_cells,
        "bricks": s.bricks,
        "corner_evaluations": s.corner_evaluations,
        "vertex_evaluations": s.vertex_evaluations,
        "seeds": s.seeds,
        "search_seeds": s.search_seeds,
    })
}

fn main() -> Result<()> {
    let args = Args::parse();
    if args.res < 2 {
        bail!("--res must be at least 2");
    }
    let src = fs::read_to_string(&args.scene).with_context(|| format!("reading {}", args.scene.display()))?;
    let scene =
        Scene::from_toml_str(&src, &args.scene.display().to_string()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let h = 1.0 / (args.res - 1) as f64;
    let bounds = aligned_bounds(&scene.model.field().bounds(), h, args.res);
    let opts = PolygonizeOptions::DEFAULT.with_cell(h).with_bounds(bounds);

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("building the thread pool")?;
    let mut mesh = Mesh::default();
    let (total, poly, cpu, stats) = pool.install(|| -> Result<_> {
        let mut total = Vec::new();
        let mut poly = Vec::new();
        let mut cpu = Vec::new();
        let mut stats = PolygonizeStats::default();
        for rep in 0..args.warmup + args.reps.max(1) {
            let c0 = cpu_time();
            let t0 = Instant::now();
            let field = scene.model.field();
            let t1 = Instant::now();
            stats = polygonize_into(&field, &opts, &mut mesh).context("polygonize")?;
            let t2 = Instant::now();
            let c2 = cpu_time();
            if rep >= args.warmup {
                cpu.push(c2 - c0);
                total.push((t2 - t0).as_secs_f64());
                poly.push((t2 - t1).as_secs_f64());
            }
        }
        Ok((total, poly, cpu, stats))
    })?;

    // Checks (untimed): vertices on the surface, lattice, area, hash.
    let field = scene.model.field();
    let magic = field.magic();
    // Per vertex: |F − magic| and the distance to the surface it implies, |F − magic| / |∇F|,
    // in cells; the largest of each, and the vertex with the largest distance.
    let (max_residual, (max_distance, worst)) = mesh
        .positions
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let (f, g) = field.value_gradient(to_d(*p));
            let r = (f - magic).abs();
            (r, (r / g.length().max(1e-300) / h, i))
        })
        .reduce(|| (0.0, (0.0, usize::MAX)), |a, b| (a.0.max(b.0), if b.1 .0 > a.1 .0 { b.1 } else { a.1 }));
    let worst = mesh.positions.get(worst).map(|&p| {
        let (f, g) = field.value_gradient(to_d(p));
        json!({ "position": p, "f": f, "gradient_norm": g.length() })
    });
    let max_normal_error = mesh.normals.iter().map(|n| (to_d(*n).length() - 1.0).abs()).fold(0.0, f64::max);
    if let Some(prefix) = &args.dump_mesh {
        dump(&mesh, prefix)?;
    }

    let m = median(&total);
    let out = json!({
        "scene": args.scene.display().to_string(),
        "keys": field.key_count(),
        "threads": args.threads,
        "res": args.res,
        "cell": h,
        "bounds": [bounds.min.to_array(), bounds.max.to_array()],
        "reps": args.reps,
        "warmup": args.warmup,
        "median_s": m,
        "times_s": total,
        "polygonize_median_s": median(&poly),
        "cpu_median_s": median(&cpu),
        "cpu_times_s": cpu,
        "polygonize_times_s": poly,
        "triangles_per_s": stats.triangles as f64 / m,
        "stats": stats_json(&stats),
        "has_normals": mesh.normals.len() == mesh.positions.len(),
        "has_fhc": mesh.fhc.len() == mesh.positions.len(),
        "max_abs_f_minus_magic": max_residual,
        "max_distance_to_surface_cells": max_distance,
        "worst_vertex": worst,
        "max_normal_length_error": max_normal_error,
        "area": area(&mesh),
        "mesh_hash": format!("{:016x}", mesh_hash(&mesh)),
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
