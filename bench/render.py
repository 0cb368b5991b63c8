#!/usr/bin/env python3
"""Renderer benchmark: `softex render` (mesh + A-buffer raster + deferred shading) side by side
with POV-Ray 3.7 (ray tracing its `blob` primitive) on the same blob scenes.

Run through `bench/run-render.sh`, which installs POV-Ray (Debian's package), makes the venv
and builds the release binary first.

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
statistics; softex's mesh / raster / shade times from its summary line.

Checks (the script fails if one is broken), for every scene: the coverage masks (alpha >= 1/2)
of the two 640x480 renders have IoU >= 0.97, and their coverage-weighted centroids are within
0.1 px (a mirrored, shifted or mis-scaled view fails one or the other). Edge quality is
reported (not checked): the mean |alpha - alpha_ref| over edge pixels, against a softex render
with 64 samples (8x8) and a mesh cell half the automatic one.
"""

from __future__ import annotations

import json
import math
import os
import re
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from field import SCENES, cpu_seconds, machine_facts, other_cpu_seconds  # noqa: E402

ROOT = HERE.parent
OUT = HERE / "out" / "render"
BIN = ROOT / "target" / "release" / "softex"
BENCHMARKS = ROOT / "BENCHMARKS.md"
IMAGES = ROOT / "docs" / "images" / "bench"

REPS = int(os.environ.get("RENDER_BENCH_REPS", "7"))
THREADS = 2
WIDTH, HEIGHT = 640, 480
SAMPLES = 16
REF_SAMPLES = 64
REF_CELL_DIVISOR = 2  # the reference mesh's cell: softex's automatic cell / 2
POV_AA = ["+A0.3", "+AM2", "+R3", "-J"]
TARGET_RATIO = 10.0
IOU_MIN = 0.97
CENTROID_MAX_PX = 0.1
PICTURE_KEYS = 200  # the scene shown side by side
PICTURE_SIZE = (320, 240)
HD = (1920, 1080)

MAGIC = 0.5
STRENGTH = 1.0

# Camera, light and materials (world coordinates of softex: right-handed, y up).
LOOK_AT = np.array([0.5, 0.5, 0.5])
VIEW_FROM = np.array([0.45, 0.35, 1.0])  # direction from look_at to the eye
DISTANCE = 2.4
EYE = LOOK_AT + VIEW_FROM / np.linalg.norm(VIEW_FROM) * DISTANCE
UP = np.array([0.0, 1.0, 0.0])
FOV_Y = 30.0  # degrees, vertical
LIGHT = np.array([-1.5, 3.5, 3.0])  # point light, white, no fall-off, no shadows
BACKGROUND = "#1d2330"
SURFACE = "#d9c7ab"
AMBIENT = 0.1
DIFFUSE = 0.8
SPECULAR = 0.3
SHININESS = 40.0  # POV-Ray roughness = 1 / shininess


def srgb_to_linear(c: float) -> float:
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def hex_linear(h: str) -> list[float]:
    return [srgb_to_linear(int(h[i : i + 2], 16) / 255.0) for i in (1, 3, 5)]


def keys_for(nkeys: int) -> np.ndarray:
    """The field benchmark's key positions (bench/field.py, draw 1)."""
    rng = np.random.default_rng(1)
    return rng.uniform(0.2, 0.8, size=(nkeys, 3))


# ---------------------------------------------------------------------------------------------
# Scene files
# ---------------------------------------------------------------------------------------------


def v3(v) -> str:
    return ", ".join(f"{float(x)!r}" for x in v)


def pov_v3(v) -> str:
    # Fixed-point: POV-Ray's tokenizer takes it without question; 17 decimals keep every bit
    # of the camera vectors that matters.
    return "<" + ", ".join(f"{float(x):.17f}" for x in v) + ">"


def softex_toml(positions: np.ndarray, radius: float, note: str) -> str:
    lines = [
        f"# {note}",
        "# Written by bench/render.py; the POV-Ray twin is the .pov file of the same name.",
        f"magic = {MAGIC!r}",
        'kernel = "povray"',
        f'background = "{BACKGROUND}"',
        f"ambient = [{AMBIENT!r}, {AMBIENT!r}, {AMBIENT!r}]",
        "",
        "[camera]",
        f"position = [{v3(EYE)}]",
        f"look_at = [{v3(LOOK_AT)}]",
        f"up = [{v3(UP)}]",
        f"fov = {FOV_Y!r}",
        "",
        "[[light]]",
        'type = "point"',
        f"position = [{v3(LIGHT)}]",
        "color = [1.0, 1.0, 1.0]",
        "",
        "[surface]",
        f'color = {{ type = "solid", color = "{SURFACE}" }}',
        f"diffuse = {DIFFUSE!r}",
        f"specular = {SPECULAR!r}",
        f"shininess = {SHININESS!r}",
        "",
    ]
    for p in positions.tolist():
        lines += ["[[key]]", f"position = [{v3(p)}]", f"radius = {radius!r}", f"strength = {STRENGTH!r}", ""]
    return "\n".join(lines)


def pov_angle(width: int, height: int) -> float:
    """POV-Ray's `angle` (horizontal fov, degrees) for softex's vertical FOV_Y at W x H."""
    return math.degrees(2 * math.atan(width / height * math.tan(math.radians(FOV_Y) / 2)))


def pov_scene(
    positions: np.ndarray, radius: float, note: str, width: int, height: int, transparent: bool = True
) -> str:
    assert UP.tolist() == [0.0, 1.0, 0.0], "the POV-Ray camera below assumes up = +y (its sky)"
    s = hex_linear(SURFACE)
    bg = hex_linear(BACKGROUND)
    lines = [
        f"// {note}",
        "// Written by bench/render.py from the same key list as the softex .toml of the same name.",
        "#version 3.7;",
        "global_settings { assumed_gamma 1.0 ambient_light rgb 1 }",
        # transmit 1: transparent in the +UA alpha channel (but black without +UA, so the
        # picture for people uses the opaque colour).
        f"background {{ rgbt <{', '.join(f'{c:.17f}' for c in bg)}, {1 if transparent else 0}> }}",
        "// angle: horizontal fov = 2 atan(W/H tan(vertical fov / 2)); right -x: right-handed.",
        "camera {",
        "  perspective",
        f"  location {pov_v3(EYE)}",
        f"  right -x*{width}/{height}",
        "  up y",
        f"  angle {pov_angle(width, height):.15f}",
        f"  look_at {pov_v3(LOOK_AT)}",
        "}",
        # No shadows, as softex has none: `no_shadow` on the object (a `shadowless` light
        # would also drop the highlights).
        f"light_source {{ {pov_v3(LIGHT)} color rgb 1 }}",
        f"blob {{",
        f"  threshold {MAGIC!r}",
    ]
    for p in positions.tolist():
        lines.append(f"  sphere {{ <{v3(p)}>, {radius!r}, {STRENGTH!r} }}")
    lines += [
        f"  pigment {{ rgb {pov_v3(s)} }}",
        f"  finish {{ ambient {AMBIENT!r} diffuse {DIFFUSE!r} specular {SPECULAR!r} "
        f"roughness {1 / SHININESS!r} }}",
        "  no_shadow",
        "}",
        "",
    ]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Running the renderers
# ---------------------------------------------------------------------------------------------

SOFTEX_LINE = re.compile(
    r"(\d+)×(\d+), (\d+) samples/pixel, (\d+) triangles \(cell ([\d.eE+-]+)\), "
    r"mesh ([\d.]+) s, raster ([\d.]+) s, shade ([\d.]+) s, total ([\d.]+) s"
)
POV_TIME = re.compile(r"(Parse|Bounding|Trace) Time:.*?\(([\d.]+) seconds\)")


def run_child(cmd, **kw):
    """Run `cmd`; (result, wall seconds, CPU seconds of the child and its descendants)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, **kw)
    wall = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return res, wall, cpu


def run_softex(scene, out_png, size, samples=SAMPLES, cell=None, alpha=True) -> dict:
    cmd = [str(BIN), "render"]
    if scene is not None:
        cmd.append(str(scene))
    cmd += ["-o", str(out_png), "--size", f"{size[0]}x{size[1]}", "--samples", str(samples)]
    if cell is not None:
        cmd += ["--cell", f"{cell!r}"]
    if alpha:
        cmd.append("--alpha")
    env = dict(os.environ, RAYON_NUM_THREADS=str(THREADS))
    res, wall, cpu = run_child(cmd, env=env)
    if res.returncode != 0:
        sys.exit(f"softex failed ({' '.join(cmd)}):\n{res.stderr}")
    m = SOFTEX_LINE.search(res.stderr)
    if not m:
        sys.exit(f"no summary line from softex:\n{res.stderr}")
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "triangles": int(m.group(4)),
        "cell": float(m.group(5)),
        "mesh_s": float(m.group(6)),
        "raster_s": float(m.group(7)),
        "shade_s": float(m.group(8)),
        "total_s": float(m.group(9)),
    }


def run_povray(pov: Path, out_png: Path, size, alpha=True) -> dict:
    # POV-Ray's I/O restrictions (Debian's povray.conf) allow writing below the current
    # directory: run it in the output folder with relative names.
    cmd = [
        "povray",
        f"+I{pov.name}",
        f"+O{out_png.name}",
        f"+W{size[0]}",
        f"+H{size[1]}",
        *POV_AA,
        "+UA" if alpha else "-UA",
        "+FN8",
        "File_Gamma=sRGB",
        "-D",
        f"+WT{THREADS}",
    ]
    assert out_png.parent == pov.parent
    out_png.unlink(missing_ok=True)
    res, wall, cpu = run_child(cmd, cwd=pov.parent)
    if res.returncode != 0 or not out_png.exists():
        sys.exit(f"POV-Ray failed ({' '.join(cmd)}):\n{res.stderr[-3000:]}")
    times = {k.lower() + "_s": float(v) for k, v in POV_TIME.findall(res.stderr)}
    samples = re.search(r"Pixels:\s+(\d+)\s+Samples:\s+(\d+)", res.stderr)
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        **times,
        "pixels_traced": int(samples.group(1)) if samples else None,
        "aa_samples": int(samples.group(2)) if samples else None,
    }


def timed_pair(pov_fn, softex_fn, reps):
    """Warm-up each, then `reps` alternating runs; the per-run dicts of each."""
    pov_fn()
    softex_fn()
    povs, sfx = [], []
    for _ in range(reps):
        povs.append(pov_fn())
        sfx.append(softex_fn())
    return povs, sfx


def median_of(runs, key):
    vals = [r[key] for r in runs if r.get(key) is not None]
    return float(np.median(vals)) if vals else float("nan")


# ---------------------------------------------------------------------------------------------
# Images
# ---------------------------------------------------------------------------------------------


def read_rgba(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"), dtype=np.float64) / 255.0


def iou(a: np.ndarray, b: np.ndarray) -> float:
    ma, mb = a >= 0.5, b >= 0.5
    union = np.count_nonzero(ma | mb)
    return np.count_nonzero(ma & mb) / union if union else 1.0


def centroid(a: np.ndarray) -> np.ndarray:
    """Coverage-weighted centroid (x, y) in pixels."""
    y, x = np.mgrid[: a.shape[0], : a.shape[1]]
    return np.array([(a * x).sum(), (a * y).sum()]) / a.sum()


def edge_errors(ref: np.ndarray, tests: dict[str, np.ndarray]) -> dict:
    """Mean |alpha - alpha_ref| over the edge pixels: those where the reference or any test
    image is partly covered (0 < alpha < 1 at 8 bits)."""
    partial = lambda a: (a > 0.5 / 255) & (a < 1 - 0.5 / 255)  # noqa: E731
    edge = partial(ref)
    for a in tests.values():
        edge |= partial(a)
    n = int(np.count_nonzero(edge))
    out = {"edge_pixels": n}
    for name, a in tests.items():
        d = a[edge] - ref[edge]
        out[name] = {"mae": float(np.mean(np.abs(d))) if n else 0.0, "bias": float(np.mean(d)) if n else 0.0}
    return out


def side_by_side(left: Path, right: Path, out: Path, gap: int = 4):
    a = np.asarray(Image.open(left).convert("RGB"))
    b = np.asarray(Image.open(right).convert("RGB"))
    h = max(a.shape[0], b.shape[0])
    canvas = np.full((h, a.shape[1] + gap + b.shape[1], 3), 255, dtype=np.uint8)
    canvas[: a.shape[0], : a.shape[1]] = a
    canvas[: b.shape[0], a.shape[1] + gap :] = b
    Image.fromarray(canvas).save(out, optimize=True)


# ---------------------------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------------------------


def povray_version() -> str:
    try:
        res = subprocess.run(["povray", "--version"], capture_output=True, text=True)
        m = re.search(r"POV-Ray (\S+)", res.stdout + res.stderr)
        return m.group(1) if m else "unknown"
    except OSError:
        return "missing"


def main() -> int:
    if not BIN.exists():
        sys.exit(f"missing {BIN}: build it with `cargo build --release -p softex-cli`")
    if shutil.which("povray") is None:
        sys.exit("povray is not installed: run bench/run-render.sh (apt-get install povray)")
    OUT.mkdir(parents=True, exist_ok=True)
    IMAGES.mkdir(parents=True, exist_ok=True)
    facts = machine_facts()
    facts["povray"] = povray_version()
    cpu0 = cpu_seconds()
    t_start = time.perf_counter()
    size = (WIDTH, HEIGHT)
    results, failures = [], []

    # POV-Ray's fixed cost: an empty scene at 1x1 (start-up, its front end and back end
    # handing the job over, shut-down).
    empty = OUT / "empty.pov"
    empty.write_text("#version 3.7;\n")
    run_povray(empty, OUT / "empty.png", (1, 1))
    pov_empty = [run_povray(empty, OUT / "empty.png", (1, 1)) for _ in range(REPS)]

    for nkeys, radius in SCENES:
        positions = keys_for(nkeys)
        note = (
            f"{nkeys} random keys: positions uniform in [0.2, 0.8]^3 (numpy default_rng(1)), "
            f"R = {radius!r}, strength {STRENGTH!r}, threshold {MAGIC!r}, POV-Ray kernel"
        )
        toml = OUT / f"render-{nkeys}.toml"
        pov = OUT / f"render-{nkeys}.pov"
        toml.write_text(softex_toml(positions, radius, note))
        pov.write_text(pov_scene(positions, radius, note, *size))
        sfx_png, pov_png = OUT / f"render-{nkeys}.softex.png", OUT / f"render-{nkeys}.povray.png"

        povs, sfx = timed_pair(
            lambda: run_povray(pov, pov_png, size), lambda: run_softex(toml, sfx_png, size), REPS
        )
        a_sfx, a_pov = read_rgba(sfx_png)[..., 3], read_rgba(pov_png)[..., 3]
        cell = sfx[-1]["cell"]
        ref_png = OUT / f"render-{nkeys}.ref.png"
        ref = run_softex(toml, ref_png, size, samples=REF_SAMPLES, cell=cell / REF_CELL_DIVISOR)
        a_ref = read_rgba(ref_png)[..., 3]
        check = {
            "iou": iou(a_sfx, a_pov),
            "iou_softex_ref": iou(a_sfx, a_ref),
            "iou_povray_ref": iou(a_pov, a_ref),
            "coverage_px": {"softex": float(a_sfx.sum()), "povray": float(a_pov.sum()), "ref": float(a_ref.sum())},
            "edges": edge_errors(a_ref, {"softex": a_sfx, "povray": a_pov}),
            "centroid_offset_px": (centroid(a_pov) - centroid(a_sfx)).tolist(),
        }
        if check["iou"] < IOU_MIN:
            failures.append(f"{nkeys} keys: IoU of the coverage masks {check['iou']:.4f} < {IOU_MIN}")
        if np.hypot(*check["centroid_offset_px"]) > CENTROID_MAX_PX:
            failures.append(f"{nkeys} keys: coverage centroids {check['centroid_offset_px']} px apart")

        if nkeys == PICTURE_KEYS:
            pw, ph = PICTURE_SIZE
            pic_toml = OUT / f"render-{nkeys}-small.toml"
            pic_pov = OUT / f"render-{nkeys}-small.pov"
            pic_toml.write_text(softex_toml(positions, radius, note))
            pic_pov.write_text(pov_scene(positions, radius, note, pw, ph, transparent=False))
            s_small, p_small = IMAGES / f"render-{nkeys}-softex.png", IMAGES / f"render-{nkeys}-povray.png"
            run_softex(pic_toml, s_small, PICTURE_SIZE, alpha=False)
            run_povray(pic_pov, OUT / "small.povray.png", PICTURE_SIZE, alpha=False)
            shutil.copyfile(OUT / "small.povray.png", p_small)
            side_by_side(s_small, p_small, IMAGES / f"render-{nkeys}-side-by-side.png")

        results.append({"keys": nkeys, "radius": radius, "povray": povs, "softex": sfx, "reference": ref, "check": check})
        print(
            f"{nkeys} keys: POV-Ray {median_of(povs, 'wall_s'):.2f} s, softex {median_of(sfx, 'wall_s'):.2f} s, "
            f"IoU {check['iou']:.4f} ({time.perf_counter() - t_start:.0f} s)",
            file=sys.stderr,
        )

    # The default scene at 1920x1080 (no peer).
    hd_png = OUT / "default-1920x1080.png"
    run_softex(None, hd_png, HD, alpha=False)  # warm-up
    hd_runs = [run_softex(None, hd_png, HD, alpha=False) for _ in range(REPS)]

    total_s = time.perf_counter() - t_start
    facts["other_cpu_s"] = other_cpu_seconds(cpu0)
    (OUT / "render-results.json").write_text(
        json.dumps(
            {
                "machine": facts,
                "total_s": total_s,
                "povray_empty_scene": pov_empty,
                "scenes": results,
                "default_hd": hd_runs,
            },
            indent=2,
        )
    )
    table = make_table(results)
    print(table)
    print(hd_line(hd_runs))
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
    write_benchmarks(table, facts, results, hd_runs, pov_empty, total_s)
    print(f"\nwrote {BENCHMARKS.relative_to(ROOT)} ({total_s:.0f} s)", file=sys.stderr)
    return 0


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
    return float(np.median([r.get("parse_s", 0) + r.get("bounding_s", 0) + r.get("trace_s", 0) for r in runs]))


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


ROW = "| Renderer | `bench/run-render.sh` | about {minutes} on 2 cores, after the first build and POV-Ray install |"


def write_benchmarks(table, facts, results, hd_runs, pov_empty, total_s):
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
    minutes = max(1, round(total_s / 60))
    pic = f"render-{PICTURE_KEYS}"
    frac = facts.get("busy_frac", 0.0)
    disturbed = (
        f"**Disturbed run:** other processes used {100 * frac:.0f}% of the machine's CPU time while "
        "it ran; both renderers were slowed, by amounts that need not be equal. Rerun "
        "`bench/run-render.sh` on a quiet machine.\n\n"
        if frac > 0.05
        else ""
    )
    section = f"""## Renderer

`bench/run-render.sh` (driver `bench/render.py`; peer POV-Ray {facts['povray']}, Debian's
`povray` package, installed by the script).

- Scenes: the field benchmark's 20, 200 and 2000 random keys (same positions: uniform in
  [0.2, 0.8]³, a fresh `numpy.random.default_rng(1)` per scene), R = 0.2, 0.1, 0.05, strength 1,
  threshold (magic) 0.5, with softex's `kernel = "povray"`, `s·(1 − (d/R)²)²`, which is POV-Ray's
  `blob {{ threshold 0.5 sphere {{ c, R, 1 }} … }}` density: the same surface. Both files are
  written from one key list (`bench/out/render/render-N.toml` and `.pov`).
- View: 640×480, eye {np.round(EYE, 4).tolist()} looking at (0.5, 0.5, 0.5), up +y, vertical
  fov {FOV_Y:g}°; one white point light at {LIGHT.tolist()} (no fall-off, no shadows:
  `no_shadow` on the POV-Ray blob, as softex has none); ambient {AMBIENT}, diffuse {DIFFUSE}, specular
  {SPECULAR} with Blinn exponent {SHININESS:g} (POV-Ray `roughness` 1/{SHININESS:g}); plain
  colour `{SURFACE}` on `{BACKGROUND}` (POV-Ray `assumed_gamma 1`, the linear values, sRGB PNG).
- Camera match: POV-Ray `location E look_at L right -x*W/H up y angle A` with
  A = 2·atan(W/H·tan(fov/2)): `angle` is POV-Ray's horizontal fov, set against the right vector's
  length W/H, so `up y` spans the same vertical fov as softex's. POV-Ray is left-handed; its
  look_at keeps the handedness of the `right` it is given, and `-x` makes it right-handed, so
  both files use the same coordinates and the image is not mirrored. Both sample pixel (i, j) at
  (i + ½, j + ½); checked by the IoU and by the coverage centroids (below, within
  {CENTROID_MAX_PX} px or the script fails).
- Antialiasing: POV-Ray `{' '.join(POV_AA)}` (adaptive, method 2, depth 3, no jitter, +UA alpha):
  at a silhouette a pixel is split to 4×4 sub-squares, each the mean of its corners (5×5 rays,
  the trapezoid rule on a 4×4 grid), elsewhere the mean of the 4 corners; softex `--samples 16`:
  coverage and depth on a 4×4 grid of sub-sample centres (the midpoint rule on the same grid),
  shading once per visible triangle per pixel. Both box-filter the pixel on a 4×4 grid at edges
  and neither supersamples smooth shading. Edge error: mean |α − α_ref| over the pixels partly
  covered in any of the three, against softex with `--samples 64` (8×8) and a mesh cell ½ of
  the automatic one.
- Threads: POV-Ray `+WT{THREADS}`, softex `RAYON_NUM_THREADS={THREADS}`. Both run as children of
  the driver, one at a time, alternating; wall time around each command (start-up, parse,
  mesh or trace, PNG write), median of {REPS} runs after a warm-up each. In brackets: POV-Ray's
  own parse + bounding + trace times (its statistics), softex's mesh + raster + shade times (its
  summary line). Target (issue): softex ≥ {TARGET_RATIO:g}× faster than POV-Ray end to end.
- POV-Ray's fixed cost, an empty scene at 1×1 with the same options: {median_of(pov_empty, 'wall_s'):.2f} s
  wall, {median_of(pov_empty, 'cpu_s'):.2f} CPU-s (mostly waiting between its front end and back end).
- Cross-checks (the script fails if one is broken): IoU of the coverage masks (α ≥ ½) ≥ {IOU_MIN};
  coverage centroids within {CENTROID_MAX_PX} px.
{chr(10).join(notes)}
- Machine: {facts['cpu']}, `nproc` = {facts['nproc']}; {facts['rustc']}; Python
  {facts['python']}. Run on {facts['date']}, {total_s:.0f} s in all; 1-minute load average
  {facts['loadavg']} at the start, and other processes used {facts['other_cpu_s']:.1f} CPU-s of the
  {(os.cpu_count() or 1) * total_s:.0f} available during the run.

{disturbed}{table}

{hd_line(hd_runs)}

The {PICTURE_KEYS}-key scene at 320×240, softex (left) and POV-Ray (right), same settings:

![softex and POV-Ray, {PICTURE_KEYS} keys](docs/images/bench/{pic}-side-by-side.png)
"""
    text = BENCHMARKS.read_text()
    # The how-to-run table: add (or refresh) this benchmark's row after the last row.
    row = ROW.format(minutes=f"{minutes} minute{'s' if minutes != 1 else ''}")
    if re.search(r"^\| Renderer \|.*$", text, re.M):
        text = re.sub(r"^\| Renderer \|.*$", row, text, count=1, flags=re.M)
    else:
        m = re.search(r"^\| benchmark \| command \| takes \|\n\| --- \| --- \| --- \|\n(?:\|.*\|\n)*", text, re.M)
        if m:
            text = text[: m.end()] + row + "\n" + text[m.end() :]
    m = re.search(r"^## Renderer\s*$", text, re.M)
    if m:
        nxt = re.search(r"^## ", text[m.end() :], re.M)
        end = m.end() + nxt.start() if nxt else len(text)
        text = text[: m.start()] + section + ("\n" if nxt else "") + text[end:]
    else:
        text = text.rstrip("\n") + "\n\n" + section
    BENCHMARKS.write_text(text)


if __name__ == "__main__":
    sys.exit(main())
