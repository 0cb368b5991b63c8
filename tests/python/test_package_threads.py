"""The Python package and threads: the GIL is released while softex works (other Python
threads run, two renders overlap), and Ctrl-C (SIGINT) stops a long mesh, render or animation
promptly, leaving no partial file."""

import os
import resource
import signal
import subprocess
import sys
import textwrap
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from PIL import Image as PILImage

import softex as sx


def blobs(n, radius, seed=1):
    """`n` random keys in the unit cube (the benchmark scenes' layout), as a scene dict."""
    rng = np.random.default_rng(seed)
    return {
        "magic": 0.5,
        "key": [{"position": p, "radius": radius} for p in rng.uniform(0.2, 0.8, size=(n, 3))],
    }


@pytest.fixture(scope="module")
def busy_scene():
    return sx.Scene.from_dict(blobs(200, 0.1))


def test_python_threads_run_while_softex_renders(busy_scene):
    # A render on another thread; this thread keeps ticking. Were the GIL held for the
    # render, the longest gap between ticks would be the render's whole time.
    done = threading.Event()
    took = []

    def render():
        t = time.perf_counter()
        busy_scene.render(size=(1280, 960), cell=0.004)
        took.append(time.perf_counter() - t)
        done.set()

    worker = threading.Thread(target=render)
    ticks = [time.perf_counter()]
    worker.start()
    while not done.is_set():
        time.sleep(0.005)
        ticks.append(time.perf_counter())
    worker.join()
    gap = float(np.max(np.diff(ticks)))
    # Held, the GIL would stall this thread for the whole render; released, for a few ticks.
    assert gap < took[0] / 3, f"this thread stalled for {gap:.2f} s of a {took[0]:.2f} s render"


def test_eval_and_mesh_release_the_gil(busy_scene):
    pts = np.random.default_rng(0).uniform(0, 1, size=(2_000_000, 3))
    for work in (lambda: busy_scene.eval(pts), lambda: busy_scene.mesh(cell=0.003)):
        done = threading.Event()
        worker = threading.Thread(target=lambda: (work(), done.set()))
        ticks = [time.perf_counter()]
        worker.start()
        while not done.is_set():
            time.sleep(0.005)
            ticks.append(time.perf_counter())
        worker.join()
        assert float(np.max(np.diff(ticks))) < 0.2


def busy_cpu_seconds():
    """(CPU seconds the whole machine has used, from /proc/stat; those of this process)."""
    fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fields[:8])
    machine = (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")
    own = resource.getrusage(resource.RUSAGE_SELF)
    return machine, own.ru_utime + own.ru_stime


def test_two_renders_in_threads_run_at_the_same_time(busy_scene):
    # Each render already runs on rayon's pool (every core), so two at once gain only from
    # the parts of a render that leave a core idle; were the GIL held, they would run one
    # after the other. One render and a pair in two threads, alternating three times.
    def one():
        return busy_scene.render(size=(640, 480), cell=0.004)

    def inside(img):
        # The render's own stage timings, taken in the core around each stage.
        st = img.stats
        return st["mesh_s"] + st["raster_s"] + st["shade_s"]

    first = one()  # warm-up, and the reference image
    singles, pairs, overlap = [], [], []
    cpu0, t0 = busy_cpu_seconds(), time.perf_counter()
    with ThreadPoolExecutor(2) as pool:
        for _ in range(3):
            t = time.perf_counter()
            one()
            singles.append(time.perf_counter() - t)
            t = time.perf_counter()
            images = [f.result() for f in [pool.submit(one), pool.submit(one)]]
            pairs.append(time.perf_counter() - t)
            # Two renders one after the other fit their stages into the pair's time; running
            # at the same time, their stages together last longer than it.
            overlap.append(sum(inside(img) for img in images) / pairs[-1])
            for img in images:
                assert np.array_equal(np.asarray(img), np.asarray(first)), "threads give the same image"
    cpu1, wall = busy_cpu_seconds(), time.perf_counter() - t0
    others = ((cpu1[0] - cpu0[0]) - (cpu1[1] - cpu0[1])) / ((os.cpu_count() or 1) * wall)
    single, both = min(singles), min(pairs)
    note = (f"one render {single:.2f} s, two in threads {both:.2f} s ({both / single:.2f}x); the pair's "
            f"stages add up to {min(overlap):.2f}x its time; other processes took {others:.0%} of the CPU")
    print(note)
    # The proof that both ran at once is the overlap of their own stage timings, not the wall
    # time: one render already keeps both cores busy, so a pair's wall time (printed above, a
    # figure for BENCHMARKS.md, not a timed assertion) gains only from a render's idle parts.
    assert min(overlap) > 1.3, f"the two renders did not run at the same time: {note}"


# A child that starts long work, says so, and reports how it ended.
CHILD = textwrap.dedent(
    r"""
    import sys, time, numpy as np, softex
    rng = np.random.default_rng(1)
    scene = softex.Scene.from_dict({"magic": 0.5, "key": [
        {"position": p, "radius": 0.1} for p in rng.uniform(0.2, 0.8, size=(200, 3))]})
    big = dict(max_cells=10**12, max_triangles=10**12)
    work = {
        "mesh": lambda: scene.mesh(cell=0.0005, **big),
        "render": lambda: scene.render(size=(640, 480), cell=0.0005, **big),
        "eval": lambda: [scene.eval(pts) for pts in [rng.uniform(0.2, 0.8, (5_000_000, 3))] * 1000],
        "gif": lambda: scene.animate("out.gif", size=(320, 240), cell=0.001, **big, progress=False),
        "frames": lambda: softex.default_animation().animate("frames/", fps=4800, size=(64, 48), samples=1,
                                                             progress=False),
    }[sys.argv[1]]
    print("started", flush=True)
    t = time.perf_counter()
    try:
        work()
        print("finished", flush=True)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
    """
)


@pytest.mark.parametrize("what", ["mesh", "render", "eval", "gif"])
def test_ctrl_c_stops_long_work_promptly_and_leaves_no_file(tmp_path, what):
    child = subprocess.Popen([sys.executable, "-c", CHILD, what], cwd=tmp_path, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "started"
        time.sleep(1.0)
        assert child.poll() is None, "the work ended before the interrupt"
        sent = time.perf_counter()
        child.send_signal(signal.SIGINT)
        out, _ = child.communicate(timeout=30)
        took = time.perf_counter() - sent
    finally:
        child.kill()
        child.wait()
    assert out.strip() == "interrupted", out
    assert took < 1.5, f"{what}: {took:.2f} s from SIGINT to exit"
    assert list(tmp_path.iterdir()) == [], "no partial or temporary file"


def test_ctrl_c_during_an_animation_into_a_directory_keeps_only_whole_frames(tmp_path):
    # Many small frames: the interrupt lands between or within frames; every frame file
    # there is complete, and no temporary file is left.
    child = subprocess.Popen([sys.executable, "-c", CHILD, "frames"], cwd=tmp_path, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "started"
        time.sleep(1.5)
        assert child.poll() is None, "the animation ended before the interrupt"
        child.send_signal(signal.SIGINT)
        out, _ = child.communicate(timeout=30)
    finally:
        child.kill()
        child.wait()
    assert out.strip() == "interrupted", out
    files = sorted(os.listdir(tmp_path / "frames"))
    # 2 s at 4800 fps: 9600 frames in all; the interrupt came before the last one.
    assert 0 < len(files) < 9600, f"{len(files)} frames"
    assert all(f.startswith("frame_") and f.endswith(".png") for f in files), files
    for f in files:
        with PILImage.open(tmp_path / "frames" / f) as im:
            im.load()
            assert im.size == (64, 48)
