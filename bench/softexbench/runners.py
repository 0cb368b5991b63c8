"""Running the renderers as child processes: `softex render` with `--summary json` (its figures
read from the JSON object, never from the human line), and POV-Ray 3.7 with its statistics."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from . import env
from .timing import run_child

# POV-Ray's antialiasing: the adaptive setting (a pixel's corners differing by >= 0.3
# split it into 2x2, then 4x4 sub-squares; no jitter), and none (one ray per pixel centre).
POV_AA = ["+A0.3", "+AM2", "+R3", "-J"]
POV_NO_AA = ["-A"]

POV_TIME = re.compile(r"(Parse|Bounding|Trace) Time:.*?\(([\d.]+) seconds\)")


def require_softex() -> None:
    if not env.SOFTEX.exists():
        sys.exit(f"missing {env.SOFTEX}: build it with `cargo build --release -p softex-cli`")


def softex_render(args: list[str], threads: int) -> dict:
    """`softex render ARGS --summary json` with RAYON_NUM_THREADS=threads: {"wall_s", "cpu_s"
    (the child's), "summary" (the CLI's JSON object)}; exits on failure."""
    cmd = [str(env.SOFTEX), "render", *args, "--summary", "json"]
    res, wall, cpu = run_child(cmd, env=dict(os.environ, RAYON_NUM_THREADS=str(threads)))
    if res.returncode != 0:
        sys.exit(f"softex failed ({' '.join(cmd)}):\n{res.stderr}")
    try:
        summary = json.loads(res.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        sys.exit(f"no JSON summary from softex ({' '.join(cmd)}):\n{res.stdout}\n{res.stderr}")
    return {"wall_s": wall, "cpu_s": cpu, "summary": summary}


def require_povray(script: str) -> None:
    if shutil.which("povray") is None:
        sys.exit(f"povray is not installed: run {script} (apt-get install povray)")


def povray_version() -> str:
    try:
        res = subprocess.run(["povray", "--version"], capture_output=True, text=True)
        m = re.search(r"POV-Ray (\S+)", res.stdout + res.stderr)
        return m.group(1) if m else "unknown"
    except OSError:
        return "missing"


def povray(pov: Path, out_png: Path, size, aa: list[str], threads: int, alpha: bool = True) -> dict:
    """POV-Ray on `pov` into `out_png` (same folder) at size, with the antialiasing options
    `aa`: {"wall_s", "cpu_s", "parse_s", "bounding_s", "trace_s" (its statistics),
    "pixels_traced", "aa_samples"}; exits on failure."""
    # POV-Ray's I/O restrictions (Debian's povray.conf) allow writing below the current
    # directory: run it in the output folder with relative names.
    cmd = [
        "povray",
        f"+I{pov.name}",
        f"+O{out_png.name}",
        f"+W{size[0]}",
        f"+H{size[1]}",
        *aa,
        "+UA" if alpha else "-UA",
        "+FN8",
        "File_Gamma=sRGB",
        "-D",
        f"+WT{threads}",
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


def pov_own_s(run: dict) -> float:
    """POV-Ray's own time for a run: parse + bounding + trace, from its statistics."""
    return run.get("parse_s", 0.0) + run.get("bounding_s", 0.0) + run.get("trace_s", 0.0)
