#!/usr/bin/env python3
"""Renderer benchmark: `softex render` (mesh + A-buffer raster + deferred shading) side by side
with POV-Ray 3.7 (ray tracing its `blob` primitive) on the same blob scenes.

Run through `bench/run-render.sh`, which installs POV-Ray (Debian's package), makes the venv
and builds the release binary first. The view and the twin scene files are in
bench/softexbench/view.py (shared with bench/raytrace.py).

Scenes: the field benchmark's random scenes (bench/field.py: 20, 200 and 2000 keys, positions
uniform in [0.2, 0.8]^3 from a fresh `np.random.default_rng(1)` per scene, R = 0.2, 0.1,
0.05, strength 1, magic 0.5), here with the POV-Ray kernel `(1 - (d/R)^2)^2` so that
softex's surface is POV-Ray's `blob { threshold 0.5 sphere { c, R, 1 } ... }` exactly. Both
scene files are written from the same key list (`repr` of each float, so the numbers are
identical), with the same camera, light, ambient term, background and plain colour.

Camera. softex: eye, look_at, up (+y), vertical fov; the image plane spans tan(fov/2)·W/H
along the camera's right vector r = normalize(forward x up) and tan(fov/2) along its up vector,
right-handed (x right, y up, z towards the viewer when looking down -z). POV-Ray:
`location E look_at L right -x*W/H up y angle A`. POV-Ray's `angle` is the HORIZONTAL fov (it
sets |direction| = |right|/2 / tan(A/2)), so A = 2 atan(W/H tan(fov/2)) gives the same vertical
extent as `up y` of length 1 against |right| = W/H. POV-Ray is left-handed: look_at rebuilds
right = sky x direction (= -r in our right-handed world) and keeps the sign that the original
`right` had relative to up x direction; `right -x*...` (the documented way to use right-handed
coordinates) turns that into +r, so the same coordinates go into both files and the image is not
mirrored. Both sample pixel (i, j) at the screen point (i + 1/2, j + 1/2) (checked: the
coverage centroids agree to ~0.01 px, reported below), so every POV-Ray primary ray is
softex's ray through the same point.

Antialiasing. POV-Ray: +A0.3 +AM2 +R3, jitter off (-J): a pixel's 4 corners are traced; where
any two differ by >= 0.3 (sum of |difference| over R, G, B and alpha, gamma-encoded) it is
split into 2x2 and then into 4x4 sub-squares, each the mean of its 4 corners (so at a
silhouette 5x5 corner samples, shared with neighbours: the trapezoid rule over the pixel on a
4x4 grid; elsewhere 2x2 corners). softex --samples 16: a 4x4 grid of sub-sample centres per
pixel for coverage and depth (the midpoint rule on the same 4x4 grid), one shading sample per
visible triangle per pixel. So both integrate a box filter over the pixel on a 4x4 grid at
silhouettes, and neither supersamples smooth shading. With +UA (alpha output) the background's
alpha differs from the object's by 1, so every silhouette pixel is refined to depth 3.

Timings: each command runs as a child of this process; wall time is measured around it
(process start, parse, mesh/trace, PNG write), median of REPS runs after one warm-up, POV-Ray
and softex alternating. POV-Ray's own parse + bounding + trace times come from its
statistics; softex's mesh / raster / shade times from its summary (`--summary json`).

Checks (the script fails if one is broken), for every scene: the coverage masks (alpha >= 1/2)
of the two 640x480 renders have IoU >= 0.97, and their coverage-weighted centroids are within
0.1 px (a mirrored, shifted or mis-scaled view fails one or the other). Edge quality is
reported (not checked): the mean |alpha - alpha_ref| over edge pixels, against a softex render
with 64 samples (8x8) and a mesh cell half the automatic one.

BENCH_SMOKE=1: the 20- and 200-key scenes only (the 200-key one makes the picture), one run
each (figures and picture to bench/out/smoke/).
"""

from __future__ import annotations

import shutil
import sys

import numpy as np

from softexbench import env, images, report, runners, scenes
from softexbench import view as V
from softexbench.images import centroid, edge_errors, iou, read_alpha
from softexbench.machine import Run
from softexbench.timing import median_of, timed_pair

OUT = env.OUT / "render"
SCRIPT = "bench/render.py"

SCENES = env.smoke_subset(scenes.SCENES, keep=2)
REPS = env.reps("RENDER_BENCH_REPS", 7)
SIZE = (V.WIDTH, V.HEIGHT)
SAMPLES = 16
REF_SAMPLES = 64
REF_CELL_DIVISOR = 2  # the reference mesh's cell: softex's automatic cell / 2
TARGET_RATIO = 10.0
PICTURE_KEYS = 200  # the scene shown side by side
PICTURE_SIZE = (320, 240)
HD = (1920, 1080)


# ---------------------------------------------------------------------------------------------
# Running the renderers
# ---------------------------------------------------------------------------------------------


def run_softex(scene, out_png, size, samples=SAMPLES, cell=None, alpha=True) -> dict:
    """One `softex render` (the default scene when `scene` is None): wall and CPU time, and the
    figures of its JSON summary."""
    args = [str(scene)] if scene is not None else []
    args += ["-o", str(out_png), "--size", f"{size[0]}x{size[1]}", "--samples", str(samples)]
    if cell is not None:
        args += ["--cell", f"{cell!r}"]
    if alpha:
        args.append("--alpha")
    run = runners.softex_render(args, V.THREADS)
    st = run["summary"]["stats"]
    figures = {k: st[k] for k in ("mesh_s", "raster_s", "shade_s")}
    return {
        "wall_s": run["wall_s"],
        "cpu_s": run["cpu_s"],
        "triangles": st["mesh"]["triangles"],
        "cell": st["mesh"]["cell"],
        **figures,
        "total_s": run["summary"]["total_s"],
        "summary": run["summary"],
    }


def run_povray(pov, out_png, size, alpha=True) -> dict:
    return runners.povray(pov, out_png, size, runners.POV_AA, V.THREADS, alpha=alpha)


# ---------------------------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------------------------


def main() -> int:
    runners.require_softex()
    runners.require_povray("bench/run-render.sh")
    OUT.mkdir(parents=True, exist_ok=True)
    env.IMAGES.mkdir(parents=True, exist_ok=True)
    run = Run(povray=runners.povray_version())
    results, failures = [], []

    # POV-Ray's fixed cost: an empty scene at 1x1 (start-up, its front end and back end
    # handing the job over, shut-down).
    empty = OUT / "empty.pov"
    empty.write_text("#version 3.7;\n")
    run_povray(empty, OUT / "empty.png", (1, 1))
    pov_empty = [run_povray(empty, OUT / "empty.png", (1, 1)) for _ in range(REPS)]

    for nkeys, radius in SCENES:
        result, fails = bench_scene(nkeys, radius)
        results.append(result)
        failures += fails
        povs, sfx = result["povray"], result["softex"]
        print(
            f"{nkeys} keys: POV-Ray {median_of(povs, 'wall_s'):.2f} s, softex {median_of(sfx, 'wall_s'):.2f} s, "
            f"IoU {result['check']['iou']:.4f} ({run.elapsed():.0f} s)",
            file=sys.stderr,
        )

    # The default scene at 1920x1080 (no peer).
    hd_png = OUT / "default-1920x1080.png"
    run_softex(None, hd_png, HD, alpha=False)  # warm-up
    hd_runs = [run_softex(None, hd_png, HD, alpha=False) for _ in range(REPS)]

    run.finish()
    report.save_results(
        OUT / "render-results.json", run, povray_empty_scene=pov_empty, scenes=results, default_hd=hd_runs
    )
    table = make_table(results)
    report.conclude(run, table + "\n" + hd_line(hd_runs), failures)
    if failures:
        return 1
    path = report.write_section(
        "Renderer",
        section(table, run, results, hd_runs, pov_empty),
        "bench/run-render.sh",
        report.takes_minutes(run.total_s, "the first build and POV-Ray install"),
    )
    report.wrote(path, run)
    return 0


def bench_scene(nkeys, radius):
    """One scene: POV-Ray and softex timed alternately, a softex reference, the coverage
    checks, and (for PICTURE_KEYS) the side-by-side picture: (the raw record, failed checks)."""
    positions = scenes.keys_for(nkeys)
    note = (
        f"{nkeys} random keys: positions uniform in [0.2, 0.8]^3 (numpy default_rng(1)), "
        f"R = {radius!r}, strength {V.STRENGTH!r}, threshold {V.MAGIC!r}, POV-Ray kernel"
    )
    toml = OUT / f"render-{nkeys}.toml"
    pov = OUT / f"render-{nkeys}.pov"
    toml.write_text(V.softex_toml(positions, radius, note, SCRIPT))
    pov.write_text(V.pov_scene(positions, radius, note, SCRIPT, *SIZE))
    sfx_png, pov_png = OUT / f"render-{nkeys}.softex.png", OUT / f"render-{nkeys}.povray.png"

    povs, sfx = timed_pair(lambda: run_povray(pov, pov_png, SIZE), lambda: run_softex(toml, sfx_png, SIZE), REPS)
    a_sfx, a_pov = read_alpha(sfx_png), read_alpha(pov_png)
    cell = sfx[-1]["cell"]
    ref_png = OUT / f"render-{nkeys}.ref.png"
    ref = run_softex(toml, ref_png, SIZE, samples=REF_SAMPLES, cell=cell / REF_CELL_DIVISOR)
    a_ref = read_alpha(ref_png)
    check = {
        "iou": iou(a_sfx, a_pov),
        "iou_softex_ref": iou(a_sfx, a_ref),
        "iou_povray_ref": iou(a_pov, a_ref),
        "coverage_px": {"softex": float(a_sfx.sum()), "povray": float(a_pov.sum()), "ref": float(a_ref.sum())},
        "edges": edge_errors(a_ref, {"softex": a_sfx, "povray": a_pov}),
        "centroid_offset_px": (centroid(a_pov) - centroid(a_sfx)).tolist(),
    }
    failures = []
    if check["iou"] < images.IOU_MIN:
        failures.append(f"{nkeys} keys: IoU of the coverage masks {check['iou']:.4f} < {images.IOU_MIN}")
    if np.hypot(*check["centroid_offset_px"]) > images.CENTROID_MAX_PX:
        failures.append(f"{nkeys} keys: coverage centroids {check['centroid_offset_px']} px apart")

    if nkeys == PICTURE_KEYS:
        pw, ph = PICTURE_SIZE
        pic_toml = OUT / f"render-{nkeys}-small.toml"
        pic_pov = OUT / f"render-{nkeys}-small.pov"
        pic_toml.write_text(V.softex_toml(positions, radius, note, SCRIPT))
        pic_pov.write_text(V.pov_scene(positions, radius, note, SCRIPT, pw, ph, transparent=False))
        s_small = env.IMAGES / f"render-{nkeys}-softex.png"
        p_small = env.IMAGES / f"render-{nkeys}-povray.png"
        run_softex(pic_toml, s_small, PICTURE_SIZE, alpha=False)
        run_povray(pic_pov, OUT / "small.povray.png", PICTURE_SIZE, alpha=False)
        shutil.copyfile(OUT / "small.povray.png", p_small)
        images.side_by_side(s_small, p_small, env.IMAGES / f"render-{nkeys}-side-by-side.png")

    result = {"keys": nkeys, "radius": radius, "povray": povs, "softex": sfx, "reference": ref, "check": check}
    return result, failures


def make_table(results) -> str:
    rows = []
    for r in results:
        p, s, c = r["povray"], r["softex"], r["check"]
        pw, sw = median_of(p, "wall_s"), median_of(s, "wall_s")
        ratio = pw / sw
        met = "yes" if ratio >= TARGET_RATIO else f"no (< {TARGET_RATIO:g}×)"
        pov_own = pov_own_s(p)
        sfx_own = softex_own_s(s)
        e = c["edges"]
        rows.append(
            f"| {r['keys']} keys, R = {r['radius']} "
            f"| {pw:.2f} s ({pov_own:.2f} s) "
            f"| {sw:.2f} s ({median_of(s, 'mesh_s'):.2f} + {median_of(s, 'raster_s'):.2f} + "
            f"{median_of(s, 'shade_s'):.2f} s) "
            f"| {ratio:.2f}× ({pov_own / sfx_own:.2f}×) "
            f"| {s[-1]['triangles']:,} "
            f"| {c['iou']:.4f} "
            f"| {e['softex']['mae']:.3f} / {e['povray']['mae']:.3f} "
            f"| {met} |"
        )
    return "\n".join(
        [
            "| scene | POV-Ray wall (parse + bounding + trace) | softex wall (mesh + raster + shade) "
            "| POV-Ray / softex wall (own times) | triangles | IoU | edge error softex / POV-Ray | target met? |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
            *rows,
        ]
    )


def pov_own_s(runs) -> float:
    return float(np.median([runners.pov_own_s(r) for r in runs]))


def softex_own_s(runs) -> float:
    return float(np.median([r["mesh_s"] + r["raster_s"] + r["shade_s"] for r in runs]))


def hd_line(hd_runs) -> str:
    return (
        f"Default scene (`softex render`, no scene file), 1920×1080, 16 samples: "
        f"{median_of(hd_runs, 'wall_s'):.2f} s wall (mesh {median_of(hd_runs, 'mesh_s'):.2f} s, "
        f"raster {median_of(hd_runs, 'raster_s'):.2f} s, shade {median_of(hd_runs, 'shade_s'):.2f} s), "
        f"{hd_runs[-1]['triangles']:,} triangles (cell {hd_runs[-1]['cell']:.4f})."
    )


def share(runs, key, pct=True):
    v = 100 * median_of(runs, key) / median_of(runs, "wall_s")
    return f"{v:.0f} %" if pct else v


def section(table, run, results, hd_runs, pov_empty) -> str:
    facts, total_s = run.facts, run.total_s
    notes = []
    for r in results:
        c = r["check"]
        e = c["edges"]
        pov = r["povray"][-1]
        notes.append(
            f"  - {r['keys']} keys: IoU softex/POV-Ray {c['iou']:.4f}, softex/reference "
            f"{c['iou_softex_ref']:.4f}, POV-Ray/reference {c['iou_povray_ref']:.4f}; coverage centroid "
            f"POV-Ray − softex ({c['centroid_offset_px'][0]:+.3f}, {c['centroid_offset_px'][1]:+.3f}) px; covered pixels "
            f"{c['coverage_px']['softex']:,.0f} / {c['coverage_px']['povray']:,.0f} / "
            f"{c['coverage_px']['ref']:,.0f} (softex / POV-Ray / reference); {e['edge_pixels']:,} edge "
            f"pixels, mean alpha − reference {e['softex']['bias']:+.3f} (softex), "
            f"{e['povray']['bias']:+.3f} (POV-Ray); POV-Ray traced {pov['pixels_traced']:,} corner "
            f"rays + {pov['aa_samples']:,} AA samples; CPU time per render (median) "
            f"{median_of(r['povray'], 'cpu_s'):.2f} s POV-Ray, {median_of(r['softex'], 'cpu_s'):.2f} s softex; "
            f"softex's wall: mesh {share(r['softex'], 'mesh_s')}, raster {share(r['softex'], 'raster_s')}, "
            f"shade {share(r['softex'], 'shade_s')}, the rest (start-up, parsing, field set-up, PNG) "
            f"{100 - sum(share(r['softex'], k, pct=False) for k in ('mesh_s', 'raster_s', 'shade_s')):.0f} %"
        )
    pic = f"render-{PICTURE_KEYS}"
    disturbed = (
        f"**Disturbed run:** other processes used {100 * facts['busy_frac']:.0f}% of the machine's CPU time while "
        "it ran; both renderers were slowed, by amounts that need not be equal. Rerun "
        "`bench/run-render.sh` on a quiet machine.\n\n"
        if run.disturbed
        else ""
    )
    return f"""## Renderer

`bench/run-render.sh` (driver `bench/render.py`; peer POV-Ray {facts['povray']}, Debian's
`povray` package, installed by the script).

- Scenes: the field benchmark's 20, 200 and 2000 random keys (same positions: uniform in
  [0.2, 0.8]³, a fresh `numpy.random.default_rng(1)` per scene), R = 0.2, 0.1, 0.05, strength 1,
  threshold (magic) 0.5, with softex's `kernel = "povray"`, `s·(1 − (d/R)²)²`, which is POV-Ray's
  `blob {{ threshold 0.5 sphere {{ c, R, 1 }} … }}` density: the same surface. Both files are
  written from one key list (`bench/out/render/render-N.toml` and `.pov`).
- View: 640×480, eye {np.round(V.EYE, 4).tolist()} looking at (0.5, 0.5, 0.5), up +y, vertical
  fov {V.FOV_Y:g}°; one white point light at {V.LIGHT.tolist()} (no fall-off, no shadows:
  `no_shadow` on the POV-Ray blob, as softex has none); ambient {V.AMBIENT}, diffuse {V.DIFFUSE}, specular
  {V.SPECULAR} with Blinn exponent {V.SHININESS:g} (POV-Ray `roughness` 1/{V.SHININESS:g}); plain
  colour `{V.SURFACE}` on `{V.BACKGROUND}` (POV-Ray `assumed_gamma 1`, the linear values, sRGB PNG).
- Camera match: POV-Ray `location E look_at L right -x*W/H up y angle A` with
  A = 2·atan(W/H·tan(fov/2)): `angle` is POV-Ray's horizontal fov, set against the right vector's
  length W/H, so `up y` spans the same vertical fov as softex's. POV-Ray is left-handed; its
  look_at keeps the handedness of the `right` it is given, and `-x` makes it right-handed, so
  both files use the same coordinates and the image is not mirrored. Both sample pixel (i, j) at
  (i + ½, j + ½); checked by the IoU and by the coverage centroids (below, within
  {images.CENTROID_MAX_PX} px or the script fails).
- Antialiasing: POV-Ray `{' '.join(runners.POV_AA)}` (adaptive, method 2, depth 3, no jitter, +UA alpha):
  at a silhouette a pixel is split to 4×4 sub-squares, each the mean of its corners (5×5 rays,
  the trapezoid rule on a 4×4 grid), elsewhere the mean of the 4 corners; softex `--samples 16`:
  coverage and depth on a 4×4 grid of sub-sample centres (the midpoint rule on the same grid),
  shading once per visible triangle per pixel. Both box-filter the pixel on a 4×4 grid at edges
  and neither supersamples smooth shading. Edge error: mean |α − α_ref| over the pixels partly
  covered in any of the three, against softex with `--samples 64` (8×8) and a mesh cell ½ of
  the automatic one.
- Threads: POV-Ray `+WT{V.THREADS}`, softex `RAYON_NUM_THREADS={V.THREADS}`. Both run as children of
  the driver, one at a time, alternating; wall time around each command (start-up, parse,
  mesh or trace, PNG write), median of {REPS} runs after a warm-up each. In brackets: POV-Ray's
  own parse + bounding + trace times (its statistics), softex's mesh + raster + shade times (its
  summary line). Target (issue): softex ≥ {TARGET_RATIO:g}× faster than POV-Ray end to end.
- POV-Ray's fixed cost, an empty scene at 1×1 with the same options: {median_of(pov_empty, 'wall_s'):.2f} s
  wall, {median_of(pov_empty, 'cpu_s'):.2f} CPU-s (mostly waiting between its front end and back end).
- Cross-checks (the script fails if one is broken): IoU of the coverage masks (α ≥ ½) ≥ {images.IOU_MIN};
  coverage centroids within {images.CENTROID_MAX_PX} px.
{chr(10).join(notes)}
- Machine: {facts['cpu']}, `nproc` = {facts['nproc']}; {facts['rustc']}; Python
  {facts['python']}. Run on {facts['date']}, {total_s:.0f} s in all; 1-minute load average
  {facts['loadavg']} at the start, and other processes used {facts['other_cpu_s']:.1f} CPU-s of the
  {facts['available_cpu_s']:.0f} available during the run.

{disturbed}{table}

{hd_line(hd_runs)}

The {PICTURE_KEYS}-key scene at 320×240, softex (left) and POV-Ray (right), same settings:

![softex and POV-Ray, {PICTURE_KEYS} keys](docs/images/bench/{pic}-side-by-side.png)
"""


if __name__ == "__main__":
    sys.exit(main())
