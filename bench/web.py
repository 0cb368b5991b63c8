#!/usr/bin/env python3
"""Studio benchmark: the time from an edit to the new mesh on screen in softex studio
(docs/studio.md), in headless Chromium (WebGL on SwiftShader), for the default scene and the
renderer benchmark's 200-key scene, with `softex mesh` on the same scene and cell beside it.

Run through `bench/run-web.sh`, which installs the browser test tools
(scripts/setup-web-tools.sh: Debian's chromium, .venv-web/ with Playwright), builds web/dist
(scripts/build-web.sh) and the release CLI first, and runs this with .venv-web's Python. It
drives the page with the browser tests' own fixtures (tests/web/conftest.py: the server, the
Chromium flags, the `Studio` page object). Writes the "## Studio (edit → mesh in Chromium)"
section of BENCHMARKS.md (raw results: bench/out/web/).

Scenes: the built-in default scene (two droplets); the renderer benchmark's 200-key scene
(`scenes.keys_for(200)`, R = 0.1, POV-Ray kernel, `view.softex_toml`, as bench/render.py writes
it), written to bench/out/web/render-200.toml.

An edit: `softexStudio.setSceneText` with the first key's x moved by 0.01 (alternating between
the two versions, so each edit is a real change), which goes through the editor's change
listener as a keystroke does, at the page's default mesh detail. A drag step: the same move
through the handle-drag path (`softexStudio.dragKey(0, p, false)`), meshed at the preview cell
(twice the page's cell) while the handle moves. The page measures (performance.now(), main
thread) from the change to the new mesh handed to three.js and drawn (`editToMeshMs`), and the
worker's phases: parse + scene at t (`parseMs`: Animation::parse, scene_at), polygonize with
vertex colours (`meshMs`), the copy of the arrays out of wasm memory (`copyMs`), and the
page's upload into three.js (`uploadMs`). Medians of REPS edits after two warm-ups.

Native: `softex mesh --colors --cell C --summary json` (release build) on the same file and
cell as the page, its `mesh_s` (the polygonizer alone, the peer of `meshMs`), with 1 thread
(the wasm core is single-threaded) and 2, median of REPS runs.

BENCH_SMOKE=1: the default scene only, one edit of each kind (figures to bench/out/smoke/).
"""

from __future__ import annotations

import json
import os
import re
import statistics
import sys

from softexbench import env, report, scenes
from softexbench import view as V
from softexbench.machine import Run
from softexbench.timing import run_child

sys.path.insert(0, str(env.ROOT / "tests" / "web"))

import conftest  # noqa: E402  (tests/web: the server, Chromium and the page object)

TITLE = "Studio (edit → mesh in Chromium)"
SCRIPT = "bench/web.py"
OUT = env.OUT / "web"
REPS = env.reps("WEB_BENCH_REPS", 15)
WARMUP = 0 if env.SMOKE else 2
BENCH_KEYS, BENCH_R = 200, 0.1


def bench_scenes():
    """(label, file name, text) of each scene."""
    default = (env.ROOT / "crates" / "softex" / "src" / "spec" / "default.toml").read_text()
    note = f"The renderer benchmark's {BENCH_KEYS}-key scene (bench/render.py): {scenes.random_note(BENCH_KEYS, BENCH_R)}"
    bench = V.softex_toml(scenes.keys_for(BENCH_KEYS), BENCH_R, note, SCRIPT)
    return env.smoke_subset(
        [
            ("default scene (2 keys)", "default.toml", default),
            (f"{BENCH_KEYS} keys, R = {BENCH_R}", f"render-{BENCH_KEYS}.toml", bench),
        ]
    )


def first_x_edits(text):
    """Two versions of `text` with the first key's x moved by 0.01: an edit and its undo."""
    m = re.search(r"(?m)^position = \[([^,\]]+),", text)
    x = float(m.group(1))
    moved = text[: m.start(1)] + repr(x + 0.01) + text[m.end(1) :]
    return [moved, text]


def measure(studio, text, drag=False):
    """REPS edits (or drag steps) after WARMUP: the page's timings and mesh facts of each."""
    versions = first_x_edits(text)
    rows = []
    for i in range(REPS + WARMUP):
        if drag:
            key = studio.js("window.softexStudio.getSceneInfo().keys[0].position")
            key[0] += 0.01 if i % 2 == 0 else -0.01
            studio.js("p => window.softexStudio.dragKey(0, p, false)", key)
        else:
            studio.js("t => window.softexStudio.setSceneText(t)", versions[i % 2])
        studio.wait_ready()
        if i >= WARMUP:
            s = studio.stats()
            assert s["preview"] == drag and not s["errors"], s
            rows.append({**s["timings"], "triangles": s["triangles"], "cell": s["cell"]})
    return rows


def native_mesh(path, cell, threads):
    """`softex mesh` on `path` at `cell`: the medians of REPS runs' mesh_s and total_s, and
    the triangle count."""
    cmd = [str(env.SOFTEX), "mesh", str(path), "-o", str(OUT / "native.glb"), "--colors"]
    cmd += ["--cell", repr(cell), "--summary", "json"]
    runs = []
    for _ in range(REPS):
        res, _wall, _cpu = run_child(cmd, env=dict(os.environ, RAYON_NUM_THREADS=str(threads)))
        if res.returncode != 0:
            sys.exit(f"softex failed ({' '.join(cmd)}):\n{res.stderr}")
        runs.append(json.loads(res.stdout.strip().splitlines()[-1]))
    return {
        "mesh_ms": 1000 * statistics.median(r["mesh_s"] for r in runs),
        "total_ms": 1000 * statistics.median(r["total_s"] for r in runs),
        "triangles": runs[-1]["triangles"],
    }


def main() -> int:
    from playwright.sync_api import sync_playwright

    if not env.SOFTEX.exists():
        sys.exit(f"missing {env.SOFTEX}: run bench/run-web.sh")
    OUT.mkdir(parents=True, exist_ok=True)
    run = Run()
    results = []
    with conftest.serve_dist() as base, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(conftest.CHROMIUM), args=conftest.CHROMIUM_ARGS)
        run.facts["chromium"] = browser.version
        for label, name, text in bench_scenes():
            path = OUT / name
            path.write_text(text)
            context = browser.new_context(viewport=conftest.VIEWPORT, device_scale_factor=1)
            studio = conftest.Studio(context.new_page(), base)
            studio.open()
            run.facts["detail"] = studio.page.input_value("#detail")
            studio.set_text(text)
            edit = measure(studio, text)
            drag = measure(studio, text, drag=True)
            assert not studio.console_errors, studio.console_errors
            context.close()
            native = {t: native_mesh(path, edit[0]["cell"], t) for t in (1, 2)}
            # The page's mesh is softex mesh's at the same cell (tests/web checks it bitwise).
            assert native[1]["triangles"] == edit[0]["triangles"], (native, edit[0])
            results.append({"scene": label, "file": name, "edit": edit, "drag": drag, "native": native})
            print(f"{label}: edit → mesh {med(edit, 'editToMeshMs'):.0f} ms ({run.elapsed():.0f} s)", file=sys.stderr)
    run.finish()
    report.save_results(OUT / "web-results.json", run, results=results)
    table = make_table(results)
    report.conclude(run, table, [])
    path = report.write_section(TITLE, section(table, run, results), "bench/run-web.sh", report.takes_minutes(run.total_s, "scripts/build-web.sh"))
    report.wrote(path, run)
    return 0


def med(rows, key):
    return statistics.median(r[key] for r in rows)


def make_table(results) -> str:
    lines = [
        "| scene | change | cell | triangles | **edit → mesh on screen** | parse + scene | polygonize "
        "| copy out of wasm | upload | native `softex mesh` polygonize, 1 / 2 threads |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in results:
        n1, n2 = r["native"][1], r["native"][2]
        for kind, rows in (("edit (page's cell)", r["edit"]), ("drag step (preview, 2× cell)", r["drag"])):
            native = f"{n1['mesh_ms']:.1f} / {n2['mesh_ms']:.1f} ms" if kind.startswith("edit") else ""
            lines.append(
                f"| {r['scene']} | {kind} | {rows[0]['cell']:.4g} | {rows[0]['triangles']:,} | "
                f"**{med(rows, 'editToMeshMs'):.0f} ms** | {med(rows, 'parseMs'):.1f} ms | {med(rows, 'meshMs'):.1f} ms | "
                f"{med(rows, 'copyMs'):.1f} ms | {med(rows, 'uploadMs'):.1f} ms | {native} |"
            )
    return "\n".join(lines)


def section(table, run, results) -> str:
    f = run.facts
    disturbed = (
        f"**Disturbed run:** other processes used {100 * f['busy_frac']:.0f}% of the machine's CPU time while "
        "it ran. Rerun `bench/run-web.sh` on a quiet machine.\n\n"
        if run.disturbed
        else ""
    )
    ratios = "; ".join(f"{r['scene']} {med(r['edit'], 'meshMs') / r['native'][1]['mesh_ms']:.2f}×" for r in results)
    return f"""## {TITLE}

`bench/run-web.sh` (driver `bench/web.py`): softex studio (docs/studio.md), the core compiled to
WebAssembly and run in a Web Worker, in headless Chromium {f['chromium']} (Debian's package,
WebGL on SwiftShader), driven by Playwright with the browser tests' fixtures (tests/web).

- Scenes: the built-in default scene (2 keys), and the renderer benchmark's {BENCH_KEYS}-key
  scene (`keys_for({BENCH_KEYS})` and `softex_toml` of bench/softexbench: R = {BENCH_R}, POV-Ray kernel;
  written to `bench/out/web/render-{BENCH_KEYS}.toml`).
- An edit moves the first key's x by 0.01 through `softexStudio.setSceneText` (the editor's
  change listener, as a keystroke), meshed at the page's default detail (× {f['detail']}: half
  `softex mesh`'s automatic cell); a drag step moves it through the handle-drag path
  (`softexStudio.dragKey`), meshed at the preview cell (twice that) until the handle is let go.
  The page measures from the change to the new mesh handed to three.js and drawn (bold), and
  the phases inside: parse + scene at t (`Animation::parse`, `scene_at`), polygonize with vertex
  colours, the copy of the arrays out of wasm memory, the upload into three.js. Medians of
  {REPS} edits after {WARMUP} warm-ups.
- Native: `softex mesh --colors --cell C` (release build) on the same file and cell as the
  page's edit, its `mesh_s` (`--summary json`: the polygonizer alone), 1 / 2 threads, median of
  {REPS}; each run is a fresh process (its first polygonize starts rayon's pool), where the
  page's session is warm, so the small scene favours the page.
- Polygonize in wasm / native with 1 thread: {ratios}.
- Machine: {f['cpu']}, `nproc` = {f['nproc']}; {f['rustc']}. Run on {f['date']}, {run.total_s:.0f} s in
  all; 1-minute load average {f['loadavg']} at the start, and other processes used
  {f['other_cpu_s']:.1f} CPU-s of the {f['available_cpu_s']:.0f} available during the run.

{disturbed}{table}
"""


if __name__ == "__main__":
    sys.exit(main())
