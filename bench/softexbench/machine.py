"""Machine facts for a benchmark's record, and CPU-time accounting: how much CPU time other
processes took while the benchmark ran (a check that nothing competed for the cores)."""

from __future__ import annotations

import datetime
import os
import platform
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

# Above this share of the machine's CPU time used by other processes, a run is "disturbed".
DISTURBED = 0.05


def machine_facts() -> dict:
    cpu = "unknown"
    try:
        m = re.search(r"^model name\s*:\s*(.+)$", Path("/proc/cpuinfo").read_text(), re.M)
        if m:
            cpu = m.group(1).strip()
    except OSError:
        pass

    def cmd(*args):
        try:
            return subprocess.run(args, capture_output=True, text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return "unknown"

    return {
        "nproc": cmd("nproc"),
        "cpu": cpu,
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "rustc": cmd("rustc", "--version"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "loadavg": Path("/proc/loadavg").read_text().split()[0] if Path("/proc/loadavg").exists() else "?",
    }


def cpu_seconds() -> tuple[float, float]:
    """(CPU seconds used so far by the whole machine, from /proc/stat; by this process and
    its waited-for children, from getrusage)."""
    try:
        f = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]
        user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in f[:8])
        busy = (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError):
        busy = float("nan")
    own = sum(
        getattr(resource.getrusage(w), f)
        for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
        for f in ("ru_utime", "ru_stime")
    )
    return busy, own


def other_cpu_seconds(start: tuple[float, float]) -> float:
    """CPU seconds used since `start` by processes other than this one and its children."""
    busy, own = cpu_seconds()
    return (busy - start[0]) - (own - start[1])


class Run:
    """One benchmark run: the machine facts at its start (`facts`, plus `extra`), then, after
    `finish()`, its wall time and the CPU time other processes took meanwhile."""

    def __init__(self, **extra):
        self.facts = machine_facts()
        self.facts.update(extra)
        self._cpu0 = cpu_seconds()
        self._t0 = time.perf_counter()
        self.total_s = float("nan")

    def elapsed(self) -> float:
        """Seconds since the run started."""
        return time.perf_counter() - self._t0

    def finish(self) -> float:
        """Ends the run: sets `total_s` and the facts `other_cpu_s`, `available_cpu_s` (cores
        × wall time) and `busy_frac` (their ratio); warns when the run was disturbed."""
        self.total_s = self.elapsed()
        self.facts["other_cpu_s"] = other_cpu_seconds(self._cpu0)
        self.facts["available_cpu_s"] = (os.cpu_count() or 1) * self.total_s
        self.facts["busy_frac"] = self.facts["other_cpu_s"] / self.facts["available_cpu_s"]
        return self.total_s

    @property
    def disturbed(self) -> bool:
        """Whether other processes used more than DISTURBED of the CPU time (after `finish`)."""
        return self.facts.get("busy_frac", 0.0) > DISTURBED

    def warn_if_disturbed(self) -> None:
        if self.disturbed:
            print(
                f"\nwarning: other processes used {100 * self.facts['busy_frac']:.0f}% of the CPU time "
                "during the run; the figures are disturbed (rerun on a quiet machine)",
                file=sys.stderr,
            )
