#!/usr/bin/env python3
"""Python package benchmark: `scene.eval`, `scene.mesh` and `scene.render` of the `softex`
package (crates/softex-py) against the same work done by the core in Rust
(`bench/src/bin/python-baseline.rs`), and `scene.eval` against the numpy field of the field
benchmark on the same points.

Run through `bench/run-python.sh`, which makes the venv, installs the package into it as the
README does (`pip install ./crates/softex-py`, a release wheel) and builds the Rust side first.

Workloads:
- eval: the field benchmark's 200-key scene (bench/field.py: positions uniform in
  [0.2, 0.8]^3 from `default_rng(1)`, R = 0.1, Wyvill kernel, magic 0.5) at its 1 M
  near-surface points, drawn exactly as bench/field.py draws them (the same generator, the same
  order), so they are that benchmark's points. `scene.eval(points)` returns the field, its
  gradient and <f,h,c>; the Rust side fills the same three arrays with `Field::sample`;
  numpy (`softexbench.numpy_field.numpy_points`, single-threaded) computes the field only.
- mesh and render: the renderer benchmark's 200-key scene (bench/render.py: `keys_for(200)`,
  R = 0.1, POV-Ray kernel, the view of bench/softexbench/view.py), `scene.mesh()` (the
  automatic cell) and `scene.render()` (the scene's defaults: 640x480, 16 samples, the
  rasterizer); in Rust `polygonize` with the default options and `RenderRequest::resolve` +
  `render_cancellable`.

Both sides use rayon's global pool (every core) and compile the fields once, outside the
timing. Timings: the Rust side is one child process that runs a workload each time the driver
asks (a line on its standard input) and answers with its seconds; the driver alternates a Rust
run and a Python run (in this process), RUNS pairs per workload after a warm-up of each, the
order flipped every pair, so that both sides see the same machine even while other processes
come and go. Reported: each side's median, and the median of the per-pair ratios Python / Rust.
Python's figure includes reading the points array, the checks, running the work on its own
thread with the GIL released, and handing the results back as numpy arrays; neither side
times dropping the previous result.

Checks (the script fails if one is broken): the same field sum (bitwise), triangle count and
image size on both sides; numpy's field within 1e-9 of `scene.eval`'s.

BENCH_SMOKE=1: 100 k points, one pair of runs per workload (figures to bench/out/smoke/).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

import softex
from field import near_surface_points  # bench/field.py: the field benchmark's point draw
from softexbench import env, report, scenes
from softexbench import view as V
from softexbench.machine import Run
from softexbench.numpy_field import numpy_grid, numpy_points
from softexbench.timing import timed

OUT = env.OUT / "python"
SCRIPT = "bench/python.py"
BIN = env.RELEASE / "python-baseline"

KEYS, EVAL_R, RENDER_R = 200, 0.1, 0.1
RES = 256  # the field benchmark's lattice, from which its near-surface points are drawn
N_POINTS = 100_000 if env.SMOKE else 1_000_000
RUNS = env.reps("PYTHON_BENCH_RUNS", 21)  # alternating Rust / Python pairs per workload
NP_REPS = env.reps("PYTHON_BENCH_NP_REPS", 3)
TARGET_OVERHEAD = 0.10  # the issue: Python at most 10 % slower than Rust
WORKLOADS = ("eval_s", "mesh_s", "render_s")


def main() -> int:
    if not BIN.exists():
        sys.exit(f"missing {BIN}: build it with `cargo build --release -p softex-bench`")
    OUT.mkdir(parents=True, exist_ok=True)
    run = Run(softex=softex.__version__)

    # The field benchmark's 200-key scene and its near-surface points.
    centers, rng = scenes.random_keys(KEYS)
    radii = np.full(KEYS, EVAL_R)
    eval_path = OUT / f"eval-{KEYS}.toml"
    note = scenes.random_note(KEYS, EVAL_R) + " Written by bench/python.py (bench/field.py's scene)."
    eval_path.write_text(scenes.wyvill_toml(centers, EVAL_R, note))
    grid = numpy_grid(centers, radii, RES, np.empty((RES, RES, RES)))
    pts, _ = near_surface_points(grid, scenes.MAGIC, rng, 1.0 / (RES - 1), N_POINTS)
    del grid
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    points_path = OUT / "points.f64"
    pts.astype("<f8").tofile(points_path)

    # The renderer benchmark's 200-key scene.
    render_path = OUT / f"render-{KEYS}.toml"
    note = scenes.random_note(KEYS, RENDER_R) + " POV-Ray kernel (bench/render.py's scene)."
    render_path.write_text(V.softex_toml(scenes.keys_for(KEYS), RENDER_R, note, SCRIPT))

    eval_scene, render_scene = softex.load(eval_path), softex.load(render_path)
    python = {
        "eval_s": lambda: eval_scene.eval(pts),
        "mesh_s": lambda: render_scene.mesh(),
        "render_s": lambda: render_scene.render(),
    }
    child = subprocess.Popen(
        [str(BIN), "--eval-scene", str(eval_path), "--points", str(points_path), "--render-scene", str(render_path)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )

    def rust_run(workload: str) -> dict:
        child.stdin.write(workload[: -len("_s")] + "\n")
        child.stdin.flush()
        line = child.stdout.readline()
        if not line:
            sys.exit(f"{BIN} stopped")
        return json.loads(line)

    last = [None]  # the latest Python result

    def python_run(workload: str) -> float:
        last[0] = None  # the previous result is dropped outside the timing, as on the Rust side
        t = time.perf_counter()
        last[0] = python[workload]()
        return time.perf_counter() - t

    rust = {k: [] for k in WORKLOADS}
    py = {k: [] for k in WORKLOADS}
    failures = []
    threads = None
    for k in WORKLOADS:
        rust_run(k), python_run(k)  # warm-up
        for i in range(RUNS):
            for side in (("rust", "python") if i % 2 == 0 else ("python", "rust")):
                if side == "rust":
                    got = rust_run(k)
                    threads, answer = got["threads"], got["result"]
                    rust[k].append(answer["s"])
                else:
                    py[k].append(python_run(k))
            failures += check(k, i, answer, last[0])
        print(f"{k[:-2]} done ({run.elapsed():.0f} s)", file=sys.stderr)
        if k == "eval_s":
            field = last[0][0]
        elif k == "mesh_s":
            triangles = last[0].triangle_count
        else:
            image = list(last[0].size)
    child.stdin.close()
    child.wait()

    np_s, np_all, np_field = timed(lambda: numpy_points(centers, radii, pts), NP_REPS)
    max_diff = float(np.abs(np_field - field).max())
    if not max_diff <= 1e-9:
        failures.append(f"numpy vs scene.eval: max |difference| {max_diff:.3e} > 1e-9")

    run.finish()
    med = {side: {k: float(np.median(v[k])) for k in WORKLOADS} for side, v in (("rust", rust), ("python", py))}
    ratio = {k: float(np.median(np.array(py[k]) / np.array(rust[k]))) for k in WORKLOADS}
    results = {
        "median_s": med,
        "ratio": ratio,
        "numpy_eval_s": np_s,
        "runs_s": {"rust": rust, "python": py, "numpy": np_all},
        "threads": threads,
        "points": len(pts),
        "triangles": triangles,
        "image": image,
        "max_numpy_diff": max_diff,
    }
    report.save_results(OUT / "python-results.json", run, **results)
    table = make_table(results)
    report.conclude(run, table, failures)
    if failures:
        return 1
    path = report.write_section("Python package", section(table, run, results), "bench/run-python.sh",
                                report.takes_minutes(run.total_s, "the first build"))
    report.wrote(path, run)
    return 0


def check(workload: str, i: int, rust: dict, result) -> list[str]:
    """The same work on both sides: the same field sum (bitwise, summed in index order), triangle
    count, image size."""
    if workload == "eval_s":
        total = float(np.cumsum(result[0])[-1])
        if total != rust["field_sum"]:
            return [f"eval run {i}: field sum {total!r} (Python) != {rust['field_sum']!r} (Rust)"]
    elif workload == "mesh_s":
        if result.triangle_count != rust["triangles"]:
            return [f"mesh run {i}: {result.triangle_count} triangles (Python) != {rust['triangles']} (Rust)"]
    elif list(result.size) != rust["image"]:
        return [f"render run {i}: image {result.size} (Python) != {rust['image']} (Rust)"]
    return []


def make_table(r: dict) -> str:
    names = {
        "eval_s": f"`scene.eval`, {r['points']:,} points (field, gradient, <f,h,c>)",
        "mesh_s": f"`scene.mesh()` ({r['triangles']:,} triangles)",
        "render_s": f"`scene.render()` ({r['image'][0]}×{r['image'][1]}, 16 samples, raster)",
    }
    rows = [
        "| workload | Rust (core), median | Python (`softex`), median | Python / Rust, median of pairs "
        "| target met? (≤ 1.10) |",
        "| --- | ---: | ---: | ---: | --- |",
    ]
    for k, what in names.items():
        rs, ps = r["median_s"]["rust"][k], r["median_s"]["python"][k]
        ratio = r["ratio"][k]
        rows.append(f"| {what} | {rs * 1e3:.1f} ms | {ps * 1e3:.1f} ms | {ratio:.3f} | "
                    f"{'yes' if ratio <= 1 + TARGET_OVERHEAD else 'no'} |")
    return "\n".join(rows)


def section(table: str, run: Run, r: dict) -> str:
    facts = run.facts
    np_s, py_eval = r["numpy_eval_s"], r["median_s"]["python"]["eval_s"]
    disturbed = (
        f"**Disturbed run:** other processes used {100 * facts['busy_frac']:.0f}% of the machine's CPU time "
        "while it ran, so both sides' figures are slower than on a quiet machine (the ratios less "
        "so: the sides alternate); rerun `bench/run-python.sh` on a quiet machine.\n\n"
        if run.disturbed
        else ""
    )
    return f"""## Python package

`bench/run-python.sh` (driver `bench/python.py`, Rust side `bench/src/bin/python-baseline.rs`).

- The `softex` package ({facts['softex']}, `crates/softex-py`, the release wheel that
  `pip install ./crates/softex-py` builds, in `bench/.venv`) against the same work done by the
  core in Rust with nothing around it: `Field::sample` at every point into three new arrays,
  `polygonize` with the default options, `RenderRequest::resolve` + `render_cancellable`. Both
  in rayon's global pool ({r['threads']} threads), the field compiled once outside the timing.
  Python's figure includes reading the points array, the checks, the work's own thread (the
  GIL released, Ctrl-C watched) and handing the results back as numpy arrays.
- Scenes: eval on the field benchmark's 200-key scene (R = 0.1, Wyvill kernel) at its
  {r['points']:,} near-surface points (drawn as `bench/field.py` draws them); mesh and render on
  the renderer benchmark's 200-key scene (R = 0.1, POV-Ray kernel, its camera and light).
  Checked: the same field sum (bitwise), triangle count and image size on both sides.
- Figures: {RUNS} runs of each side per workload after a warm-up, Rust (one child process,
  asked for one run at a time) and Python (in the driver's process) alternating, the order
  flipped every pair; each side's median, and the median of the {RUNS} per-pair ratios.
  Target (issue): Python at most {TARGET_OVERHEAD:.0%} slower than Rust.
- Machine: {facts['cpu']}, `nproc` = {facts['nproc']}; {facts['rustc']}; Python
  {facts['python']}, numpy {facts['numpy']}. Run on {facts['date']}, {run.total_s:.0f} s in all;
  1-minute load average {facts['loadavg']} at the start, and other processes used
  {facts['other_cpu_s']:.1f} CPU-s of the {facts['available_cpu_s']:.0f} available during the run.

{disturbed}{table}

`scene.eval` allocates its three output arrays on the calling thread, where the allocator
reuses the memory of the previous (dropped) result; the Rust side allocates them inside each
run and faults in fresh pages, so eval's ratio below 1 is that allocator effect, not a faster
evaluation (the work is the same `Field::sample` calls).

Against numpy (the field benchmark's `numpy_points`, float64, single-threaded, the field
value only) on the same {r['points']:,} points: numpy {np_s * 1e3:.0f} ms, `scene.eval`
{py_eval * 1e3:.0f} ms with the gradient and <f,h,c> as well: **{np_s / py_eval:.1f}×** numpy's
speed (max |numpy − softex| = {r['max_numpy_diff']:.1e}).
"""


if __name__ == "__main__":
    sys.exit(main())
