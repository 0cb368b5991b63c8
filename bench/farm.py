#!/usr/bin/env python3
"""Render farm benchmark: `softex.farm.render_animation` on a Dask LocalCluster of 2 worker
processes × 1 thread against one `softex animate` with 2 threads, the same 48 frames into a
directory, on this machine, in one run: the ratio of their throughputs is the cost of farming
(Dask's scheduling, a task per frame, the frames' round trips), expected near 1.

Run through `bench/run-farm.sh`, which makes the venv (numpy, dask, distributed), installs the
package into it as the README does (`pip install ./crates/softex-py`) and builds the release
binary first.

Scene: the renderer benchmark's 200-key scene (bench/render.py: `keys_for(200)`, R = 0.1,
POV-Ray kernel, the camera and light of bench/softexbench/view.py, 640x480, 16 samples, the
rasterizer) made an animation of 2 s at 24 fps = 48 frames: the camera orbits the look-at
point (a quarter turn in the 2 s) and key 0 drifts along x, so every frame is meshed and
rendered anew.

Timings: `softex animate SCENE -o DIR/` (RAYON_NUM_THREADS=2) as a child process, wall time
around it (process start, parse, 48 frames, PNG files); the farm in this process against a
LocalCluster of its own per run, closed before the next `softex animate` (its start is
reported apart), wall time around `render_animation` (submitting the 48 tasks, the workers
rendering with RAYON_NUM_THREADS=1 each, the results back). Each run writes into a fresh
directory. After a warm-up of each, RUNS pairs alternate, the order flipped every pair;
reported: each side's median and the median of the per-pair throughput ratios farm / animate,
and the same for CPU time (the child's; this process's and the workers', by psutil), with the
idle cluster's CPU time per second (measured for IDLE_S after the warm-up).

Checks (the script fails if one is broken): every frame of the farm's last run is the bytes of
`softex animate`'s last run; the farm rendered all 48 frames, on both workers.

BENCH_SMOKE=1: 8 frames at 160x120, one pair (figures to bench/out/smoke/).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from softexbench import env, report, scenes
from softexbench import view as V
from softexbench.machine import Run
from softexbench.timing import run_child

OUT = env.OUT / "farm"
SCRIPT = "bench/farm.py"
KEYS, RADIUS = 200, 0.1
FRAMES = 8 if env.SMOKE else 48
SIZE = (160, 120) if env.SMOKE else (V.WIDTH, V.HEIGHT)
THREADS = 2  # one softex animate with 2 threads; 2 Dask workers × 1 thread
RUNS = env.reps("FARM_BENCH_RUNS", 3)
IDLE_S = 2.0 if env.SMOKE else 10.0


def scene_text() -> str:
    note = scenes.random_note(KEYS, RADIUS) + " Animated by bench/farm.py: the camera orbits, key 0 drifts."
    text = V.softex_toml(scenes.keys_for(KEYS), RADIUS, note, SCRIPT)
    # Top-level keys go before the first table.
    text = text.replace("\n[camera]\n", "\nduration = 2.0\nfps = 24.0\n\n[camera]\n", 1)
    look = ", ".join(f"{float(x)!r}" for x in V.LOOK_AT)
    return text + f"""
[[track]]
target = "camera.position"
orbit = {{ center = [{look}], axis = [0.0, 1.0, 0.0], period = 8.0 }}

[[track]]
target = "key[0].position"
velocity = [0.1, 0.0, 0.0]
"""


def run_animate(scene: Path, out: Path) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    cmd = [str(env.SOFTEX), "animate", str(scene), "-o", f"{out}/", "--frames", f"0..{FRAMES - 1}"]
    cmd += ["--size", f"{SIZE[0]}x{SIZE[1]}", "--summary", "json"]
    res, wall, cpu = run_child(cmd, env=dict(os.environ, RAYON_NUM_THREADS=str(THREADS)))
    if res.returncode != 0:
        sys.exit(f"softex animate failed:\n{res.stderr}")
    summary = json.loads(res.stdout)
    assert summary["frames"]["rendered"] == FRAMES, summary
    return {"wall_s": wall, "cpu_s": cpu}


def descendants_cpu_s() -> float:
    """CPU seconds so far of this process's running descendants (the nannies and their workers)."""
    import psutil  # a dependency of distributed

    total = 0.0
    for child in psutil.Process().children(recursive=True):
        try:
            total += sum(child.cpu_times()[:2])
        except psutil.NoSuchProcess:
            pass
    return total


def cluster_cpu_s() -> float:
    """CPU seconds so far of this process (the client and, in a LocalCluster, the scheduler) and
    of its running descendants, all threads."""
    return time.process_time() + descendants_cpu_s()


def run_farm(client, scene, out: Path) -> dict:
    from softex.farm import render_animation

    shutil.rmtree(out, ignore_errors=True)
    c, t = cluster_cpu_s(), time.perf_counter()
    s = render_animation(scene, out, client=client, frames=(0, FRAMES - 1), size=SIZE, progress=False)
    wall, cpu = time.perf_counter() - t, cluster_cpu_s() - c
    assert (s["rendered"], s["failed"]) == (FRAMES, 0), s
    return {"wall_s": wall, "cpu_s": cpu, "tasks": s["tasks"], "chunk": s["chunk"], "workers": s["workers"]}


def main() -> int:
    if not env.SOFTEX.exists():
        sys.exit(f"missing {env.SOFTEX}: build it with `cargo build --release -p softex-cli`")
    import dask
    import distributed
    from distributed import Client, LocalCluster

    import softex

    OUT.mkdir(parents=True, exist_ok=True)
    run = Run(softex=softex.__version__, dask=dask.__version__, distributed=distributed.__version__)
    scene_path = OUT / f"farm-{KEYS}.toml"
    scene_path.write_text(scene_text())
    scene = softex.load(scene_path)
    assert scene.frame_count == 48, scene.frame_count

    def cluster():
        t = time.perf_counter()
        c = LocalCluster(n_workers=THREADS, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(c)
        client.wait_for_workers(THREADS)
        return c, client, time.perf_counter() - t

    def farm_run(out: Path) -> dict:
        # A cluster of its own for each run, closed after it: nothing of the farm runs while
        # softex animate does.
        c, client, start_s = cluster()
        try:
            return {**run_farm(client, scene, out), "cluster_start_s": start_s}
        finally:
            client.close()
            c.close()

    failures: list[str] = []
    a_dir, f_dir = OUT / "animate", OUT / "farm"
    # What the cluster's processes take while idle (heartbeats, event loops): the farm's cost
    # that grows with wall time rather than with frames.
    c, client, _ = cluster()
    try:
        run_farm(client, scene, f_dir)  # warm-up (the page cache)
        time.sleep(1.0)
        c0, t = cluster_cpu_s(), time.perf_counter()
        time.sleep(IDLE_S)
        idle_cpu_per_s = (cluster_cpu_s() - c0) / (time.perf_counter() - t)
    finally:
        client.close()
        c.close()
    run_animate(scene_path, a_dir)  # warm-up
    pairs = []
    for i in range(RUNS):
        if i % 2 == 0:
            a = run_animate(scene_path, a_dir)
            f = farm_run(f_dir)
        else:
            f = farm_run(f_dir)
            a = run_animate(scene_path, a_dir)
        pairs.append({"animate": a, "farm": f})
        print(f"pair {i + 1}/{RUNS}: animate {a['wall_s']:.2f} s, farm {f['wall_s']:.2f} s", file=sys.stderr)
        if len(f["workers"]) != THREADS:
            failures.append(f"farm run {i + 1} used {len(f['workers'])} workers, not {THREADS}")
    a_frames = sorted(a_dir.iterdir())
    f_frames = sorted(f_dir.iterdir())
    if [p.name for p in a_frames] != [p.name for p in f_frames] or len(a_frames) != FRAMES:
        failures.append(f"frame files differ: {len(a_frames)} (animate) vs {len(f_frames)} (farm)")
    else:
        differ = [p.name for p, q in zip(a_frames, f_frames) if p.read_bytes() != q.read_bytes()]
        if differ:
            failures.append(f"{len(differ)} frames differ from softex animate's, e.g. {differ[0]}")
    run.finish()

    a_s = float(np.median([p["animate"]["wall_s"] for p in pairs]))
    f_s = float(np.median([p["farm"]["wall_s"] for p in pairs]))
    ratios = [p["animate"]["wall_s"] / p["farm"]["wall_s"] for p in pairs]
    ratio = float(np.median(ratios))
    a_cpu = float(np.median([p["animate"]["cpu_s"] for p in pairs]))
    f_cpu = float(np.median([p["farm"]["cpu_s"] for p in pairs]))
    cpu_ratio = float(np.median([p["farm"]["cpu_s"] / p["animate"]["cpu_s"] for p in pairs]))
    r = {
        "frames": FRAMES,
        "size": SIZE,
        "runs": RUNS,
        "cluster_start_s": float(np.median([p["farm"]["cluster_start_s"] for p in pairs])),
        "median_s": {"animate": a_s, "farm": f_s},
        "median_cpu_s": {"animate": a_cpu, "farm": f_cpu},
        "cpu_ratio": cpu_ratio,
        "idle_cpu_per_s": idle_cpu_per_s,
        "ratio": ratio,
        "ratios": ratios,
        "tasks": pairs[-1]["farm"]["tasks"],
        "chunk": pairs[-1]["farm"]["chunk"],
        "pairs": pairs,
    }
    report.save_results(OUT / "results.json", run, **r)
    table = make_table(r)
    path = report.write_section(
        "Render farm (Dask)", section(table, run, r), "bench/run-farm.sh",
        report.takes_minutes(run.total_s, "the release build and the venv"), after="Python package",
    )
    report.conclude(run, table, failures)
    report.wrote(path, run)
    return 1 if failures else 0


def make_table(r: dict) -> str:
    a_s, f_s = r["median_s"]["animate"], r["median_s"]["farm"]
    n = r["frames"]
    a_c, f_c = r["median_cpu_s"]["animate"], r["median_cpu_s"]["farm"]
    return "\n".join([
        "| side | wall time, median | frames / s | farm / animate throughput, median of pairs "
        "| CPU time, median | farm / animate CPU time, median of pairs |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
        f"| `softex animate DIR/`, {THREADS} threads | {a_s:.2f} s | {n / a_s:.2f} | | {a_c:.2f} s | |",
        f"| `softex.farm.render_animation`, LocalCluster {THREADS} workers × 1 thread | {f_s:.2f} s | "
        f"{n / f_s:.2f} | **{r['ratio']:.3f}** | {f_c:.2f} s | {r['cpu_ratio']:.3f} |",
    ])


def section(table: str, run: Run, r: dict) -> str:
    facts = run.facts
    a_cpu, f_cpu = r["median_cpu_s"]["animate"], r["median_cpu_s"]["farm"]
    f_s = r["median_s"]["farm"]
    disturbed = (
        f"**Disturbed run:** other processes used {100 * facts['busy_frac']:.0f}% of the machine's CPU time "
        "while it ran, so both sides are slower than on a quiet machine (the ratio less so: the sides "
        "alternate); rerun `bench/run-farm.sh` on a quiet machine.\n\n"
        if run.disturbed
        else ""
    )
    return f"""## Render farm (Dask)

`bench/run-farm.sh` (driver `bench/farm.py`).

- {r['frames']} frames ({r['size'][0]}×{r['size'][1]}, 16 samples, the rasterizer) of the renderer
  benchmark's 200-key scene made a 2 s animation (the camera orbits, key 0 drifts), into a
  directory: one `softex animate DIR/` with `RAYON_NUM_THREADS={THREADS}` (a child process, wall
  time around it) against `softex.farm.render_animation` on a Dask `LocalCluster` of {THREADS}
  worker processes × 1 thread (rayon 1 thread each), a new cluster for each run (its start,
  {r['cluster_start_s']:.1f} s, not in the figures, and closed before `softex animate` runs),
  wall time around the call: {r['tasks']} tasks of {r['chunk']} frame{'s' if r['chunk'] != 1 else ''}.
  Checked: every frame of the farm is the bytes of `softex animate`'s.
- Figures: {r['runs']} pair{'s' if r['runs'] != 1 else ''} after a warm-up of each, alternating, the order flipped every pair;
  each side's median, and the median of the per-pair throughput ratios (farm / animate: 1 is no
  cost for farming). CPU time, which other processes on the machine disturb far less than wall
  time: `softex animate`'s (the child's), and the farm's (this process — client, scheduler and
  the 2 nannies — and the 2 worker processes, read with psutil around the call).
- Machine: {facts['cpu']}, `nproc` = {facts['nproc']}; Python {facts['python']}, softex
  {facts['softex']}, dask {facts['dask']}, distributed {facts['distributed']}. Run on {facts['date']},
  {run.total_s:.0f} s in all; 1-minute load average {facts['loadavg']} at the start, and other
  processes used {facts['other_cpu_s']:.1f} CPU-s of the {facts['available_cpu_s']:.0f} available
  during the run.

{disturbed}{table}

Both sides render two frames at a time, one per thread: `softex animate` in one process, the
farm in two worker processes. What the farm adds is a task per frame (the scheduler's round
trip, milliseconds against a frame's hundreds) and Dask's own processes: idle, this cluster
(client, scheduler and 2 nannies in one process, 2 workers) takes {r['idle_cpu_per_s']:.3f} CPU-s per second
(measured for {IDLE_S:.0f} s in this run), {r['idle_cpu_per_s'] * f_s:.1f} CPU-s over the farm's
median wall time — against {f_cpu - a_cpu:.1f} CPU-s more than `softex animate` — which is
{100 * r['idle_cpu_per_s'] / THREADS:.0f}% of these {THREADS} cores and a negligible share of a
machine of many. On a busy machine the wall-time ratio also reflects how the kernel shares
the cores between the two sides' threads (the farm has more of them), so the CPU times are the
better measure of the cost there. On a cluster of many machines the same tasks spread over
every worker: throughput grows with the workers while the output stays these files.
"""


if __name__ == "__main__":
    sys.exit(main())
