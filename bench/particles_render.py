"""Rendering particle frames (run by bench/run-particles-render.sh): issue 17's two render
targets, side by side in one run.

1. Raster: `softex render` at 1280x720 (16 samples, default camera) of the 10^5-particle slab
   and splash of bench/particles.py, plain and with a marble (the texture filter's cost), against
   `softex mesh` of the same scene (target: render within 3x the mesh time). Wall time of each
   whole process (file in, PNG / PLY out), median of REPS, and the render's own phase times
   (`--summary json`).
2. Ray tracer: `softex render --renderer raytrace` against POV-Ray 3.7's `blob` on the
   2*10^4-particle slab (target: >= 10x), 640x480, 2 threads, the same particles (softex
   `[[particles]]` from the .xyz, POV-Ray one `sphere` per particle, the f32 positions written
   exactly), the POV-Ray kernel `s (1 - r^2/R^2)^2` on both sides (`kernel = "povray"`), threshold
   0.5, the light, materials and colours of bench/softexbench/view.py, no shadows; camera at
   (0.5, 1.6, 2.2) looking at (0.5, 0.15, 0.5), vertical fov 40. One sample per pixel
   (POV-Ray -A, softex --samples 1) and antialiased (POV-Ray +A0.3 +AM2 +R3 -J, softex
   --samples 16 --aa-threshold 0.3). Cross-check: IoU of the coverage masks >= 0.97.

Prints a Markdown table per part and writes them with the raw figures to
bench/out/particles-render.{md,json}.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import particles  # noqa: E402
from softexbench import env, images, runners  # noqa: E402
from softexbench import view as V  # noqa: E402
from softexbench.timing import run_child  # noqa: E402

REPS = env.reps("PARTICLES_RENDER_REPS", 3)
MARBLE = """
[textures.marble]
type = "marble"
direction = [1, 0.3, 0.2]
period = 0.05
amount = 1.4
scale = 12.0
octaves = 5

[surface]
color = "marble"
"""
EYE, LOOK_AT, FOV = (0.5, 1.6, 2.2), (0.5, 0.15, 0.5), 40.0


def median_run(cmd, reps):
    """Median wall time of `cmd` over `reps` runs (2 threads) and the last run's JSON summary."""
    walls, summary = [], None
    for _ in range(reps):
        res, wall, _cpu = run_child(cmd, env=dict(os.environ, RAYON_NUM_THREADS=str(V.THREADS)))
        if res.returncode != 0:
            sys.exit(f"failed ({' '.join(map(str, cmd))}):\n{res.stderr}")
        walls.append(wall)
        summary = json.loads(res.stdout.strip().splitlines()[-1])
    return statistics.median(walls), summary


def raster_part(softex, out):
    rows = []
    for kind in ["slab", "splash"]:
        n = 100_000
        xyz = out / f"{kind}-{n}.xyz"
        r = particles.generate(kind, n, xyz)
        base = f'[[particles]]\nfile = "{xyz.name}"\nradius = {r!r}\n'
        for look, extra in [("plain", ""), ("marble", MARBLE)]:
            scene = out / f"{kind}-{n}-{look}.toml"
            scene.write_text(base + extra)
            mesh_s, ms = median_run([softex, "mesh", scene, "-o", out / f"{kind}-{look}.ply", "--summary", "json"], REPS)
            png = out / f"{kind}-{n}-{look}-1280x720.png"
            render_s, rs = median_run(
                [softex, "render", scene, "-o", png, "--size", "1280x720", "--summary", "json"], REPS
            )
            st = rs["stats"]
            row = dict(set=kind, particles=n, look=look, mesh_s=mesh_s, mesh_phase_s=ms["mesh_s"],
                       mesh_triangles=ms["triangles"], render_s=render_s, render_mesh_s=st["mesh_s"],
                       raster_s=st["raster_s"], shade_s=st["shade_s"], render_triangles=st["mesh"]["triangles"])
            rows.append(row)
            print(json.dumps(row), flush=True)
    lines = [
        "| set | particles | surface | `softex mesh` s | `softex render` 1280×720 s | render / mesh | render's mesh s | raster s | shade s | triangles (mesh / render) |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for w in rows:
        lines.append(
            f"| {w['set']} | {w['particles']:,} | {w['look']} | {w['mesh_s']:.2f} | {w['render_s']:.2f} | "
            f"{w['render_s'] / w['mesh_s']:.2f}× | {w['render_mesh_s']:.2f} | {w['raster_s']:.2f} | {w['shade_s']:.2f} | "
            f"{w['mesh_triangles']:,} / {w['render_triangles']:,} |"
        )
    return rows, "\n".join(lines)


def v3(v):
    return ", ".join(f"{float(x)!r}" for x in v)


def softex_scene(xyz: Path, r: float) -> str:
    return "\n".join([
        f"magic = {V.MAGIC!r}",
        f'background = "{V.BACKGROUND}"',
        f"ambient = [{V.AMBIENT!r}, {V.AMBIENT!r}, {V.AMBIENT!r}]",
        "", "[camera]", f"position = [{v3(EYE)}]", f"look_at = [{v3(LOOK_AT)}]", "up = [0.0, 1.0, 0.0]",
        f"fov = {FOV!r}", "", "[[light]]", 'type = "point"', f"position = [{v3(V.LIGHT)}]",
        "color = [1.0, 1.0, 1.0]", "", "[surface]", f'color = {{ type = "solid", color = "{V.SURFACE}" }}',
        f"diffuse = {V.DIFFUSE!r}", f"specular = {V.SPECULAR!r}", f"shininess = {V.SHININESS!r}", "",
        "[[particles]]", f'file = "{xyz.name}"', f"radius = {r!r}", 'kernel = "povray"', f"strength = {V.STRENGTH!r}", "",
    ])


def pov_scene(points: np.ndarray, r: float, w: int, h: int) -> str:
    s, bg = V.hex_linear(V.SURFACE), V.hex_linear(V.BACKGROUND)
    angle = math.degrees(2 * math.atan(w / h * math.tan(math.radians(FOV) / 2)))
    lines = [
        "#version 3.7;", "global_settings { assumed_gamma 1.0 ambient_light rgb 1 }",
        f"background {{ rgbt <{', '.join(f'{c:.17f}' for c in bg)}, 1> }}",
        "camera {", "  perspective", f"  location {V.pov_v3(EYE)}", f"  right -x*{w}/{h}", "  up y",
        f"  angle {angle:.15f}", f"  look_at {V.pov_v3(LOOK_AT)}", "}",
        f"light_source {{ {V.pov_v3(V.LIGHT)} color rgb 1 }}", "blob {", f"  threshold {V.MAGIC!r}",
    ]
    lines += [f"  sphere {{ <{v3(p)}>, {r!r}, {V.STRENGTH!r} }}" for p in points.tolist()]
    lines += [
        f"  pigment {{ rgb {V.pov_v3(s)} }}",
        f"  finish {{ ambient {V.AMBIENT!r} diffuse {V.DIFFUSE!r} specular {V.SPECULAR!r} roughness {1 / V.SHININESS!r} }}",
        "  no_shadow", "}", "",
    ]
    return "\n".join(lines)


def raytrace_part(softex, out):
    n, (w, h) = 20_000, (V.WIDTH, V.HEIGHT)
    xyz = out / f"rt-slab-{n}.xyz"
    r = particles.generate("slab", n, xyz)
    pts = np.fromfile(xyz, dtype="<f4").reshape(-1, 3).astype(np.float64)
    scene = out / f"rt-slab-{n}.toml"
    scene.write_text(softex_scene(xyz, r))
    pov = out / f"rt-slab-{n}.pov"
    pov.write_text(pov_scene(pts, r, w, h))
    rows = []
    for tag, pov_aa, sx in [("1", runners.POV_NO_AA, ["--samples", "1"]),
                            ("aa", runners.POV_AA, ["--samples", "16", "--aa-threshold", "0.3"])]:
        what = "1 sample/pixel" if tag == "1" else "AA"
        label = f"{what} (POV-Ray `{' '.join(pov_aa)}`, softex `{' '.join(sx)}`)"
        pw, sw, st = [], [], None
        for _ in range(REPS):
            p = runners.povray(pov, out / f"rt-pov-{tag}.png", (w, h), pov_aa, V.THREADS)
            pw.append(p["wall_s"])
            s = runners.softex_render([str(scene), "-o", str(out / f"rt-softex-{tag}.png"), "--size", f"{w}x{h}",
                                       "--renderer", "raytrace", "--alpha", *sx], V.THREADS)
            sw.append(s["wall_s"])
            st = s["summary"]["stats"]
        iou = images.iou(images.read_alpha(out / f"rt-pov-{tag}.png"), images.read_alpha(out / f"rt-softex-{tag}.png"))
        row = dict(setting=label, particles=n, R=r, povray_s=statistics.median(pw), povray_own_s=runners.pov_own_s(p),
                   softex_s=statistics.median(sw), softex_trace_s=st["trace_s"], rays=st["trace"]["primary_rays"], iou=iou)
        rows.append(row)
        print(json.dumps(row), flush=True)
    lines = [
        "| setting | particles | POV-Ray wall (own) | softex wall (trace) | POV-Ray / softex wall | softex camera rays | IoU | ≥ 10×? |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for w_ in rows:
        ratio = w_["povray_s"] / w_["softex_s"]
        lines.append(
            f"| {w_['setting']} | {w_['particles']:,} | {w_['povray_s']:.2f} s ({w_['povray_own_s']:.2f} s) | "
            f"{w_['softex_s']:.2f} s ({w_['softex_trace_s']:.2f} s) | {ratio:.1f}× | {w_['rays']:,} | {w_['iou']:.4f} | "
            f"{'yes' if ratio >= 10 else 'no'} |"
        )
    return rows, "\n".join(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--softex", default=str(env.SOFTEX))
    ap.add_argument("--out", default=str(env.OUT / "particles-render"))
    ap.add_argument("--part", choices=["raster", "raytrace", "both"], default="both")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    result, md = {}, []
    if a.part in ("raster", "both"):
        result["raster"], t = raster_part(a.softex, out)
        md.append(t)
    if a.part in ("raytrace", "both"):
        result["raytrace"], t = raytrace_part(a.softex, out)
        md.append(t)
        bad = [row for row in result["raytrace"] if row["iou"] < images.IOU_MIN]
        if bad:
            sys.exit(f"coverage IoU below {images.IOU_MIN}: {bad}")
    (out / "particles-render.md").write_text("\n\n".join(md) + "\n")
    (out / "particles-render.json").write_text(json.dumps(result, indent=1))
    print("\n\n".join(md))


if __name__ == "__main__":
    main()
