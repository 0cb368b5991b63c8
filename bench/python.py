#!/usr/bin/env python3
"""Python package benchmark: `scene.eval`, `scene.mesh` and `scene.render` of the `softex`
package against the same work done by the core in Rust (`python-baseline`), and `scene.eval`
against the numpy field of the field benchmark on the same points. Run through
`bench/run-python.sh`, which installs the package (release build) into bench/.venv and builds
the Rust binary first.

Workloads:
- eval: the field benchmark's 200-key scene (bench/field.py: positions uniform in
  [0.2, 0.8]^3 from `default_rng(1)`, R = 0.1, Wyvill kernel, magic 0.5) at its 1 M
  near-surface points (drawn exactly as bench/field.py draws them). `scene.eval(points)`
  returns field, gradient and <f,h,c>; numpy (`field.numpy_points`, single-threaded, as in the
  field benchmark) computes the field value only.
- mesh and render: the renderer benchmark's 200-key scene (bench/render.py `keys_for(200)`,
  R = 0.1, POV-Ray kernel, its camera and light), `scene.mesh()` (default cell) and
  `scene.render()` (the scene's defaults: 640x480, 16 samples, the rasterizer).

Timings: rounds alternate Rust (a child process, each workload once as a warm-up and then
REPS times) and Python (in this process, the same), ROUNDS rounds; the median of all runs of
each side is reported. Both sides use rayon's global pool (every core). Checks: the Python
results equal the Rust ones (the same field sum, triangle count and image size).
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import softex

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT = HERE / "out" / "python"
BIN = ROOT / "target" / "release" / "python-baseline"
BENCHMARKS = ROOT / "BENCHMARKS.md"
sys.path.insert(0, str(HERE))
from field import near_surface_points, numpy_grid, numpy_points, scene_toml  # noqa: E402

KEYS, RADIUS = 200, 0.1
N_POINTS = 1_000_000
RES = 256
ROUNDS = int(os.environ.get("PYTHON_BENCH_ROUNDS", "3"))
REPS = int(os.environ.get("PYTHON_BENCH_REPS", "3"))
NP_REPS = int(os.environ.get("PYTHON_BENCH_NP_REPS", "3"))
TARGET_OVERHEAD = 0.10  # Python at most 10 % slower than Rust

# The renderer benchmark's scene (bench/render.py: its camera, light and materials).
LOOK_AT = np.array([0.5, 0.5, 0.5])
VIEW_FROM = np.array([0.45, 0.35, 1.0])
EYE = LOOK_AT + VIEW_FROM / np.linalg.norm(VIEW_FROM) * 2.4


def render_scene_toml(positions: np.ndarray, radius: float) -> str:
    v3 = lambda v: ", ".join(f"{float(x)!r}" for x in v)  # noqa: E731
    lines = [
        f"# {len(positions)} keys of bench/render.py (keys_for), R = {radius!r}. Written by bench/python.py.",
        "magic = 0.5",
        'kernel = "povray"',
        'background = "#1d2330"',
        "ambient = [0.1, 0.1, 0.1]",
        "",
        "[camera]",
        f"position = [{v3(EYE)}]",
        f"look_at = [{v3(LOOK_AT)}]",
        "up = [0.0, 1.0, 0.0]",
        "fov = 30.0",
        "",
        "[[light]]",
        'type = "point"',
        "position = [-1.5, 3.5, 3.0]",
        "color = [1.0, 1.0, 1.0]",
        "",
        "[surface]",
        'color = { type = "solid", color = "#d9c7ab" }',
        "diffuse = 0.8",
        "specular = 0.3",
        "shininess = 40.0",
        "",
    ]
    for p in positions.tolist():
        lines += ["[[key]]", f"position = [{v3(p)}]", f"radius = {radius!r}", "strength = 1.0", ""]
    return "\n".join(lines)


def timed(fn, reps):
    fn()  # warm-up
    times, out = [], None
    for _ in range(reps):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return times, out


def main() -> int:
    if not BIN.exists():
        sys.exit(f"missing {BIN}: build it with `cargo build --release -p softex-bench`")
    OUT.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    load0 = Path("/proc/loadavg").read_text().split()[0]

    # The field benchmark's 200-key scene and its 1 M near-surface points.
    rng = np.random.default_rng(1)
    centers = rng.uniform(0.2, 0.8, size=(KEYS, 3))
    radii = np.full(KEYS, RADIUS)
    eval_path = OUT / "eval-200.toml"
    eval_path.write_text(scene_toml(centers, RADIUS))
    grid = numpy_grid(centers, radii, RES, np.empty((RES, RES, RES)))
    pts, _ = near_surface_points(grid, 0.5, rng, 1.0 / (RES - 1), N_POINTS)
    del grid
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    points_path = OUT / "points.f64"
    pts.astype("<f8").tofile(points_path)

    render_path = OUT / "render-200.toml"
    render_path.write_text(render_scene_toml(np.random.default_rng(1).uniform(0.2, 0.8, size=(KEYS, 3)), RADIUS))

    eval_scene, render_scene = softex.load(eval_path), softex.load(render_path)
    rust = {"eval_s": [], "mesh_s": [], "render_s": []}
    py = {"eval_s": [], "mesh_s": [], "render_s": []}
    for _ in range(ROUNDS):
        r = subprocess.run(
            [str(BIN), "--eval-scene", str(eval_path), "--points", str(points_path),
             "--render-scene", str(render_path), "--reps", str(REPS)],
            capture_output=True, text=True, check=True,
        )
        got = json.loads(r.stdout)
        for k in rust:
            rust[k] += got[k]
        t, (field, _, _) = timed(lambda: eval_scene.eval(pts), REPS)
        py["eval_s"] += t
        t, mesh = timed(lambda: render_scene.mesh(), REPS)
        py["mesh_s"] += t
        t, img = timed(lambda: render_scene.render(), REPS)
        py["render_s"] += t
        # The same work: the same numbers, mesh and image.
        total = float(np.cumsum(field)[-1])  # in index order, as the Rust side sums
        assert total == got["field_sum"], (total, got["field_sum"])
        assert mesh.triangle_count == got["triangles"]
        assert list(img.size) == got["image"]

    np_times, np_field = timed(lambda: numpy_points(centers, radii, pts), NP_REPS)
    max_diff = float(np.abs(np_field - field).max())
    assert max_diff < 1e-9, max_diff

    med = lambda xs: float(np.median(xs))  # noqa: E731
    result = {
        "rust": {k: med(v) for k, v in rust.items()},
        "python": {k: med(v) for k, v in py.items()},
        "numpy_eval_s": med(np_times),
        "runs": {"rust": rust, "python": py, "numpy": np_times},
        "threads": got["threads"],
        "triangles": got["triangles"],
        "max_numpy_diff": max_diff,
    }
    (OUT / "result.json").write_text(json.dumps(result, indent=2))
    write_section(result, time.perf_counter() - started, load0)
    for k in ("eval_s", "mesh_s", "render_s"):
        print(f"{k[:-2]:7s} rust {result['rust'][k] * 1e3:8.1f} ms  python {result['python'][k] * 1e3:8.1f} ms  "
              f"({result['python'][k] / result['rust'][k] - 1:+.1%})")
    print(f"numpy field only: {result['numpy_eval_s'] * 1e3:.0f} ms")
    return 0


def write_section(r: dict, total_s: float, load0: str) -> None:
    def cmd(*args):
        try:
            return subprocess.run(args, capture_output=True, text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return "unknown"

    cpu = re.search(r"^model name\s*:\s*(.+)$", Path("/proc/cpuinfo").read_text(), re.M)
    rows = []
    names = {
        "eval_s": f"`scene.eval`, {N_POINTS // 1_000_000} M points (field, gradient, <f,h,c>)",
        "mesh_s": f"`scene.mesh()` ({r['triangles']:,} triangles)",
        "render_s": "`scene.render()` (640×480, 16 samples, raster)",
    }
    for k, what in names.items():
        rs, ps = r["rust"][k], r["python"][k]
        over = ps / rs - 1
        rows.append(f"| {what} | {rs * 1e3:.1f} ms | {ps * 1e3:.1f} ms | {over:+.1%} | "
                    f"{'yes' if over <= TARGET_OVERHEAD else 'no'} |")
    np_s, py_eval = r["numpy_eval_s"], r["python"]["eval_s"]
    section = f"""## Python package

`bench/run-python.sh` (driver `bench/python.py`, Rust side `bench/src/bin/python-baseline.rs`).

- The `softex` package (`crates/softex-py`, release wheel, installed into `bench/.venv`)
  against the same work done by the core in Rust with nothing around it: `Field::sample` per
  point into three new arrays (the field compiled once), `polygonize` with the defaults,
  `RenderRequest::resolve` + `render_cancellable`. Both use rayon's global pool
  ({r['threads']} threads). Python's time includes reading the points array, the checks, and
  handing the results back as numpy arrays.
- Scenes: eval on the field benchmark's 200-key scene (R = 0.1, Wyvill) at its 1 M
  near-surface points; mesh and render on the renderer benchmark's 200-key scene (R = 0.1,
  POV-Ray kernel, its camera). Checked: the same field sum, triangle count and image size.
- Figures: medians of {ROUNDS} rounds × {REPS} runs each side (after a warm-up per round),
  Rust and Python alternating. Target (issue): Python at most {TARGET_OVERHEAD:.0%} slower.
- Machine: {cpu.group(1).strip() if cpu else 'unknown'}, `nproc` = {cmd('nproc')}; {cmd('rustc', '--version')};
  Python {platform.python_version()}, numpy {np.__version__}. Run on
  {datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}, {total_s:.0f} s in all; 1-minute load
  average {load0} at the start (a shared 2-vCPU VM: runs vary by about ±20 %).

| workload | Rust (core) | Python (`softex`) | Python overhead | target met? |
| --- | ---: | ---: | ---: | --- |
{chr(10).join(rows)}

Against numpy (bench/field.py's `numpy_points`, single-threaded, field value only) on the same
1 M points: numpy {np_s * 1e3:.0f} ms, `scene.eval` {py_eval * 1e3:.0f} ms with the gradient and
<f,h,c> as well: {np_s / py_eval:.1f}× faster (max |numpy − softex| = {r['max_numpy_diff']:.1e}).
"""
    text = BENCHMARKS.read_text()
    m = re.search(r"^## Python package\s*$", text, re.M)
    if m:
        nxt = re.search(r"^## ", text[m.end():], re.M)
        end = m.end() + nxt.start() if nxt else len(text)
        text = text[: m.start()] + section + ("\n" if nxt else "") + text[end:]
    else:
        text = text.rstrip("\n") + "\n\n" + section
    BENCHMARKS.write_text(text)
    print(f"wrote {BENCHMARKS.relative_to(ROOT)} ({total_s:.0f} s)", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
