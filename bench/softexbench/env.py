"""Where things are (the repository, bench/out, BENCHMARKS.md, the release binaries) and the
run's knobs: the smoke mode and the repetition counts."""

from __future__ import annotations

import os
from pathlib import Path

BENCH = Path(__file__).resolve().parent.parent
ROOT = BENCH.parent
OUT = BENCH / "out"
RELEASE = ROOT / "target" / "release"
SOFTEX = RELEASE / "softex"

# BENCH_SMOKE=1: a quick run that checks a script end to end (the smallest scenes, one
# repetition) and writes its BENCHMARKS.md section and pictures under bench/out/smoke/ (a copy
# of BENCHMARKS.md), never over the recorded figures.
SMOKE = os.environ.get("BENCH_SMOKE", "") not in ("", "0")
SMOKE_DIR = OUT / "smoke"
BENCHMARKS = (SMOKE_DIR if SMOKE else ROOT) / "BENCHMARKS.md"
# The pictures BENCHMARKS.md links (as docs/images/bench/..., relative to its own folder).
IMAGES = (SMOKE_DIR if SMOKE else ROOT) / "docs" / "images" / "bench"


def reps(name: str, default: int) -> int:
    """A repetition count: $name when set, else 1 in smoke mode, else `default`."""
    value = os.environ.get(name)
    if value:
        return int(value)
    return 1 if SMOKE else default


def smoke_subset(items: list, keep: int = 1) -> list:
    """`items`, or only the first `keep` of them in smoke mode."""
    return items[:keep] if SMOKE else items
