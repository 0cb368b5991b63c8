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
reported. numpy runs in this process, single-threaded: its elementwise ufuncs, sorting and
indexing do not use threads (BLAS thread settings such as OPENBLAS_NUM_THREADS play no
part, as no BLAS routine is called). The
Rust binary runs as a subprocess, with 1 and then 2 threads, one at a time.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT = HERE / "out"
BIN = ROOT / "target" / "release" / "field-bench"
BENCHMARKS = ROOT / "BENCHMARKS.md"

SCENES = [(20, 0.2), (200, 0.1), (2000, 0.05)]
RES = 256  # grid points per axis over [0, 1]^3
N_POINTS = 1_000_000
REPS = int(os.environ.get("FIELD_BENCH_REPS", "7"))  # Rust repetitions (median)
NP_REPS = int(os.environ.get("FIELD_BENCH_NP_REPS", "5"))  # numpy repetitions (median)
THREADS = [1, 2]
TOL = 1e-9
TARGET_RATE = 200e6  # samples/s, 2 threads, 2000-key scene
TARGET_RATIO = 20.0  # softex 2 threads / numpy, 2000-key scene
TARGET_KEYS = 2000

# Wyvill kernel in u = (d/R)^2: 1 - 22/9 u + 17/9 u^2 - 4/9 u^3 = (1 - u)^2 (1 - 4/9 u).
C1, C2, C3 = -22.0 / 9.0, 17.0 / 9.0, -4.0 / 9.0


# ---------------------------------------------------------------------------------------------
# Scenes and points
# ---------------------------------------------------------------------------------------------


def scene_toml(positions: np.ndarray, radius: float) -> str:
    lines = [
        f"# {len(positions)} random keys: positions uniform in [0.2, 0.8]^3 "
        f"(numpy default_rng(1)), R = {radius!r}. Written by bench/field.py.",
        "magic = 0.5",
        'kernel = "wyvill"',
        "",
    ]
    for x, y, z in positions.tolist():
        # repr() of a Python float round-trips exactly.
        lines += ["[[key]]", f"position = [{x!r}, {y!r}, {z!r}]", f"radius = {radius!r}", ""]
    return "\n".join(lines)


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
# numpy implementation
# ---------------------------------------------------------------------------------------------


def wyvill_inplace(u: np.ndarray) -> np.ndarray:
    """K(u) for u = (d/R)^2, in place; 0 for u >= 1 (u is clamped to 1, where K = 0 exactly)."""
    np.minimum(u, 1.0, out=u)
    w = 1.0 - u
    w *= w
    u *= C3
    u += 1.0
    u *= w
    return u


def numpy_grid(centers: np.ndarray, radii: np.ndarray, n: int, out: np.ndarray) -> np.ndarray:
    """F on the n^3 lattice over [0, 1]^3 into `out` (shape (n, n, n), indexed [k, j, i]):
    per-key splatting over the key's bounding box of lattice points, with separable squared
    distances. Keys are visited sorted by (z, y, x) for memory locality (the lexsort is timed;
    it changes the summation order, hence rounding only, ~1e-16)."""
    h = 1.0 / (n - 1)
    coord = np.arange(n, dtype=np.float64) * h
    out.fill(0.0)
    order = np.lexsort((centers[:, 0], centers[:, 1], centers[:, 2]))
    for (cx, cy, cz), r in zip(centers[order].tolist(), radii[order].tolist()):
        i0, i1 = max(math.ceil((cx - r) / h), 0), min(math.floor((cx + r) / h), n - 1)
        j0, j1 = max(math.ceil((cy - r) / h), 0), min(math.floor((cy + r) / h), n - 1)
        k0, k1 = max(math.ceil((cz - r) / h), 0), min(math.floor((cz + r) / h), n - 1)
        if i0 > i1 or j0 > j1 or k0 > k1:
            continue
        inv = 1.0 / (r * r)
        dx = coord[i0 : i1 + 1] - cx
        dy = coord[j0 : j1 + 1] - cy
        dz = coord[k0 : k1 + 1] - cz
        ux = dx * dx * inv
        uy = dy * dy * inv
        uz = dz * dz * inv
        u = uz[:, None, None] + (uy[:, None] + ux[None, :])[None, :, :]
        out[k0 : k1 + 1, j0 : j1 + 1, i0 : i1 + 1] += wyvill_inplace(u)
    return out


def numpy_points(centers: np.ndarray, radii: np.ndarray, pts: np.ndarray, div: int = 3) -> np.ndarray:
    """F at each point. Points are binned into columns along x (square cells of side
    max(R)/div in y and z) and sorted with argsort by (column, x), so within a column the
    points are ordered by x. For each key, the columns its support ball crosses and, in
    each, the exact x interval of the ball over that column (found with searchsorted) give
    the candidate points; the key is evaluated against only those (gather, evaluate,
    scatter-add). Binning and sorting are part of the timed work."""
    cell = float(radii.max()) / div
    lo = np.minimum(pts.min(axis=0), (centers - radii[:, None]).min(axis=0))
    hi = np.maximum(pts.max(axis=0), (centers + radii[:, None]).max(axis=0))
    ny, nz = (max(int(math.ceil((hi[a] - lo[a]) / cell)), 1) for a in (1, 2))
    cj = np.minimum(((pts[:, 1] - lo[1]) / cell).astype(np.int64), ny - 1)
    ck = np.minimum(((pts[:, 2] - lo[2]) / cell).astype(np.int64), nz - 1)
    xscale = 1.0 / (hi[0] - lo[0] + 1.0)  # x mapped into [0, 1)
    skey = (cj + ny * ck) * 2.0 + (pts[:, 0] - lo[0]) * xscale
    order = np.argsort(skey)
    skey = skey[order]
    sp = pts[order]
    xs, ys, zs = (np.ascontiguousarray(sp[:, a]) for a in range(3))
    acc = np.zeros(len(pts))
    for (cx, cy, cz), r in zip(centers.tolist(), radii.tolist()):
        j0, j1 = max(int((cy - r - lo[1]) / cell), 0), min(int((cy + r - lo[1]) / cell), ny - 1)
        k0, k1 = max(int((cz - r - lo[2]) / cell), 0), min(int((cz + r - lo[2]) / cell), nz - 1)
        jj = np.arange(j0, j1 + 1)
        kk = np.arange(k0, k1 + 1)
        # Distance in y (z) from the centre to each row (layer) of cells.
        ylo = lo[1] + jj * cell
        dy = np.maximum(np.maximum(ylo - cy, cy - (ylo + cell)), 0.0)
        zlo = lo[2] + kk * cell
        dz = np.maximum(np.maximum(zlo - cz, cz - (zlo + cell)), 0.0)
        w2 = r * r - (dz[:, None] ** 2 + dy[None, :] ** 2)
        crossed = w2 > 0
        base = (jj[None, :] + ny * kk[:, None])[crossed] * 2.0
        # Half-width of the ball over the column, widened a little so no point is missed.
        w = np.sqrt(w2[crossed]) * (1 + 1e-9) + 1e-12
        a = np.searchsorted(skey, base + (cx - w - lo[0]) * xscale)
        b = np.searchsorted(skey, base + (cx + w - lo[0]) * xscale, side="right")
        ln = b - a
        tot = int(ln.sum())
        if tot == 0:
            continue
        idx = np.repeat(a - (np.cumsum(ln) - ln), ln) + np.arange(tot)
        d = xs[idx]
        d -= cx
        u = d * d
        d = ys[idx]
        d -= cy
        d *= d
        u += d
        d = zs[idx]
        d -= cz
        d *= d
        u += d
        u *= 1.0 / (r * r)
        acc[idx] += wyvill_inplace(u)  # idx has no repeats within one key
    out = np.empty(len(pts))
    out[order] = acc
    return out


def timed(fn, reps):
    fn()  # warm-up
    times = []
    result = None
    for _ in range(reps):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), times, result


# ---------------------------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------------------------


def run_rust(scene_path, points_path, threads, dump=None):
    cmd = [
        str(BIN),
        "--scene",
        str(scene_path),
        "--res",
        str(RES),
        "--points",
        str(points_path),
        "--threads",
        str(threads),
        "--reps",
        str(REPS),
    ]
    if dump:
        cmd += ["--dump-grid", str(dump[0]), "--dump-points", str(dump[1])]
    res = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(res.stdout)


def fmt_rate(r: float) -> str:
    return f"{r / 1e6:,.1f} M/s" if r >= 1e6 else f"{r / 1e6:.2f} M/s"


def machine_facts() -> dict:
    cpu = "unknown"
    try:
        m = re.search(r"^model name\s*:\s*(.+)$", Path("/proc/cpuinfo").read_text(), re.M)
        if m:
            cpu = m.group(1).strip()
    except OSError:
        pass

    def cmd(*args):
        try:
            return subprocess.run(args, capture_output=True, text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return "unknown"

    return {
        "nproc": cmd("nproc"),
        "cpu": cpu,
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "rustc": cmd("rustc", "--version"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "loadavg": Path("/proc/loadavg").read_text().split()[0] if Path("/proc/loadavg").exists() else "?",
    }


def cpu_seconds() -> tuple[float, float]:
    """(CPU seconds used so far by the whole machine, from /proc/stat; by this process and
    its waited-for children, from getrusage)."""
    import resource

    try:
        f = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]
        user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in f[:8])
        busy = (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError):
        busy = float("nan")
    own = sum(
        getattr(resource.getrusage(w), f)
        for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
        for f in ("ru_utime", "ru_stime")
    )
    return busy, own


def other_cpu_seconds(start: tuple[float, float]) -> float:
    """CPU seconds used since `start` by processes other than this one and its children
    (a check that nothing else competed for the cores during the run)."""
    busy, own = cpu_seconds()
    return (busy - start[0]) - (own - start[1])


def main() -> int:
    if not BIN.exists():
        sys.exit(f"missing {BIN}: build it with `cargo build --release -p softex-bench`")
    OUT.mkdir(exist_ok=True)
    facts = machine_facts()
    cpu0 = cpu_seconds()
    t_start = time.perf_counter()
    h = 1.0 / (RES - 1)
    rows, results, failures = [], [], []
    for nkeys, radius in SCENES:
        rng = np.random.default_rng(1)
        centers = rng.uniform(0.2, 0.8, size=(nkeys, 3))
        radii = np.full(nkeys, radius)
        scene_path = OUT / f"field-{nkeys}.toml"
        scene_path.write_text(scene_toml(centers, radius))

        grid = np.empty((RES, RES, RES))
        np_grid_s, np_grid_all, _ = timed(lambda: numpy_grid(centers, radii, RES, grid), NP_REPS)
        pts, n_edges = near_surface_points(grid, 0.5, rng, h, N_POINTS)
        points_path = OUT / f"field-{nkeys}-points.f64"
        pts.astype("<f8").tofile(points_path)
        np_pts_s, np_pts_all, pvals = timed(lambda: numpy_points(centers, radii, pts), NP_REPS)

        dump = (OUT / f"field-{nkeys}-grid.rust.f64", OUT / f"field-{nkeys}-points.rust.f64")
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
        if not (grid_diff <= TOL and pts_diff <= TOL):
            failures.append(f"{nkeys} keys: numpy vs softex grid {grid_diff:.3e}, points {pts_diff:.3e}")
        r1, r2 = rust[1], rust[2]
        for key in ("grid_sum", "points_sum"):
            if r1["checksums"][key] != r2["checksums"][key]:
                failures.append(f"{nkeys} keys: {key} differs between 1 and 2 threads")
        for key in ("brute_grid_max_abs_diff", "brute_points_max_abs_diff"):
            if r1["checksums"][key] > TOL:
                failures.append(f"{nkeys} keys: {key} = {r1['checksums'][key]:.3e}")

        for work, np_s, n in (("grid 256³", np_grid_s, RES**3), ("near-surface points", np_pts_s, len(pts))):
            wk = "grid" if work.startswith("grid") else "points"
            np_rate = n / np_s
            s1, s2 = r1[wk]["samples_per_s"], r2[wk]["samples_per_s"]
            brute = r2[f"brute_{wk}"]["samples_per_s"]
            ratio = s2 / np_rate
            if nkeys == TARGET_KEYS:
                ok_rate, ok_ratio = s2 >= TARGET_RATE, ratio >= TARGET_RATIO
                met = "yes" if ok_rate and ok_ratio else (
                    "no (" + ", ".join(
                        x for x, ok in (("< 200 M/s", ok_rate), ("< 20×", ok_ratio)) if not ok
                    ) + ")"
                )
            else:
                met = "n/a"
            rows.append(
                f"| {nkeys} keys, R = {radius} | {work} | {fmt_rate(s1)} | {fmt_rate(s2)} "
                f"| {fmt_rate(brute)} | {fmt_rate(np_rate)} | {ratio:.1f}× | {met} |"
            )
        results.append(
            {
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
        )
        print(f"{nkeys} keys done ({time.perf_counter() - t_start:.0f} s)", file=sys.stderr)
        del grid

    total_s = time.perf_counter() - t_start
    facts["other_cpu_s"] = other_cpu_seconds(cpu0)
    (OUT / "field-results.json").write_text(
        json.dumps({"machine": facts, "total_s": total_s, "scenes": results}, indent=2)
    )
    table = "\n".join(
        [
            "| scene | workload | softex 1 thread | softex 2 threads | brute force (2 threads) "
            "| numpy | softex 2 thr / numpy | target met? |",
            "| --- | --- | ---: | ---: | ---: | ---: | ---: | --- |",
            *rows,
        ]
    )
    print(table)
    if failures:
        print("\nCROSS-CHECK FAILED:\n  " + "\n  ".join(failures), file=sys.stderr)
        return 1
    busy_frac = facts["other_cpu_s"] / ((os.cpu_count() or 1) * total_s)
    if busy_frac > 0.05:
        print(
            f"\nwarning: other processes used {100 * busy_frac:.0f}% of the CPU time during the run; "
            "the figures are disturbed (rerun on a quiet machine)",
            file=sys.stderr,
        )
    facts["busy_frac"] = busy_frac
    write_benchmarks(table, facts, results, total_s)
    print(f"\nwrote {BENCHMARKS.relative_to(ROOT)} ({total_s:.0f} s)", file=sys.stderr)
    return 0


INTRO = """# Benchmarks

Speed targets are checked by benchmarks that run softex side by side with a peer
implementation in one run, on the same machine, and are reported as ratios. The peers are
installed by the bench scripts themselves into `bench/.venv` (git-ignored); generated inputs
and raw results go to `bench/out/` (git-ignored). Each section's figures come from one run of
its script, on the machine it lists.

How to run each benchmark, from the repository root:

| benchmark | command | takes |
| --- | --- | --- |
| Field evaluation | `bench/run-field.sh` | about 1 minute on 2 cores, after the first build |
"""


def write_benchmarks(table, facts, results, total_s):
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
    frac = facts.get("busy_frac", 0.0)
    disturbed = (
        f"**Disturbed run:** other processes used {100 * frac:.0f}% of the machine's CPU time "
        "while it ran, so these figures (the 2-thread ones above all) understate softex and numpy "
        "alike; rerun `bench/run-field.sh` on a quiet machine.\n\n"
        if frac > 0.05
        else ""
    )
    section = f"""## Field evaluation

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
  {facts['other_cpu_s']:.1f} CPU-s of the {(os.cpu_count() or 1) * total_s:.0f} available during the run. The machine is
  a shared 2-vCPU VM: repeated runs vary by about ±20 % (memory bandwidth especially).

{disturbed}{table}
"""
    if bf:
        section += (
            f"\nsoftex field compile time (`Model::field`, 2000 keys): "
            f"{bf['field_compile_s'] * 1e3:.2f} ms.\n"
        )
    if BENCHMARKS.exists():
        text = BENCHMARKS.read_text()
        m = re.search(r"^## Field evaluation\s*$", text, re.M)
        if m:
            nxt = re.search(r"^## ", text[m.end() :], re.M)
            end = m.end() + nxt.start() if nxt else len(text)
            text = text[: m.start()] + section + ("\n" if nxt else "") + text[end:]
        else:
            text = text.rstrip("\n") + "\n\n" + section
    else:
        text = INTRO + "\n" + section
    BENCHMARKS.write_text(text)


if __name__ == "__main__":
    sys.exit(main())
