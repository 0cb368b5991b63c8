#!/usr/bin/env python3
"""Animation benchmark (issue 24): per frame, `softex animate` against POV-Ray's own animation
loop on the renderer benchmark's scenes, the keys turning as one rigid body.

Run through `bench/run-anim.sh` (installs POV-Ray, makes the venv, builds the release binary).

Scenes: the renderer benchmark's 20, 200 and 2000 random keys (bench/softexbench/scenes.py,
POV-Ray kernel, same view, light and finish: bench/softexbench/view.py), and 20 000 dense
keys (the same box, R = 0.05: about 50 keys overlap each point of it). 24 frames, 640x480;
frame i turns every key by 15·i degrees about the vertical axis through the scene centre
(0.5, 0.5, 0.5): softex, a `[[group]]` of all keys with a linear `group.all.rotation` track
(1 s at 24 fps, frames 0..23); POV-Ray, `rotate` on the blob with `clock` from 0 to 23/24
(`+KFI0 +KFF23 +KI0 +KF0.958333...`), so its parse and start-up are paid once for all frames.
POV-Ray: `+A0.3 +AM2 +R3 -J +WT2` (the renderer benchmark's antialiasing), softex: its default
raster settings (16 samples) with RAYON_NUM_THREADS=2.

softex runs three ways: the default (frustum culling), `--occlusion-culling`, and
`--no-visibility-culling` (everything meshed: before issue 24).

POV-Ray renders all 24 frames, except on the dense 20 000-key set (about a minute of CPU per
frame there): its first 4 (`+SF0 +EF3`), per frame = wall / 4.

Timings: wall time around each command (one run of each, a warm-up run of softex first at 20
and 200 keys), divided by 24. Triangles, bricks and phase times: `softex render --summary json`
of frame 0 each way, with the whole mesh's triangles that own a fragment of the A-buffer
("visible", the summary's `visible_triangles`; the same set each way, as the images are).

Check (the script fails otherwise): every frame of the three ways is the same bytes.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys

import numpy as np

from softexbench import env, runners, scenes
from softexbench import view as V
from softexbench.timing import run_child

OUT = env.OUT / "anim"
FRAMES = 24
THREADS = 2
AA = ["+A0.3", "+AM2", "+R3", "-J"]
SMOKE = env.smoke_subset([0, 1, 2, 3], keep=1)
SETS = [(20, 0.2, "random"), (200, 0.1, "random"), (2000, 0.05, "random"), (20000, 0.05, "dense")]
# POV-Ray frames per set: all 24, except on the dense set, where POV-Ray takes about a minute of
# CPU per frame: its first 4 frames there (the same clock values), per frame = wall / 4 (its
# parse and start-up, paid once, are then a larger share: in POV-Ray's favour).
POV_FRAMES = {"dense": 4}


def positions(n: int) -> np.ndarray:
    if n <= 2000:
        return scenes.keys_for(n)
    return np.random.default_rng(7).uniform(0.2, 0.8, size=(n, 3))


def softex_scene(p: np.ndarray, radius: float, note: str) -> str:
    """The renderer benchmark's scene with a 1 s, 24 fps animation: one `[[group]]` of every
    key (its default) turning once about y through the centre."""
    text = V.softex_toml(p, radius, note, "bench/anim.py")
    # Top-level settings go before the first table.
    lines = text.split("\n")
    first_table = next(i for i, line in enumerate(lines) if line.startswith("["))
    lines.insert(first_table, "duration = 1.0\nfps = 24\n")
    group = (
        '[[group]]\nname = "all"\npivot = [0.5, 0.5, 0.5]\ntexture = "follows"\n\n'
        '[[track]]\ntarget = "group.all.rotation"\ninterpolation = "linear"\n'
        "keys = [[0.0, [0.0, 0.0, 0.0]], [1.0, [0.0, 360.0, 0.0]]]\n"
    )
    return "\n".join(lines) + "\n" + group


def pov_scene(p: np.ndarray, radius: float, note: str) -> str:
    text = V.pov_scene(p, radius, note, "bench/anim.py", V.WIDTH, V.HEIGHT, transparent=True)
    # Turn the blob about the vertical axis through the centre, by 360·clock degrees. POV-Ray is
    # left-handed, but the camera's `right -x` keeps the right-handed picture; its rotate y turns
    # the other way round than softex's, so negate.
    return text.replace("  no_shadow\n}", "  no_shadow\n  translate -0.5 rotate -y*360*clock translate 0.5\n}")


def main() -> None:
    runners.require_softex()
    runners.require_povray("bench/run-anim.sh")
    OUT.mkdir(parents=True, exist_ok=True)
    load_start = os.getloadavg()
    rows = []
    for idx in SMOKE:
        n, radius, kind = SETS[idx]
        p = positions(n)
        note = f"{n} {kind} keys in [0.2, 0.8]^3, R = {radius!r}, turning about y through the centre"
        stem = f"anim-{n}"
        toml = OUT / f"{stem}.toml"
        pov = OUT / f"{stem}.pov"
        toml.write_text(softex_scene(p, radius, note))
        pov.write_text(pov_scene(p, radius, note))
        envs = dict(os.environ, RAYON_NUM_THREADS=str(THREADS))
        res = {}
        for label, extra in [("culled", []), ("occlusion", ["--occlusion-culling"]), ("whole", ["--no-visibility-culling"])]:
            d = OUT / f"{stem}-{label}"
            shutil.rmtree(d, ignore_errors=True)
            cmd = [str(env.SOFTEX), "animate", str(toml), "-o", f"{d}/", "--frames", f"0..{FRAMES - 1}", *extra]
            if label == "culled" and n <= 200:
                run_child(cmd, env=envs)  # warm-up (the larger runs are long enough)
                shutil.rmtree(d, ignore_errors=True)
            r, wall, cpu = run_child(cmd, env=envs)
            if r.returncode != 0:
                sys.exit(f"softex animate failed: {r.stderr}")
            still = runners.softex_render([str(toml), "-o", str(OUT / f"{stem}-{label}.png"), *extra], THREADS)
            res[label] = {"wall_s": wall, "cpu_s": cpu, "frame0": still["summary"]}
        b = (OUT / f"{stem}-whole.png").read_bytes()
        frames_w = sorted((OUT / f"{stem}-whole").glob("*.png"))
        for label in ("culled", "occlusion"):
            if (OUT / f"{stem}-{label}.png").read_bytes() != b:
                sys.exit(f"{stem}: frame 0 differs ({label} against whole)")
            frames_c = sorted((OUT / f"{stem}-{label}").glob("*.png"))
            differ = [f.name for f, g in zip(frames_c, frames_w) if f.read_bytes() != g.read_bytes()]
            if len(frames_c) != FRAMES or differ:
                sys.exit(f"{stem}: {len(frames_c)} {label} frames, differing: {differ[:3]}")
        pov_frames = POV_FRAMES.get(kind, FRAMES)
        cmd = [
            "povray", f"+I{pov.name}", f"+O{stem}-pov.png", f"+W{V.WIDTH}", f"+H{V.HEIGHT}", *AA,
            "+UA", "+FN8", "File_Gamma=sRGB", "-D", f"+WT{THREADS}",
            "+KFI0", f"+KFF{FRAMES - 1}", "+KI0", f"+KF{(FRAMES - 1) / FRAMES!r}",
            "+SF0", f"+EF{pov_frames - 1}",
        ]
        r, wall, cpu = run_child(cmd, cwd=OUT)
        if r.returncode != 0:
            sys.exit(f"POV-Ray failed: {r.stderr[-2000:]}")
        res["povray"] = {"wall_s": wall * FRAMES / pov_frames, "cpu_s": cpu * FRAMES / pov_frames, "frames": pov_frames}
        row = {"keys": n, "kind": kind, "radius": radius, **res}
        rows.append(row)
        c, o, w, pv = (res[k]["wall_s"] / FRAMES for k in ("culled", "occlusion", "whole", "povray"))
        print(f"{n} keys: POV-Ray {pv * 1e3:.0f} ms/frame, softex {c * 1e3:.0f} (frustum) / {o * 1e3:.0f} "
              f"(occlusion) / {w * 1e3:.0f} (whole) ms/frame", file=sys.stderr)
    load_end = os.getloadavg()
    print(f"load average (1, 5, 15 min): start {load_start}, end {load_end}", file=sys.stderr)
    (OUT / "anim.json").write_text(json.dumps({"load_start": load_start, "load_end": load_end, "rows": rows}, indent=1))
    print("| scene | POV-Ray ms/frame | softex ms/frame: frustum (default) / + occlusion / whole | POV-Ray / softex (default) | CPU ms/frame: POV-Ray / softex (default) | triangles, frame 0: frustum / + occlusion / whole | bricks | frame 0 mesh + raster + shade s: frustum / + occlusion / whole |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    for r in rows:
        c, o, w, pv = (r[k]["wall_s"] / FRAMES * 1e3 for k in ("culled", "occlusion", "whole", "povray"))
        f = [r[k]["frame0"]["stats"] for k in ("culled", "occlusion", "whole")]
        tris = " / ".join(f"{x['mesh']['triangles']:,}" for x in f)
        if f[2].get("visible_triangles") is not None:
            tris += f" (visible {f[2]['visible_triangles']:,})"
        bricks = " / ".join(str(x["mesh"]["bricks"]) for x in f)
        ph = " / ".join(" + ".join(f"{x[k]:.2f}" for k in ("mesh_s", "raster_s", "shade_s")) for x in f)
        print(f"| {r['keys']} {r['kind']} keys, R = {r['radius']} | {pv:.0f} | {c:.0f} / {o:.0f} / {w:.0f} | "
              f"{pv / c:.2f}x | {r['povray']['cpu_s'] / FRAMES * 1e3:.0f} / {r['culled']['cpu_s'] / FRAMES * 1e3:.0f} | "
              f"{tris} | {bricks} | {ph} |")


if __name__ == "__main__":
    main()
