"""Timing helpers: a function's median over repetitions after a warm-up, one timed call with
its CPU time, a timed child process, and two commands timed alternately."""

from __future__ import annotations

import resource
import subprocess
import time

import numpy as np


def timed(fn, reps: int):
    """A warm-up call of `fn`, then `reps` timed calls: (median seconds, every call's seconds,
    the last call's result)."""
    fn()
    times = []
    result = None
    for _ in range(reps):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), times, result


def timed_once(fn):
    """One call of `fn`: (result, wall seconds, CPU seconds of this process, all its threads)."""
    c, t = time.process_time(), time.perf_counter()
    result = fn()
    return result, time.perf_counter() - t, time.process_time() - c


def run_child(cmd, **kw):
    """Run `cmd`; (result, wall seconds, CPU seconds of the child and its descendants)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, **kw)
    wall = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return res, wall, cpu


def timed_pair(a_fn, b_fn, reps: int):
    """A warm-up of each, then `reps` alternating runs (a, b, a, b, ...): the per-run results
    of each, as two lists."""
    a_fn()
    b_fn()
    a_runs, b_runs = [], []
    for _ in range(reps):
        a_runs.append(a_fn())
        b_runs.append(b_fn())
    return a_runs, b_runs


def median_of(runs, key):
    """The median of `run[key]` over the runs that have it (NaN when none has)."""
    vals = [r[key] for r in runs if r.get(key) is not None]
    return float(np.median(vals)) if vals else float("nan")
