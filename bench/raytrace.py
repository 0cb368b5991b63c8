#!/usr/bin/env python3
"""Ray-tracer benchmark: `softex render --renderer raytrace` side by side with POV-Ray 3.7
(ray tracing its `blob` primitive) on the renderer benchmark's scenes, 640x480, 2 threads.

Run through `bench/run-raytrace.sh` (installs POV-Ray and the venv, builds the release binary).

Scenes, camera, light, materials and the scene-file writers are the renderer benchmark's
(bench/softexbench/view.py): the field benchmark's 20, 200 and 2000 random keys with softex's
`kernel = "povray"`, so both trace the same surface (bench/render.py explains the camera match).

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
times (POV-Ray's parse + bounding + trace statistics; softex's `trace_s` from its summary,
`--summary json`).
Targets (issue 5): >= 3x faster than POV-Ray at one sample, >= 5x with antialiasing.

Checks (the script fails if one is broken): IoU of the coverage masks (alpha >= 1/2) of softex
and POV-Ray >= 0.97 and coverage centroids within 0.1 px, at both settings.

BENCH_SMOKE=1: the 20-key scene only, one run of each (figures to bench/out/smoke/).
"""

from __future__ import annotations

import sys

import numpy as np

from softexbench import env, images, report, runners, scenes
from softexbench import view as V
from softexbench.images import centroid, edge_errors, iou, read_alpha
from softexbench.machine import Run
from softexbench.timing import median_of, timed_pair

OUT = env.OUT / "raytrace"
SCRIPT = "bench/raytrace.py"
SCENES = env.smoke_subset(scenes.SCENES)
REPS = env.reps("RAYTRACE_BENCH_REPS", 7)
SIZE = (V.WIDTH, V.HEIGHT)
AA_CANDIDATES = [9, 16, 25, 36]
AA_THRESHOLD = 0.3
TARGET_1SPP = 3.0
TARGET_AA = 5.0


def run_softex(scene, out_png, samples: int, threshold: float) -> dict:
    """One `softex render --renderer raytrace`: wall and CPU time, and the figures of its JSON
    summary (camera rays, supersampled pixels, trace time)."""
    args = [str(scene), "-o", str(out_png), "--size", f"{SIZE[0]}x{SIZE[1]}", "--renderer", "raytrace"]
    args += ["--samples", str(samples), "--aa-threshold", repr(threshold), "--alpha"]
    run = runners.softex_render(args, V.THREADS)
    st = run["summary"]["stats"]
    return {
        "wall_s": run["wall_s"],
        "cpu_s": run["cpu_s"],
        "rays": st["trace"]["primary_rays"],
        "supersampled": st["trace"]["supersampled_pixels"],
        "trace_s": st["trace_s"],
        "summary": run["summary"],
    }


def run_povray(pov, out_png, aa: list[str]) -> dict:
    return runners.povray(pov, out_png, SIZE, aa, V.THREADS)


def main() -> int:
    runners.require_softex()
    runners.require_povray("bench/run-raytrace.sh")
    OUT.mkdir(parents=True, exist_ok=True)
    run = Run(povray=runners.povray_version())
    results, failures = [], []
    for nkeys, radius in SCENES:
        entry, fails = bench_scene(nkeys, radius)
        results.append(entry)
        failures += fails
        print(f"{nkeys} keys done ({run.elapsed():.0f} s)", file=sys.stderr)

    run.finish()
    report.save_results(OUT / "raytrace-results.json", run, scenes=results)
    table = make_table(results)
    report.conclude(run, table, failures)
    if failures:
        return 1
    path = report.write_section(
        "Ray tracer",
        section(table, run, results),
        "bench/run-raytrace.sh",
        report.takes_minutes(run.total_s, "the first build and POV-Ray install"),
        after="Renderer",
    )
    report.wrote(path, run)
    return 0


def bench_scene(nkeys, radius):
    """One scene: a reference, then POV-Ray and softex timed alternately at one sample per
    pixel and antialiased (softex at each candidate count), with the coverage checks: (the raw
    record, failed checks)."""
    positions = scenes.keys_for(nkeys)
    note = f"{nkeys} random keys (bench/render.py's scene), R = {radius!r}, POV-Ray kernel"
    toml, pov = OUT / f"trace-{nkeys}.toml", OUT / f"trace-{nkeys}.pov"
    toml.write_text(V.softex_toml(positions, radius, note, SCRIPT))
    pov.write_text(V.pov_scene(positions, radius, note, SCRIPT, *SIZE))
    png = lambda tag: OUT / f"trace-{nkeys}.{tag}.png"  # noqa: E731
    # The reference: 64 jittered rays in every pixel.
    ref = run_softex(toml, png("ref"), 64, 0.0)
    a_ref = read_alpha(png("ref"))
    entry = {"keys": nkeys, "radius": radius, "reference": ref}

    # One sample per pixel.
    povs, sfx = timed_pair(
        lambda: run_povray(pov, png("pov1"), runners.POV_NO_AA),
        lambda: run_softex(toml, png("sfx1"), 1, AA_THRESHOLD),
        REPS,
    )
    a_p, a_s = read_alpha(png("pov1")), read_alpha(png("sfx1"))
    entry["one"] = {
        "povray": povs,
        "softex": sfx,
        "iou": iou(a_s, a_p),
        "centroid_px": (centroid(a_p) - centroid(a_s)).tolist(),
    }

    # Antialiased: POV-Ray once, softex at each candidate sample count.
    povs_aa = []
    aa = {}
    for n in AA_CANDIDATES:
        p_runs, s_runs = timed_pair(
            lambda: run_povray(pov, png("pova"), runners.POV_AA),
            lambda n=n: run_softex(toml, png(f"sfx{n}"), n, AA_THRESHOLD),
            REPS,
        )
        povs_aa += p_runs
        aa[n] = {"softex": s_runs, "alpha": read_alpha(png(f"sfx{n}"))}
    a_pa = read_alpha(png("pova"))
    edges = edge_errors(a_ref, {"povray": a_pa, **{f"softex{n}": aa[n]["alpha"] for n in AA_CANDIDATES}})
    matched = [n for n in AA_CANDIDATES if edges[f"softex{n}"]["mae"] <= edges["povray"]["mae"]]
    # Without a match, the candidate with the smallest edge error stands in (and says so).
    chosen = matched[0] if matched else min(AA_CANDIDATES, key=lambda n: edges[f"softex{n}"]["mae"])
    entry["aa"] = {
        "povray": povs_aa,
        "softex": {n: aa[n]["softex"] for n in AA_CANDIDATES},
        "edges": edges,
        "chosen": chosen,
        "matched": bool(matched),
        "iou": iou(aa[chosen]["alpha"], a_pa),
        "centroid_px": (centroid(a_pa) - centroid(aa[chosen]["alpha"])).tolist(),
    }
    failures = []
    for tag in ("one", "aa"):
        e = entry[tag]
        if e["iou"] < images.IOU_MIN:
            failures.append(f"{nkeys} keys ({tag}): IoU {e['iou']:.4f} < {images.IOU_MIN}")
        if np.hypot(*e["centroid_px"]) > images.CENTROID_MAX_PX:
            failures.append(f"{nkeys} keys ({tag}): coverage centroids {e['centroid_px']} px apart")
    return entry, failures


def ratio_cells(povs, sfx) -> tuple[str, str, str, float]:
    pw, sw = median_of(povs, "wall_s"), median_of(sfx, "wall_s")
    po = float(np.median([runners.pov_own_s(r) for r in povs]))
    so = median_of(sfx, "trace_s")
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


def section(table, run, results) -> str:
    facts, total_s = run.facts, run.total_s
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
        f"**Disturbed run**: other processes used {100 * facts['busy_frac']:.0f} % of the CPU time.\n\n"
        if run.disturbed
        else ""
    )
    return f"""## Ray tracer

`bench/run-raytrace.sh` (driver `bench/raytrace.py`; peer POV-Ray {facts['povray']}, Debian's
`povray` package, installed by the script).

- Scenes, view, light and materials: the renderer benchmark's (above), no shadows on either
  side, 640×480, 2 threads (POV-Ray `+WT2`, softex `RAYON_NUM_THREADS=2`).
- One sample per pixel: POV-Ray `-A`, softex `--samples 1`: one ray through each pixel centre.
- Antialiased: POV-Ray `{' '.join(runners.POV_AA)}`; softex `--samples N --aa-threshold {AA_THRESHOLD}`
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
- Cross-checks (the script fails if one is broken): IoU of the coverage masks ≥ {images.IOU_MIN},
  coverage centroids within {images.CENTROID_MAX_PX} px, at both settings.
{chr(10).join(notes)}
- Machine: {facts['cpu']}, `nproc` = {facts['nproc']}; {facts['rustc']}. Run on {facts['date']},
  {total_s:.0f} s in all; 1-minute load average {facts['loadavg']} at the start; other processes
  used {facts['other_cpu_s']:.1f} CPU-s of the {facts['available_cpu_s']:.0f} available.

{disturbed}{table}
"""


if __name__ == "__main__":
    sys.exit(main())
