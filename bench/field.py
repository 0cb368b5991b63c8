#!/usr/bin/env python3
"""Field-evaluation benchmark: softex (Rust, `field-bench`) side by side with numpy.

Run through `bench/run-field.sh`, which makes the venv and builds the binary first.

Scenes (issue text): 20, 200 and 2000 keys, positions uniform in [0.2, 0.8]^3, radius
R = 0.2, 0.1, 0.05, Wyvill kernel, strength 1, magic 0.5.

Random draws, reproducible: each scene has its own generator `np.random.default_rng(1)`,
drawn in this order:
  1. positions = rng.uniform(0.2, 0.8, size=(n, 3))   (key 0's x, y, z, then key 1's, ...)
  2. edge      = rng.integers(0, n_crossing_edges, size=N_POINTS)
  3. jitter    = rng.uniform(-h/2, h/2, size=(N_POINTS, 3))
(so the 20-key scene's keys are the first 20 keys of the 200-key scene, and so on).

Near-surface points: the lattice edges of the 256^3 grid (spacing h = 1/255, along x, y and
z, in that order, each in C order of its start point) whose ends lie on opposite sides of
F = 0.5 (F > 0.5 at one end, not at the other) are listed, with F taken from the numpy grid
evaluation. N_POINTS edges are drawn uniformly with replacement (2.); each point is the
edge's linear-interpolation root of F - 0.5, moved by a uniform jitter of +-h/2 per axis (3.).
Using edges along all three axes makes the density close to uniform over the surface area.

Timings: every workload is run once as a warm-up and then REPS times; the median is
reported. numpy (bench/softexbench/numpy_field.py) runs in this process, single-threaded:
its elementwise ufuncs, sorting and indexing do not use threads (BLAS thread settings such as
OPENBLAS_NUM_THREADS play no part, as no BLAS routine is called). The Rust binary runs as a
subprocess, with 1 and then 2 threads, one at a time.

BENCH_SMOKE=1: the 20-key scene only, one repetition of each (figures to
bench/out/smoke/BENCHMARKS.md).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from softexbench import env, report, scenes
from softexbench.machine import Run
from softexbench.numpy_field import numpy_grid, numpy_points
from softexbench.timing import timed

BIN = env.RELEASE / "field-bench"
SCENES = env.smoke_subset(scenes.SCENES)
RES = 256  # grid points per axis over [0, 1]^3
N_POINTS = 1_000_000
REPS = env.reps("FIELD_BENCH_REPS", 7)  # Rust repetitions (median)
NP_REPS = env.reps("FIELD_BENCH_NP_REPS", 5)  # numpy repetitions (median)
THREADS = [1, 2]
TOL = 1e-9
TARGET_RATE = 200e6  # samples/s, 2 threads, 2000-key scene
TARGET_RATIO = 20.0  # softex 2 threads / numpy, 2000-key scene
TARGET_KEYS = 2000


# ---------------------------------------------------------------------------------------------
# Near-surface points
# ---------------------------------------------------------------------------------------------


def crossing_edges(grid: np.ndarray, magic: float):
    """Start index (k, j, i) and axis of every lattice edge crossing F = magic."""
    inside = grid > magic
    starts, axes = [], []
    # grid is indexed [k, j, i]: x is the last axis.
    for axis, np_axis in ((0, 2), (1, 1), (2, 0)):
        n = inside.shape[np_axis]
        a = np.take(inside, range(n - 1), axis=np_axis)
        b = np.take(inside, range(1, n), axis=np_axis)
        kji = np.stack(np.nonzero(a != b), axis=1)
        starts.append(kji)
        axes.append(np.full(len(kji), axis, dtype=np.int64))
    return np.concatenate(starts), np.concatenate(axes)


def near_surface_points(grid, magic, rng, h, count):
    starts, axes = crossing_edges(grid, magic)
    pick = rng.integers(0, len(starts), size=count)
    kji, axis = starts[pick], axes[pick]
    step = np.zeros_like(kji)
    # axis 0 (x) steps i, the last column of (k, j, i).
    step[np.arange(count), 2 - axis] = 1
    end = kji + step
    f0 = grid[kji[:, 0], kji[:, 1], kji[:, 2]]
    f1 = grid[end[:, 0], end[:, 1], end[:, 2]]
    s = (magic - f0) / (f1 - f0)
    ijk = kji[:, ::-1].astype(np.float64) + s[:, None] * step[:, ::-1]
    jitter = rng.uniform(-0.5 * h, 0.5 * h, size=(count, 3))
    pts = ijk * h + jitter
    return np.clip(pts, 0.0, 1.0), len(starts)


# ---------------------------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------------------------


def run_rust(scene_path, points_path, threads, dump=None):
    cmd = [str(BIN), "--scene", str(scene_path), "--res", str(RES), "--points", str(points_path)]
    cmd += ["--threads", str(threads), "--reps", str(REPS)]
    if dump:
        cmd += ["--dump-grid", str(dump[0]), "--dump-points", str(dump[1])]
    res = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(res.stdout)


def fmt_rate(r: float) -> str:
    return f"{r / 1e6:,.1f} M/s" if r >= 1e6 else f"{r / 1e6:.2f} M/s"


def main() -> int:
    if not BIN.exists():
        sys.exit(f"missing {BIN}: build it with `cargo build --release -p softex-bench`")
    env.OUT.mkdir(exist_ok=True)
    run = Run()
    rows, results, failures = [], [], []
    for nkeys, radius in SCENES:
        rows_, result, fails = bench_scene(nkeys, radius)
        rows += rows_
        results.append(result)
        failures += fails
        print(f"{nkeys} keys done ({run.elapsed():.0f} s)", file=sys.stderr)

    run.finish()
    report.save_results(env.OUT / "field-results.json", run, scenes=results)
    table = "\n".join(
        [
            "| scene | workload | softex 1 thread | softex 2 threads | brute force (2 threads) "
            "| numpy | softex 2 thr / numpy | target met? |",
            "| --- | --- | ---: | ---: | ---: | ---: | ---: | --- |",
            *rows,
        ]
    )
    report.conclude(run, table, failures)
    if failures:
        return 1
    path = report.write_section(
        "Field evaluation",
        section(table, run, results),
        "bench/run-field.sh",
        "about 1 minute on 2 cores, after the first build",
    )
    report.wrote(path, run)
    return 0


def bench_scene(nkeys, radius):
    """One scene: numpy and softex on the grid and the points, cross-checked: (table rows,
    the raw record, failed checks)."""
    h = 1.0 / (RES - 1)
    centers, rng = scenes.random_keys(nkeys)
    radii = np.full(nkeys, radius)
    scene_path = env.OUT / f"field-{nkeys}.toml"
    note = scenes.random_note(nkeys, radius) + " Written by bench/field.py."
    scene_path.write_text(scenes.wyvill_toml(centers, radius, note))

    grid = np.empty((RES, RES, RES))
    np_grid_s, np_grid_all, _ = timed(lambda: numpy_grid(centers, radii, RES, grid), NP_REPS)
    pts, n_edges = near_surface_points(grid, 0.5, rng, h, N_POINTS)
    points_path = env.OUT / f"field-{nkeys}-points.f64"
    pts.astype("<f8").tofile(points_path)
    np_pts_s, np_pts_all, pvals = timed(lambda: numpy_points(centers, radii, pts), NP_REPS)

    dump = (env.OUT / f"field-{nkeys}-grid.rust.f64", env.OUT / f"field-{nkeys}-points.rust.f64")
    rust = {t: run_rust(scene_path, points_path, t, dump if t == 1 else None) for t in THREADS}

    rgrid = np.fromfile(dump[0], dtype="<f8").reshape(RES, RES, RES)
    rpts = np.fromfile(dump[1], dtype="<f8")
    for p in dump:
        p.unlink()
    grid_diff = float(np.max(np.abs(rgrid - grid)))
    pts_diff = float(np.max(np.abs(rpts - pvals)))
    del rgrid
    check = {
        "grid_max_abs_diff": grid_diff,
        "points_max_abs_diff": pts_diff,
        "numpy_grid_sum": float(grid.sum()),
        "numpy_points_sum": float(pvals.sum()),
        "points_mean_abs_f_minus_magic": float(np.mean(np.abs(pvals - 0.5))),
        "crossing_edges": int(n_edges),
    }
    failures = []
    if not (grid_diff <= TOL and pts_diff <= TOL):
        failures.append(f"{nkeys} keys: numpy vs softex grid {grid_diff:.3e}, points {pts_diff:.3e}")
    r1, r2 = rust[1], rust[2]
    for key in ("grid_sum", "points_sum"):
        if r1["checksums"][key] != r2["checksums"][key]:
            failures.append(f"{nkeys} keys: {key} differs between 1 and 2 threads")
    for key in ("brute_grid_max_abs_diff", "brute_points_max_abs_diff"):
        if r1["checksums"][key] > TOL:
            failures.append(f"{nkeys} keys: {key} = {r1['checksums'][key]:.3e}")

    rows = []
    for work, np_s, n in (("grid 256³", np_grid_s, RES**3), ("near-surface points", np_pts_s, len(pts))):
        wk = "grid" if work.startswith("grid") else "points"
        np_rate = n / np_s
        s1, s2 = r1[wk]["samples_per_s"], r2[wk]["samples_per_s"]
        brute = r2[f"brute_{wk}"]["samples_per_s"]
        ratio = s2 / np_rate
        if nkeys == TARGET_KEYS:
            checks = (("< 200 M/s", s2 >= TARGET_RATE), ("< 20×", ratio >= TARGET_RATIO))
            misses = [x for x, ok in checks if not ok]
            met = "yes" if not misses else "no (" + ", ".join(misses) + ")"
        else:
            met = "n/a"
        rows.append(
            f"| {nkeys} keys, R = {radius} | {work} | {fmt_rate(s1)} | {fmt_rate(s2)} "
            f"| {fmt_rate(brute)} | {fmt_rate(np_rate)} | {ratio:.1f}× | {met} |"
        )
    result = {
        "keys": nkeys,
        "radius": radius,
        "numpy": {
            "grid_s": np_grid_s,
            "grid_all_s": np_grid_all,
            "points_s": np_pts_s,
            "points_all_s": np_pts_all,
        },
        "softex": {str(t): rust[t] for t in THREADS},
        "check": check,
    }
    return rows, result, failures


def section(table, run, results) -> str:
    facts, total_s = run.facts, run.total_s
    by_keys = {r["keys"]: r for r in results}
    notes = []
    for r in results:
        c = r["check"]
        notes.append(
            f"  - {r['keys']} keys: max |numpy − softex| = {c['grid_max_abs_diff']:.1e} (grid), "
            f"{c['points_max_abs_diff']:.1e} (points); mean |F − 0.5| at the points = "
            f"{c['points_mean_abs_f_minus_magic']:.3f}; keys offered by the index per point = "
            f"{r['softex']['1']['mean_candidates_per_point']:.1f}"
        )
    r2000 = by_keys.get(TARGET_KEYS)
    bf = r2000["softex"]["2"] if r2000 else None
    disturbed = (
        f"**Disturbed run:** other processes used {100 * facts['busy_frac']:.0f}% of the machine's CPU time "
        "while it ran, so these figures (the 2-thread ones above all) understate softex and numpy "
        "alike; rerun `bench/run-field.sh` on a quiet machine.\n\n"
        if run.disturbed
        else ""
    )
    text = f"""## Field evaluation

`bench/run-field.sh` (driver `bench/field.py`, Rust side `bench/src/bin/field-bench.rs`).

- Scenes: 20, 200 and 2000 keys, positions uniform in [0.2, 0.8]³ (`numpy.random.default_rng(1)`,
  a fresh generator per scene; draw order in `bench/field.py`), R = 0.2, 0.1, 0.05, Wyvill
  kernel, strength 1, magic 0.5. Written to `bench/out/field-N.toml`.
- Workloads: the dense 256³ lattice over the unit cube (origin 0, spacing 1/255;
  `Field::sample_grid`), and 1 M near-surface points (lattice edges crossing F = 0.5 drawn at
  random, the interpolated crossing jittered by ±h/2; `Field::values`).
- softex runs in a rayon pool of 1 or 2 threads (`ThreadPoolBuilder::num_threads`,
  `install`); brute force is `Field::value_brute_force` per point in the 2-thread pool, on a
  subsample (every 5th lattice point along each axis, 52³; the first 100 k points).
- numpy (float64, single-threaded, in the driver's process; the Rust binary is its child):
  the grid splats each key over its bounding box of lattice points with separable squared
  distances (keys visited in z-sorted order for locality; output buffer reused, as on the Rust
  side); the points are binned into x-columns and sorted by (column, x) with `argsort`, and
  each key is evaluated only against the points in the exact x-interval of its ball over each
  column it crosses (`searchsorted`, gather, scatter-add). Binning and sorting are timed.
- Figures: samples/s from the median of {REPS} runs (Rust) / {NP_REPS} runs (numpy), each
  after a warm-up. Target (issue): ≥ 200 M samples/s with 2 threads on the 2000-key scene and
  ≥ 20× numpy; it is stated for that scene only (n/a elsewhere).
- Cross-checks (the script fails if any is broken): numpy and softex agree to ≤ 1e-9 on every
  grid value and every point; 1 and 2 threads give identical checksums; brute force agrees
  with the indexed paths on its subsample.
{chr(10).join(notes)}
- Machine: {facts['cpu']}, `nproc` = {facts['nproc']}; {facts['rustc']}; Python
  {facts['python']}, numpy {facts['numpy']}. Run on {facts['date']}, {total_s:.0f} s in all;
  1-minute load average {facts['loadavg']} at the start, and other processes used
  {facts['other_cpu_s']:.1f} CPU-s of the {facts['available_cpu_s']:.0f} available during the run. The machine is
  a shared 2-vCPU VM: repeated runs vary by about ±20 % (memory bandwidth especially).

{disturbed}{table}
"""
    if bf:
        text += (
            f"\nsoftex field compile time (`Model::field`, 2000 keys): "
            f"{bf['field_compile_s'] * 1e3:.2f} ms.\n"
        )
    return text


if __name__ == "__main__":
    sys.exit(main())
