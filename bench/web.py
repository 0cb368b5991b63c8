#!/usr/bin/env python3
"""Studio benchmark: the time from an edit to the new mesh on screen in softex studio, in
Chromium (headless, WebGL on SwiftShader), for the default scene and the 200-key benchmark scene.

Run through `bench/run-web.sh`, which builds web/dist (scripts/build-web.sh) and the test venv
(scripts/setup-web-tools.sh) first. Writes the "## Studio" section of BENCHMARKS.md.

Scenes: the built-in default scene (two droplets, Figure 3's slices); the renderer benchmark's
200-key scene (bench/render.py: `keys_for(200)`, R = 0.1, POV-Ray kernel, its camera and light),
generated here with that script's own functions and written to bench/out/web/render-200.toml.

An edit: `softexStudio.setSceneText` with the first key's x moved (alternating between two
values, so each edit is a real change), which goes through the editor's change listener like a
keystroke. Measured by the page (performance.now(), main thread): from the change to the new mesh
handed to three.js and drawn (`timings.editToMeshMs`), with the worker's phases: parse + scene
at t (`parseMs`: Animation::parse, scene_at), polygonize (`meshMs`), copying the arrays out of
wasm memory (`copyMs`), and the page's upload (`uploadMs`). A drag step is the same edit made
through a handle: the preview cell (2× the default) while it moves. Median of REPS edits after
two warm-ups; `softex mesh` natively on the same scene for comparison (its own summary line,
1 and 2 threads).
"""

from __future__ import annotations

import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "tests" / "web"))

from field import SCENES  # noqa: E402
from render import keys_for, softex_toml  # noqa: E402

OUT = HERE / "out" / "web"
BENCHMARKS = ROOT / "BENCHMARKS.md"
REPS = int(os.environ.get("WEB_BENCH_REPS", "15"))
BIN = ROOT / "target" / "release" / "softex"
ROW = "| Studio (edit → mesh in Chromium) | `bench/run-web.sh` | {takes} |"


def scenes():
    default = (ROOT / "crates" / "softex" / "src" / "spec" / "default.toml").read_text()
    OUT.mkdir(parents=True, exist_ok=True)
    bench = softex_toml(keys_for(200), dict(SCENES)[200], "The renderer benchmark's 200-key scene (bench/render.py).")
    (OUT / "render-200.toml").write_text(bench)
    return [("default scene (2 keys)", "default.toml", default), ("200 keys, R = 0.1", "render-200.toml", bench)]


def first_x_edits(text):
    """Two versions of `text` with the first key's x moved slightly: an edit and its undo."""
    m = re.search(r"(?m)^position = \[([^,\]]+),", text)
    x = float(m.group(1))
    moved = text[: m.start(1)] + repr(x + 0.01) + text[m.end(1) :]
    return [moved, text]


def measure(studio, text, reps, drag=False):
    versions = first_x_edits(text)
    rows = []
    for i in range(reps + 2):
        t = versions[i % 2]
        if drag:
            key = studio.js("window.softexStudio.getSceneInfo().keys[0].position")
            key[0] += 0.01 if i % 2 == 0 else -0.01
            studio.js("p => window.softexStudio.dragKey(0, p, false)", key)
        else:
            studio.js("t => window.softexStudio.setSceneText(t)", t)
        studio.wait_ready()
        if i >= 2:
            s = studio.stats()
            rows.append({**s["timings"], "triangles": s["triangles"], "cell": s["cell"], "preview": s["preview"]})
    return rows


def native_mesh_ms(scene_path, threads):
    times = []
    for _ in range(5):
        r = subprocess.run(
            [str(BIN), "mesh", str(scene_path), "-o", str(OUT / "native.glb"), "--colors"],
            capture_output=True,
            text=True,
            env={**os.environ, "RAYON_NUM_THREADS": str(threads)},
            check=True,
        )
        times.append(float(re.search(r", ([0-9.]+) s$", r.stderr.strip()).group(1)) * 1000)
    return statistics.median(times)


def main() -> int:
    import conftest
    from playwright.sync_api import sync_playwright

    started = time.monotonic()
    load0 = os.getloadavg()[0]
    results = []
    with conftest.serve_dist() as base, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(conftest.CHROMIUM), args=conftest.CHROMIUM_ARGS)
        version = browser.version
        for label, origin, text in scenes():
            context = browser.new_context(viewport=conftest.VIEWPORT, device_scale_factor=1)
            studio = conftest.Studio(context.new_page(), base)
            studio.open()
            studio.set_text(text)
            exact = measure(studio, text, REPS)
            drag = measure(studio, text, REPS, drag=True)
            studio.set_text(text)
            assert not studio.console_errors, studio.console_errors
            context.close()
            path = OUT / origin
            path.write_text(text)
            results.append((label, exact, drag, native_mesh_ms(path, 1), native_mesh_ms(path, 2)))
        browser.close()
    write(results, version, time.monotonic() - started, load0)
    return 0


def med(rows, key):
    return statistics.median(r[key] for r in rows)


def write(results, chromium, total_s, load0):
    lines = []
    for label, exact, drag, n1, n2 in results:
        for kind, rows in (("edit (exact cell)", exact), ("drag step (preview, 2× cell)", drag)):
            lines.append(
                f"| {label} | {kind} | {rows[0]['cell']:.4g} | {rows[0]['triangles']:,} | "
                f"**{med(rows, 'editToMeshMs'):.0f}** | {med(rows, 'parseMs'):.1f} | {med(rows, 'meshMs'):.1f} | "
                f"{med(rows, 'copyMs'):.1f} | {med(rows, 'uploadMs'):.1f} | "
                + (f"{n1:.0f} / {n2:.0f} |" if kind.startswith("edit") else "|")
            )
    rustc = subprocess.run(["rustc", "--version"], capture_output=True, text=True).stdout.strip()
    cpu = next((l.split(":", 1)[1].strip() for l in Path("/proc/cpuinfo").read_text().splitlines() if l.startswith("model name")), "?")
    section = f"""## Studio (edit → mesh in Chromium)

`bench/run-web.sh` (driver `bench/web.py`): softex studio (docs/studio.md), the core compiled to
WebAssembly and run in a Web Worker, in headless Chromium {chromium} (Debian's package, WebGL
on SwiftShader).

- Scenes: the built-in default scene (2 keys), and the renderer benchmark's 200-key scene
  (`keys_for(200)` and `softex_toml` of `bench/render.py`: R = 0.1, POV-Ray kernel; written to
  `bench/out/web/render-200.toml`).
- An edit moves the first key's x by 0.01 through `softexStudio.setSceneText` (the editor's
  change listener, as a keystroke); a drag step moves it through the handle-drag path
  (`softexStudio.dragKey`), which meshes at the preview cell (2× the default) until the handle
  is let go. The page measures from the change to the new mesh handed to three.js and drawn
  (bold), and the phases inside: parse + scene at t (`Animation::parse`, `scene_at`),
  polygonize with vertex colours (the default cell, as `softex mesh`), the copy of the arrays
  out of wasm memory, and the upload into three.js. Medians of {REPS} edits after two warm-ups.
- Native: `softex mesh --colors` (release build) on the same file, its own summary time
  (polygonize + GLB write, 1 / 2 threads), median of 5.
- Machine: {cpu}, `nproc` = {os.cpu_count()}; {rustc}. {total_s:.0f} s in all; 1-minute load
  average {load0:.2f} at the start (a shared 2-vCPU VM: repeated runs vary by about ±20 %).

| scene | change | cell | triangles | edit → mesh on screen, ms | parse + scene, ms | polygonize, ms | copy out of wasm, ms | upload, ms | native `softex mesh`, ms (1 / 2 threads) |
| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |
{chr(10).join(lines)}

Both scenes remesh within a frame or a few at the exact cell, so the exact polygonizer stays in
use while editing; the preview cell only shortens drag steps on large scenes.
"""
    text = BENCHMARKS.read_text()
    row = ROW.format(takes=f"about {max(1, round(total_s / 60))} minute{'s' if round(total_s / 60) > 1 else ''} after scripts/build-web.sh")
    if re.search(r"^\| Studio \(edit → mesh in Chromium\) \|.*$", text, re.M):
        text = re.sub(r"^\| Studio \(edit → mesh in Chromium\) \|.*$", row, text, count=1, flags=re.M)
    else:
        m = re.search(r"^\| benchmark \| command \| takes \|\n\| --- \| --- \| --- \|\n(?:\|.*\|\n)*", text, re.M)
        text = text[: m.end()] + row + "\n" + text[m.end() :]
    m = re.search(r"^## Studio \(edit → mesh in Chromium\)\s*$", text, re.M)
    if m:
        nxt = re.search(r"^## ", text[m.end() :], re.M)
        end = m.end() + nxt.start() if nxt else len(text)
        text = text[: m.start()] + section + ("\n" if nxt else "") + text[end:]
    else:
        text = text.rstrip("\n") + "\n\n" + section
    BENCHMARKS.write_text(text)
    print(section)


if __name__ == "__main__":
    sys.exit(main())
