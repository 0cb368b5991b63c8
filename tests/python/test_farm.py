"""softex.farm: an animation's frames as Dask tasks on a LocalCluster of 2 worker processes × 1
thread, against `softex animate` (the binary) into a directory: the same frame files, byte for
byte; a worker killed mid-render; reruns that render only what is missing; the job-array path
(`--shard K/4` processes side by side); the encode step against `softex animate OUT.mp4`.

The package is `sx` here: the fixture `softex` runs the binary."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from distributed import Client, LocalCluster

import softex as sx
from softex.farm import render_animation

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SMALL = dict(size=(96, 72), samples=4)
SMALL_ARGS = ["--size", "96x72", "--samples", "4"]


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    """A 12-frame animation: Figure 2's splitting droplet in half a second at 24 fps."""
    text = (EXAMPLES / "fig2-centroid-split.toml").read_text()
    assert "\nduration = 2.0\n" in text
    path = tmp_path_factory.mktemp("scene") / "split12.toml"
    path.write_text(text.replace("\nduration = 2.0\n", "\nduration = 0.5\n"))
    assert sx.load(path).frame_count == 12
    return path


@pytest.fixture(scope="module")
def client():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as c:
            yield c


def frames_of(d):
    return {p.name: p.read_bytes() for p in sorted(Path(d).iterdir())}


def temporaries(d):
    return [p.name for p in Path(d).iterdir() if p.name.endswith(".tmp")]


@pytest.fixture(scope="module")
def reference(softex, scene_file, tmp_path_factory):
    """`softex animate SCENE -o DIR/` with the small options: the frames every test compares with."""
    d = tmp_path_factory.mktemp("ref") / "frames"
    softex.run("animate", scene_file, "-o", f"{d}/", *SMALL_ARGS)
    frames = frames_of(d)
    assert list(frames) == [f"frame_{k:05d}.png" for k in range(12)]
    return frames


def test_local_cluster_frames_are_softex_animate_bytes(client, scene_file, reference, tmp_path):
    out = tmp_path / "frames"
    s = render_animation(sx.load(scene_file), out, client=client, progress=False, **SMALL)
    assert frames_of(out) == reference
    assert (s["rendered"], s["skipped"], s["failed"], s["errors"]) == (12, 0, 0, [])
    assert sum(s["workers"].values()) == 12 and set(s["workers"]) <= set(client.nthreads())
    assert (s["first"], s["last"], s["total"], s["width"], s["height"], s["samples"]) == (0, 11, 12, 96, 72, 4)
    assert s["tasks"] == 12 and s["chunk"] == 1 and s["time"] > 0
    # One rayon thread per Dask thread: the workers' pools start with RAYON_NUM_THREADS = 1.
    assert set(client.run(lambda: os.environ.get("RAYON_NUM_THREADS")).values()) == {"1"}


def test_chunks_and_a_frame_range(client, scene_file, reference, tmp_path):
    out = tmp_path / "frames"
    # A scene file's path is read on the client; chunks of up to 4 consecutive frames.
    s = render_animation(scene_file, out, client=client, frames=(2, 9), chunk=4, progress=False, **SMALL)
    assert (s["rendered"], s["tasks"], s["chunk"]) == (8, 2, 4)
    assert frames_of(out) == {k: v for k, v in reference.items() if 2 <= int(k[6:11]) <= 9}


def test_rerun_renders_nothing_then_exactly_the_deleted_frames(client, scene_file, reference, tmp_path):
    out = tmp_path / "frames"
    scene = sx.load(scene_file)
    render_animation(scene, out, client=client, progress=False, **SMALL)
    before = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in out.iterdir()}

    seen = []
    s = render_animation(scene, out, client=client, progress=lambda done, total: seen.append((done, total)), **SMALL)
    assert (s["rendered"], s["skipped"], s["tasks"], s["workers"]) == (0, 12, 0, {})
    assert seen == []  # nothing to do, nothing reported
    assert {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in out.iterdir()} == before

    for k in (3, 8):
        (out / f"frame_{k:05d}.png").unlink()
    s = render_animation(scene, out, client=client, progress=lambda done, total: seen.append((done, total)), **SMALL)
    assert (s["rendered"], s["skipped"], s["failed"], s["tasks"]) == (2, 10, 0, 2)
    assert sorted(seen) == [(1, 2), (2, 2)]
    after = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in out.iterdir()}
    changed = sorted(name for name in after if after[name] != before.get(name))
    assert changed == ["frame_00003.png", "frame_00008.png"]
    assert frames_of(out) == reference


def test_encode_is_softex_animate_video(softex, client, scene_file, tmp_path):
    for ext in ("mp4", "webm"):
        ref = tmp_path / f"ref.{ext}"
        softex.run("animate", scene_file, "-o", ref, *SMALL_ARGS)
        out = tmp_path / f"frames-{ext}"
        video = tmp_path / f"farm.{ext}"
        s = render_animation(scene_file, out, client=client, encode=video, progress=False, **SMALL)
        assert s["encoded"] == str(video)
        assert temporaries(tmp_path) == []
        if ext == "mp4":
            assert video.read_bytes() == ref.read_bytes()
        else:
            # The WebM muxer writes a random segment UID; the encoded frames are the same bytes.
            def packets(p):
                cmd = ["ffmpeg", "-loglevel", "error", "-i", str(p), "-map", "0:v", "-c", "copy", "-f", "md5", "-"]
                return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout

            assert packets(video) == packets(ref)


def test_errors(client, scene_file, tmp_path):
    scene = sx.load(scene_file)
    with pytest.raises(ValueError, match=r"frames 10\.\.12 are outside the animation, which has 12 frames, 0\.\.11"):
        render_animation(scene, tmp_path / "a", client=client, frames=(10, 12))
    with pytest.raises(ValueError, match="Scene.at is a single moment"):
        render_animation(scene.at(0.1), tmp_path / "a", client=client)
    with pytest.raises(ValueError, match="chunk must be"):
        render_animation(scene, tmp_path / "a", client=client, chunk=0)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="exists and is not a directory"):
        render_animation(scene, tmp_path / "file", client=client)
    with pytest.raises(ValueError, match=r"\.mp4 \(H\.264\) or \.webm"):
        render_animation(scene, tmp_path / "a", client=client, encode=tmp_path / "x.gif")
    assert not (tmp_path / "a").exists()

    # An option the engine refuses fails every task (no retries here), and the summary says so.
    s = render_animation(scene, tmp_path / "b", client=client, frames=(0, 2), samples=0, retries=0, progress=False)
    assert (s["rendered"], s["failed"], s["failed_frames"]) == (0, 3, [0, 1, 2])
    assert len(s["errors"]) == 3 and all("samples" in e for e in s["errors"]), s["errors"]


def run_farm(*args):
    return subprocess.run(
        [sys.executable, "-m", "softex.farm", *map(str, args)], capture_output=True, text=True, timeout=300
    )


def test_command_line(client, scene_file, reference, tmp_path):
    out = tmp_path / "frames"
    address = client.scheduler.address
    r = run_farm(scene_file, "-o", out, "--scheduler", address, "--frames", "2..5", *SMALL_ARGS, "--summary", "json")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert (s["rendered"], s["skipped"], s["failed"]) == (4, 0, 0)
    assert frames_of(out) == {k: v for k, v in reference.items() if 2 <= int(k[6:11]) <= 5}
    r = run_farm(scene_file, "-o", out, "--scheduler", address, "--frames", "0..5", *SMALL_ARGS)
    assert r.returncode == 0, r.stderr
    assert "2 frames rendered, 4 skipped, 0 failed" in r.stderr

    # Usage errors exit 2, before any cluster; an unreadable scene or a bad range exit 1.
    r = run_farm(scene_file, "-o", out, "--size", "96by72")
    assert r.returncode == 2 and "expected WIDTHxHEIGHT" in r.stderr
    r = run_farm(tmp_path / "missing.toml", "-o", out, "--frames", "0..99")
    assert r.returncode == 1 and "missing.toml" in r.stderr


def test_job_arrays_four_shards_side_by_side_then_encode(softex, softex_bin, scene_file, tmp_path):
    """The job-array path, with the example files themselves: examples/farm/slurm-array.sh as
    four array tasks at once (SLURM_ARRAY_TASK_ID 0..3, SHARDS=4) into one directory, the
    command of examples/farm/k8s-indexed-job.yaml as four pods' indices into another; both are
    the frames of one `softex animate DIR/`, and examples/farm/encode.sh makes of them the bytes
    of `softex animate SCENE -o OUT.mp4`."""
    import yaml

    farm = EXAMPLES / "farm"
    # The scripts run with the scene's [render] settings: small ones here.
    scene = tmp_path / "scene.toml"
    scene.write_text(scene_file.read_text() + "\n[render]\nwidth = 96\nheight = 72\nsamples = 4\n")
    ref, ref_mp4 = tmp_path / "ref", tmp_path / "ref.mp4"
    softex.run("animate", scene, "-o", f"{ref}/")
    softex.run("animate", scene, "-o", ref_mp4)
    env = dict(os.environ, PATH=f"{softex_bin.parent}{os.pathsep}{os.environ['PATH']}")

    def side_by_side(commands):
        procs = [subprocess.Popen(c, env=e, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                 for c, e in commands]
        for p in procs:
            _, err = p.communicate(timeout=300)
            assert p.returncode == 0, err

    slurm = tmp_path / "slurm"
    side_by_side(
        (["bash", str(farm / "slurm-array.sh"), str(scene), str(slurm)],
         dict(env, SLURM_ARRAY_TASK_ID=str(i), SHARDS="4", SLURM_CPUS_PER_TASK="1"))
        for i in range(4)
    )
    assert frames_of(slurm) == frames_of(ref) and temporaries(slurm) == []

    job = yaml.safe_load((farm / "k8s-indexed-job.yaml").read_text())
    pod = job["spec"]["template"]["spec"]["containers"][0]
    command = pod["command"] + pod["args"]
    assert command[:2] == ["sh", "-c"] and f"/{job['spec']['completions']} --resume" in command[2]
    # Four pods' worth: the same command, /shared being this test's directory, N = 4.
    script = command[2].replace("/shared/scene.toml", str(scene)).replace("/shared/", f"{tmp_path}/k8s/")
    script = script.replace(f"/{job['spec']['completions']} ", "/4 ")
    side_by_side((["sh", "-c", script], dict(env, JOB_COMPLETION_INDEX=str(i))) for i in range(4))
    assert frames_of(tmp_path / "k8s" / "frames") == frames_of(ref)

    # A preempted task reruns with --resume: its shard is complete, nothing is rendered.
    r = subprocess.run(["bash", str(farm / "slurm-array.sh"), str(scene), str(slurm)], capture_output=True,
                       text=True, env=dict(env, SLURM_ARRAY_TASK_ID="1", SHARDS="4"))
    assert r.returncode == 0 and "0 frames rendered" in r.stderr, r.stderr

    out = tmp_path / "shards.mp4"
    r = subprocess.run(["bash", str(farm / "encode.sh"), str(slurm), str(out), "24"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes() == ref_mp4.read_bytes()
    assert temporaries(tmp_path) == []
    (slurm / "frame_00004.png").unlink()
    r = subprocess.run(["bash", str(farm / "encode.sh"), str(slurm), str(out)], capture_output=True, text=True)
    assert r.returncode == 1 and "frames are missing" in r.stderr


def test_a_worker_killed_mid_render(softex, client, scene_file, tmp_path):
    """SIGKILL a worker process while it renders a frame: Dask reruns the task, the run completes,
    every frame is the bytes of `softex animate`, and no temporary file is left. Last in the file:
    the nanny restarts the worker, under a new address."""
    big = dict(size=(640, 480), samples=16)  # frames long enough (~0.1 s and more) to be caught mid-render
    ref = tmp_path / "ref"
    softex.run("animate", scene_file, "-o", f"{ref}/", "--size", "640x480", "--samples", "16")
    out = tmp_path / "frames"
    killed = {}

    def executing(dask_worker):
        return [str(ts.key) for ts in dask_worker.state.executing]

    def kill_a_busy_worker(done, total):
        if killed or done < 2:
            return
        pids = client.run(os.getpid)
        for address, keys in client.run(executing).items():
            if keys:
                # The frame it renders now (task keys are softex-frames-A-B-token).
                frame = int(keys[0].split("-")[2])
                if (out / f"frame_{frame:05d}.png").exists():
                    continue  # just written: try the other worker, or at the next report
                killed.update(address=address, frame=frame)
                os.kill(pids[address], signal.SIGKILL)
                return

    s = render_animation(sx.load(scene_file), out, client=client, progress=kill_a_busy_worker, **big)
    assert killed, "no worker was caught rendering"
    assert (s["failed"], s["errors"]) == (0, [])
    assert s["rendered"] + s["skipped"] == 12
    assert frames_of(out) == frames_of(ref)
    assert temporaries(out) == []
    client.wait_for_workers(2, timeout=60)
