#!/usr/bin/env python3
"""Ray-tracer benchmark: `softex render --renderer raytrace` side by side with POV-Ray 3.7
(ray tracing its `blob` primitive) on the renderer benchmark's scenes, 640x480, 2 threads.

Run through `bench/run-raytrace.sh` (installs POV-Ray and the venv, builds the release binary).

Scenes, camera, light, materials and the scene-file writers are bench/render.py's: the field
benchmark's 20, 200 and 2000 random keys with softex's `kernel = "povray"`, so both trace the
same surface (render.py explains the camera match).

Two comparisons, both without shadows (POV-Ray `no_shadow`, softex's default):

- One sample per pixel: POV-Ray `-A` (no antialiasing; one ray through each pixel centre),
  softex `--samples 1` (one ray through each pixel centre).
- Antialiased: POV-Ray `+A0.3 +AM2 +R3 -J` (the issue's settings; at a silhouette 5x5 corner
  rays, the trapezoid rule on a 4x4 grid). softex: adaptive stratified supersampling, `--samples
  N --aa-threshold 0.3` (a pixel gets N jittered rays on an n x n grid where its centre ray and
  a 4-neighbour's differ by > 0.3, summed over sRGB R, G, B and alpha, the same measure
  as POV-Ray's, or where its centre ray passes within a pixel of the surface; four corner rays
  first; if those disagree with the centre, the rays on the pattern's middle row and column
  (the centre ray serving for the middle cell when n is odd), then the rest of each quarter
  whose corner rays still disagree, as POV-Ray refines sub-squares). Matching edge
  quality: the edge error (mean |alpha - alpha_ref| over the pixels partly covered in any image)
  against a reference, softex with 64 rays in every pixel (`--samples 64 --aa-threshold 0`), is
  measured for POV-Ray and for softex at N = 9 and 16; the ratio is taken at the smallest N
  whose edge error is at most POV-Ray's (both are reported).

Timings: wall time around each command (start-up, parse, trace, PNG write), median of REPS
runs after a warm-up, POV-Ray and softex alternating; in brackets the renderers' own trace
times (POV-Ray's parse + bounding + trace statistics; softex's `trace` from its summary line).
Targets (issue 5): >= 3x faster than POV-Ray at one sample, >= 5x with antialiasing.

Checks (the script fails if one is broken): IoU of the coverage masks (alpha >= 1/2) of softex
and POV-Ray >= 0.97 and coverage centroids within 0.1 px, at both settings.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import render as R  # noqa: E402
from field import SCENES, cpu_seconds, machine_facts, other_cpu_seconds  # noqa: E402

OUT = HERE / "out" / "raytrace"
REPS = int(os.environ.get("RAYTRACE_BENCH_REPS", "7"))
SIZE = (R.WIDTH, R.HEIGHT)
AA_CANDIDATES = [9, 16, 25, 36]
AA_THRESHOLD = 0.3
TARGET_1SPP = 3.0
TARGET_AA = 5.0
POV_NO_AA = ["-A"]

TRACE_LINE = re.compile(
    r"(\d+)×(\d+), (\d+) samples/pixel, raytrace, (\d+) camera rays \((\d+) pixels supersampled\), "
    r"(\d+) shadow rays, trace ([\d.]+) s"
)


def run_softex(scene: Path, out_png: Path, samples: int, threshold: float) -> dict:
    cmd = [
        str(R.BIN),
        "render",
        str(scene),
        "-o",
        str(out_png),
        "--size",
        f"{SIZE[0]}x{SIZE[1]}",
        "--renderer",
        "raytrace",
        "--samples",
        str(samples),
        "--aa-threshold",
        repr(threshold),
        "--alpha",
    ]
    env = dict(os.environ, RAYON_NUM_THREADS=str(R.THREADS))
    res, wall, cpu = R.run_child(cmd, env=env)
    if res.returncode != 0:
        sys.exit(f"softex failed ({' '.join(cmd)}):\n{res.stderr}")
    m = TRACE_LINE.search(res.stderr)
    if not m:
        sys.exit(f"no summary line from softex:\n{res.stderr}")
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "rays": int(m.group(4)),
        "supersampled": int(m.group(5)),
        "trace_s": float(m.group(7)),
    }


def run_povray(pov: Path, out_png: Path, aa: list[str]) -> dict:
    saved = R.POV_AA
    R.POV_AA = aa
    try:
        return R.run_povray(pov, out_png, SIZE)
    finally:
        R.POV_AA = saved


def pov_own(run: dict) -> float:
    return run.get("parse_s", 0.0) + run.get("bounding_s", 0.0) + run.get("trace_s", 0.0)


def main() -> int:
    if not R.BIN.exists():
        sys.exit(f"missing {R.BIN}: build it with `cargo build --release -p softex-cli`")
    if shutil.which("povray") is None:
        sys.exit("povray is not installed: run bench/run-raytrace.sh")
    OUT.mkdir(parents=True, exist_ok=True)
    facts = machine_facts()
    facts["povray"] = R.povray_version()
    cpu0 = cpu_seconds()
    t0 = time.perf_counter()
    results, failures = [], []
    for nkeys, radius in SCENES:
        positions = R.keys_for(nkeys)
        note = f"{nkeys} random keys (bench/render.py's scene), R = {radius!r}, POV-Ray kernel"
        toml, pov = OUT / f"trace-{nkeys}.toml", OUT / f"trace-{nkeys}.pov"
        toml.write_text(R.softex_toml(positions, radius, note))
        pov.write_text(R.pov_scene(positions, radius, note, *SIZE))
        png = lambda tag: OUT / f"trace-{nkeys}.{tag}.png"  # noqa: E731
        # The reference: 64 jittered rays in every pixel.
        ref = run_softex(toml, png("ref"), 64, 0.0)
        a_ref = R.read_rgba(png("ref"))[..., 3]
        entry = {"keys": nkeys, "radius": radius, "reference": ref}

        # One sample per pixel.
        povs, sfx = R.timed_pair(
            lambda: run_povray(pov, png("pov1"), POV_NO_AA),
            lambda: run_softex(toml, png("sfx1"), 1, AA_THRESHOLD),
            REPS,
        )
        a_p, a_s = R.read_rgba(png("pov1"))[..., 3], R.read_rgba(png("sfx1"))[..., 3]
        entry["one"] = {"povray": povs, "softex": sfx, "iou": R.iou(a_s, a_p),
                        "centroid_px": (R.centroid(a_p) - R.centroid(a_s)).tolist()}

        # Antialiased: POV-Ray once, softex at each candidate sample count.
        povs_aa = None
        aa = {}
        for n in AA_CANDIDATES:
            p_runs, s_runs = R.timed_pair(
                lambda: run_povray(pov, png("pova"), R.POV_AA),
                lambda n=n: run_softex(toml, png(f"sfx{n}"), n, AA_THRESHOLD),
                REPS,
            )
            povs_aa = (povs_aa or []) + p_runs
            a_s = R.read_rgba(png(f"sfx{n}"))[..., 3]
            aa[n] = {"softex": s_runs, "alpha": a_s}
        a_pa = R.read_rgba(png("pova"))[..., 3]
        edges = R.edge_errors(a_ref, {"povray": a_pa, **{f"softex{n}": aa[n]["alpha"] for n in AA_CANDIDATES}})
        matched = [n for n in AA_CANDIDATES if edges[f"softex{n}"]["mae"] <= edges["povray"]["mae"]]
        # Without a match, the candidate with the smallest edge error stands in (and says so).
        chosen = matched[0] if matched else min(AA_CANDIDATES, key=lambda n: edges[f"softex{n}"]["mae"])
        entry["aa"] = {
            "povray": povs_aa,
            "softex": {n: aa[n]["softex"] for n in AA_CANDIDATES},
            "edges": edges,
            "chosen": chosen,
            "matched": bool(matched),
            "iou": R.iou(aa[chosen]["alpha"], a_pa),
            "centroid_px": (R.centroid(a_pa) - R.centroid(aa[chosen]["alpha"])).tolist(),
        }
        for tag in ("one", "aa"):
            e = entry[tag]
            if e["iou"] < R.IOU_MIN:
                failures.append(f"{nkeys} keys ({tag}): IoU {e['iou']:.4f} < {R.IOU_MIN}")
            if np.hypot(*e["centroid_px"]) > R.CENTROID_MAX_PX:
                failures.append(f"{nkeys} keys ({tag}): coverage centroids {e['centroid_px']} px apart")
        results.append(entry)
        print(f"{nkeys} keys done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)

    total_s = time.perf_counter() - t0
    facts["other_cpu_s"] = other_cpu_seconds(cpu0)
    busy_frac = facts["other_cpu_s"] / ((os.cpu_count() or 1) * total_s)
    (OUT / "raytrace-results.json").write_text(
        json.dumps({"machine": facts, "total_s": total_s, "scenes": results}, indent=2,
                   default=lambda o: None)
    )
    table = make_table(results)
    print(table)
    if failures:
        print("\nCROSS-CHECK FAILED:\n  " + "\n  ".join(failures), file=sys.stderr)
        return 1
    if busy_frac > 0.05:
        print(f"\nwarning: other processes used {100 * busy_frac:.0f}% of the CPU during the run; "
              "the figures are disturbed (rerun on a quiet machine)", file=sys.stderr)
    write_benchmarks(table, facts, results, total_s, busy_frac)
    print(f"\nwrote {R.BENCHMARKS.relative_to(R.ROOT)} ({total_s:.0f} s)", file=sys.stderr)
    return 0


def ratio_cells(povs, sfx) -> tuple[str, str, str, float]:
    pw, sw = R.median_of(povs, "wall_s"), R.median_of(sfx, "wall_s")
    po = float(np.median([pov_own(r) for r in povs]))
    so = R.median_of(sfx, "trace_s")
    return (f"{pw:.2f} s ({po:.2f} s)", f"{sw:.2f} s ({so:.2f} s)", f"{pw / sw:.2f}× ({po / so:.2f}×)", pw / sw)


def make_table(results) -> str:
    rows = [
        "| scene | setting | POV-Ray wall (own) | softex wall (trace) | POV-Ray / softex wall (own times) "
        "| edge error POV-Ray / softex | IoU | target met? |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for r in results:
        name = f"{r['keys']} keys, R = {r['radius']}"
        p, s, q, ratio = ratio_cells(r["one"]["povray"], r["one"]["softex"])
        ok = "yes" if ratio >= TARGET_1SPP else f"no (< {TARGET_1SPP:g}×)"
        rows.append(f"| {name} | 1 sample/pixel | {p} | {s} | {q} | — | {r['one']['iou']:.4f} | {ok} |")
        aa = r["aa"]
        for n in AA_CANDIDATES:
            p, s, q, ratio = ratio_cells(aa["povray"], aa["softex"][n])
            e = aa["edges"]
            mark = (" (matched)" if aa["matched"] else " (closest; not matched)") if n == aa["chosen"] else ""
            ok = ("yes" if ratio >= TARGET_AA else f"no (< {TARGET_AA:g}×)") if n == aa["chosen"] else "—"
            iou_cell = f"{aa['iou']:.4f}" if n == aa["chosen"] else "—"
            rows.append(
                f"| {name} | AA, softex {n} rays{mark} | {p} | {s} | {q} | "
                f"{e['povray']['mae']:.4f} / {e[f'softex{n}']['mae']:.4f} | {iou_cell} | {ok} |"
            )
    return "\n".join(rows)


def write_benchmarks(table, facts, results, total_s, busy_frac):
    notes = []
    for r in results:
        aa = r["aa"]
        s = aa["softex"][aa["chosen"]][-1]
        notes.append(
            f"  - {r['keys']} keys: coverage centroids POV-Ray − softex {r['one']['centroid_px'][0]:+.3f}, "
            f"{r['one']['centroid_px'][1]:+.3f} px (1 sample), {aa['centroid_px'][0]:+.3f}, "
            f"{aa['centroid_px'][1]:+.3f} px (AA); {aa['edges']['edge_pixels']:,} edge pixels; softex at "
            f"{aa['chosen']} rays supersampled {s['supersampled']:,} pixels with {s['rays']:,} camera rays; "
            f"POV-Ray traced {aa['povray'][-1]['pixels_traced']:,} + {aa['povray'][-1]['aa_samples']:,} rays"
        )
    disturbed = (
        f"**Disturbed run**: other processes used {100 * busy_frac:.0f} % of the CPU time.\n\n"
        if busy_frac > 0.05 else ""
    )
    section = f"""## Ray tracer

`bench/run-raytrace.sh` (driver `bench/raytrace.py`; peer POV-Ray {facts['povray']}, Debian's
`povray` package, installed by the script).

- Scenes, view, light and materials: the renderer benchmark's (above), no shadows on either
  side, 640×480, 2 threads (POV-Ray `+WT2`, softex `RAYON_NUM_THREADS=2`).
- One sample per pixel: POV-Ray `-A`, softex `--samples 1`: one ray through each pixel centre.
- Antialiased: POV-Ray `{' '.join(R.POV_AA)}`; softex `--samples N --aa-threshold {AA_THRESHOLD}`
  (adaptive: N correlated multi-jittered rays where the centre ray and one of its 4-neighbours'
  differ by more than the threshold, the same sRGB + alpha measure as POV-Ray's, or the centre ray
  passes within a pixel of the surface). Edge quality is matched by measurement: the edge error (mean
  |α − α_ref| over partly covered pixels) against softex with 64 rays in every pixel; the ratio
  counts at the smallest N in {AA_CANDIDATES} with an edge error no larger than POV-Ray's
  ("matched" below; if none is, the N with the smallest error, marked "not matched"). softex's
  rays are jittered (one per cell of the n×n grid and of each axis' n²-cell grid), POV-Ray's
  corner grid is regular: at equal ray counts jitter trades aliasing for noise, which this mean
  error counts against it. A flagged pixel first traces its pattern's four corner rays and
  stops there when they agree with its centre; otherwise it traces the rays on the pattern's
  middle row and column (for odd n the centre ray serves for the middle cell), then the
  remaining rays of each quarter whose four corner rays disagree (a quarter whose corners agree
  takes their mean), much as POV-Ray refines sub-squares recursively (ray counts below); the
  rays of the flagged pixels of a 4×4 block share one walk of the key hierarchy.
- Wall time around each command (start-up, parse, trace, PNG), median of {REPS} runs after a
  warm-up, alternating; in brackets the renderers' own times (POV-Ray: parse + bounding + trace
  from its statistics, which excludes its ~0.7 s fixed start-up; softex: `trace` from its summary
  line). Targets (issue): ≥ {TARGET_1SPP:g}× at one sample, ≥ {TARGET_AA:g}× antialiased.
- Cross-checks (the script fails if one is broken): IoU of the coverage masks ≥ {R.IOU_MIN},
  coverage centroids within {R.CENTROID_MAX_PX} px, at both settings.
{chr(10).join(notes)}
- Machine: {facts['cpu']}, `nproc` = {facts['nproc']}; {facts['rustc']}. Run on {facts['date']},
  {total_s:.0f} s in all; 1-minute load average {facts['loadavg']} at the start; other processes
  used {facts['other_cpu_s']:.1f} CPU-s of the {(os.cpu_count() or 1) * total_s:.0f} available.

{disturbed}{table}
"""
    text = R.BENCHMARKS.read_text()
    minutes = max(1, round(total_s / 60))
    row = (f"| Ray tracer | `bench/run-raytrace.sh` | about {minutes} minute{'s' if minutes > 1 else ''} "
           "on 2 cores, after the first build and POV-Ray install |")
    if re.search(r"^\| Ray tracer \|.*$", text, re.M):
        text = re.sub(r"^\| Ray tracer \|.*$", row, text, count=1, flags=re.M)
    else:
        m = re.search(r"^\| benchmark \| command \| takes \|\n\| --- \| --- \| --- \|\n(?:\|.*\|\n)*", text, re.M)
        if m:
            text = text[: m.end()] + row + "\n" + text[m.end():]
    m = re.search(r"^## Ray tracer\s*$", text, re.M)
    if m:
        nxt = re.search(r"^## ", text[m.end():], re.M)
        end = m.end() + nxt.start() if nxt else len(text)
        text = text[: m.start()] + section + ("\n" if nxt else "") + text[end:]
    else:
        # After the renderer's section.
        m = re.search(r"^## Renderer\s*$", text, re.M)
        nxt = re.search(r"^## ", text[m.end():], re.M) if m else None
        if m and nxt:
            at = m.end() + nxt.start()
            text = text[:at] + section + "\n" + text[at:]
        else:
            text = text.rstrip("\n") + "\n\n" + section
    R.BENCHMARKS.write_text(text)


if __name__ == "__main__":
    sys.exit(main())
