"""BENCHMARKS.md: rewriting one benchmark's `## Section` and its row of the how-to-run table
(`write_section`), and the end of a run: the table, failed cross-checks, the raw results."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

from . import env
from .machine import Run

# A new BENCHMARKS.md starts with this; each benchmark adds its own row to the table.
INTRO = """# Benchmarks

Speed targets are checked by benchmarks that run softex side by side with a peer
implementation in one run, on the same machine, and are reported as ratios. The peers are
installed by the bench scripts themselves into `bench/.venv` (git-ignored); generated inputs
and raw results go to `bench/out/` (git-ignored). Each section's figures come from one run of
its script, on the machine it lists.

How to run each benchmark, from the repository root:

| benchmark | command | takes |
| --- | --- | --- |
"""

HOWTO = re.compile(r"^\| benchmark \| command \| takes \|\n\| --- \| --- \| --- \|\n(?:\|.*\|\n)*", re.M)


def write_section(title: str, section: str, script: str, takes: str, after: str | None = None) -> Path:
    """Write `section` (starting with `## title`) into BENCHMARKS.md in place of the old
    `## title` section, or, when there is none, after the section `after` (if any) or at the
    end; and set the how-to-run table's row `| title | `script` | takes |`, in place or after
    the last row. Returns the file written (env.BENCHMARKS: a copy under bench/out/smoke/ in
    smoke mode, seeded from the real one)."""
    path = env.BENCHMARKS
    source = path if path.exists() else env.ROOT / "BENCHMARKS.md"
    text = source.read_text() if source.exists() else INTRO
    text = _set_howto_row(text, title, f"| {title} | `{script}` | {takes} |")
    text = _set_section(text, title, section, after)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _set_howto_row(text: str, title: str, row: str) -> str:
    table = HOWTO.search(text)
    if not table:
        return text
    old = re.search(rf"^\| {re.escape(title)} \|.*$", table.group(0), re.M)
    if old:
        start, end = table.start() + old.start(), table.start() + old.end()
        return text[:start] + row + text[end:]
    return text[: table.end()] + row + "\n" + text[table.end() :]


def _section_span(text: str, title: str):
    """(start, end, whether another section follows) of `## title`, or None."""
    m = re.search(rf"^## {re.escape(title)}\s*$", text, re.M)
    if not m:
        return None
    nxt = re.search(r"^## ", text[m.end() :], re.M)
    return m.start(), (m.end() + nxt.start() if nxt else len(text)), nxt is not None


def _set_section(text: str, title: str, section: str, after: str | None) -> str:
    span = _section_span(text, title)
    if span:
        start, end, more = span
        return text[:start] + section + ("\n" if more else "") + text[end:]
    prev = _section_span(text, after) if after else None
    if prev and prev[2]:
        return text[: prev[1]] + section + "\n" + text[prev[1] :]
    return text.rstrip("\n") + "\n\n" + section


def takes_minutes(total_s: float, after: str) -> str:
    """The how-to-run table's "takes" cell, from this run's wall time."""
    minutes = max(1, round(total_s / 60))
    return f"about {minutes} minute{'s' if minutes != 1 else ''} on 2 cores, after {after}"


def save_results(path: Path, run: Run, **data) -> None:
    """The raw results as JSON: {"machine": facts, "total_s", **data}."""
    path.write_text(
        json.dumps({"machine": run.facts, "total_s": run.total_s, **data}, indent=2, default=lambda o: None)
    )


def conclude(run: Run, table: str, failures: list[str]) -> None:
    """Print the results table (stdout), then the failed cross-checks and the disturbed-run
    warning, if any (stderr)."""
    print(table)
    if failures:
        print("\nCROSS-CHECK FAILED:\n  " + "\n  ".join(failures), file=sys.stderr)
    run.warn_if_disturbed()


def wrote(path: Path, run: Run) -> None:
    print(f"\nwrote {path.relative_to(env.ROOT)} ({run.total_s:.0f} s)", file=sys.stderr)
