"""Render farms on Dask: the frames of an animation as Dask tasks, on one machine or many.

``softex animate DIR/`` fills one machine; :func:`render_animation` spreads the same frames
over a Dask cluster (a ``LocalCluster``, machines reached over SSH, a Slurm or Kubernetes
cluster through dask-jobqueue or dask-kubernetes)::

    import softex
    from distributed import Client
    from softex.farm import render_animation

    client = Client("tcp://scheduler:8786")   # or client=None: a LocalCluster on this machine
    summary = render_animation(softex.load("scene.toml"), "/shared/frames", client=client,
                               size=(1920, 1080), encode="/shared/scene.mp4")
    print(summary["rendered"], summary["skipped"], summary["failed"], summary["workers"])

Each task renders a run of consecutive frames with ``Scene.animate(DIR/, frames=(a, b),
resume=True)`` into a directory every worker sees (a shared filesystem): the same frame files,
``frame_00000.png``, …, the same bytes, as ``softex animate DIR/``, each written atomically, so a
frame file is always complete. Frames already there are skipped, so rerunning after any failure
renders only what is missing. A task whose worker dies is rerun elsewhere by Dask (up to the
scheduler's ``distributed.scheduler.allowed-failures``, 3 by default); one that raises is retried
``retries`` times.

Workers render with one rayon thread per Dask thread (``RAYON_NUM_THREADS`` = the worker's thread
count, set when a worker joins unless its environment sets it already), so a worker's concurrent
tasks share as many render threads as it has Dask threads: no oversubscription.

From a shell: ``python -m softex.farm SCENE -o DIR [--scheduler tcp://host:8786] [--frames A..B]``
(``--help`` lists the rest). docs/farm.md in the repository covers clusters and job arrays.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path
from typing import Any, Callable, Literal, Sequence, Union

try:
    from distributed import Client, LocalCluster, WorkerPlugin, as_completed, get_worker
    from distributed.deploy.utils import nprocesses_nthreads
except ImportError as _e:  # pragma: no cover - depends on the environment
    raise ImportError(
        "softex.farm runs on Dask: install dask and distributed (pip install 'softex[farm]', or "
        "pip install 'dask[distributed]')"
    ) from _e

import softex

__all__ = ["render_animation", "encode_frames", "main", "RayonThreads", "frame_name"]

_Path = Union[str, "os.PathLike[str]"]
_Progress = Union[bool, None, Callable[[int, int], object]]

#: The environment variable rayon (softex's thread pool) reads when its pool starts.
RAYON_ENV = "RAYON_NUM_THREADS"

#: Scene texts at least this long are scattered to the workers once instead of travelling with
#: every task.
SCATTER_BYTES = 1 << 20

#: The video formats :func:`render_animation` can encode the frames into, with ffmpeg's encoder,
#: its muxer and its options: those of ``softex animate`` (crates/softex-cli/src/sink/video.rs),
#: so that the file has the bytes ``softex animate OUT`` writes (a test checks this).
_CODECS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    ".mp4": ("libx264", "mp4", ("-preset", "medium", "-crf", "18", "-movflags", "+faststart")),
    ".webm": (
        "libvpx-vp9",
        "webm",
        ("-crf", "32", "-b:v", "0", "-row-mt", "1", "-deadline", "good", "-cpu-used", "2"),
    ),
}


def frame_name(k: int, total: int) -> str:
    """The file name of frame ``k`` of an animation of ``total`` frames, as ``softex animate DIR/``
    names it: ``frame_`` and ``k`` in at least 5 digits (as many as ``total - 1`` has), ``.png``."""
    digits = max(5, len(str(max(total - 1, 0))))
    return f"frame_{k:0{digits}d}.png"


# --- the scene, as it travels to the workers ----------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _SceneSpec:
    """A scene file's text, its syntax and its name: what a worker reads the scene back from
    (``softex.Scene`` itself does not pickle)."""

    text: str
    format: Literal["toml", "json"]
    name: str
    digest: str

    @classmethod
    def of(cls, scene: softex.Scene) -> _SceneSpec:
        text = scene.text
        if text is None:
            raise ValueError("a scene from Scene.at is a single moment: farm the scene it came from")
        # A JSON scene is an object; a TOML document cannot start with `{`.
        fmt: Literal["toml", "json"] = "json" if text.lstrip("\ufeff \t\r\n").startswith("{") else "toml"
        digest = hashlib.sha256(f"{fmt}\0{scene.name}\0{text}".encode()).hexdigest()
        return cls(text, fmt, scene.name, digest)


_scenes: dict[str, softex.Scene] = {}
_scenes_lock = threading.Lock()


def _worker_scene(spec: _SceneSpec) -> softex.Scene:
    """The scene of ``spec``, read once per worker process (the last few kept)."""
    with _scenes_lock:
        scene = _scenes.get(spec.digest)
        if scene is None:
            scene = softex.loads(spec.text, spec.format, spec.name)
            if len(_scenes) >= 4:
                _scenes.pop(next(iter(_scenes)))
            _scenes[spec.digest] = scene
        return scene


# --- threads on the workers -----------------------------------------------------------------------


def _default_rayon_threads(nthreads: int) -> None:
    # rayon reads the variable when its global pool starts: at the first render in the process.
    os.environ.setdefault(RAYON_ENV, str(max(1, int(nthreads))))


class RayonThreads(WorkerPlugin):
    """A worker plugin: ``RAYON_NUM_THREADS`` = the worker's Dask thread count, unless the
    worker's environment sets it, so that a worker's concurrent renders share as many threads
    as it has Dask threads. :func:`render_animation` registers it; it takes effect in workers
    that have not rendered yet (rayon's pool starts once per process)."""

    name = "softex-rayon-threads"

    def setup(self, worker: Any) -> None:
        """Set the variable in the worker's process."""
        _default_rayon_threads(worker.state.nthreads)


def _render_chunk(
    spec: _SceneSpec, out_dir: str, first: int, last: int, options: dict[str, Any]
) -> dict[str, Any]:
    """The Dask task: frames ``first`` through ``last`` into ``out_dir``, those already there
    kept (``resume=True``). Returns the worker's address and the engine's counts."""
    worker = get_worker()
    _default_rayon_threads(worker.state.nthreads)
    started = time.perf_counter()
    scene = _worker_scene(spec)
    # A trailing slash: a directory of frames whatever the name looks like.
    s = scene.animate(os.path.join(out_dir, ""), frames=(first, last), resume=True, progress=False, **options)
    return {
        "worker": worker.address,
        "first": first,
        "last": last,
        "rendered": s["frames"]["rendered"],
        "skipped": s["frames"]["skipped"],
        "seconds": time.perf_counter() - started,
        "width": s["width"],
        "height": s["height"],
        "samples": s["samples"],
        "renderer": s["renderer"],
    }


# --- the client side --------------------------------------------------------------------------------


def _frame_range(frames: Any, total: int, name: str) -> tuple[int, int]:
    """``frames``: ``None`` (all), ``N`` or ``(A, B)`` (inclusive), checked against the animation."""
    if frames is None:
        return 0, total - 1
    if isinstance(frames, bool):
        raise TypeError(f"frames must be a frame number N or a pair (A, B), got {frames!r}")
    if isinstance(frames, int):
        first = last = frames
    else:
        try:
            first, last = frames
        except (TypeError, ValueError):
            raise TypeError(
                f"frames must be a frame number N or a pair (A, B): frames A through B, numbered from 0; "
                f"got {frames!r}"
            ) from None
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in (first, last)):
            raise TypeError(f"frames: A and B must be whole numbers, got {frames!r}")
    if first < 0 or last < 0:
        raise ValueError(f"frames: frame numbers start at 0, got {frames!r}")
    if first > last:
        raise ValueError(f"frames: {first}..{last} is empty: in A..B, A must not exceed B")
    if last >= total:
        asked = f"frame {first} is" if first == last else f"frames {first}..{last} are"
        raise ValueError(f"{name}: frames: {asked} outside the animation, which has {total} frames, 0..{total - 1}")
    return first, last


def _chunks(frames: Sequence[int], chunk: int) -> list[tuple[int, int]]:
    """Runs of consecutive frames, each at most ``chunk`` long."""
    out: list[tuple[int, int]] = []
    for k in frames:
        if out and out[-1][1] == k - 1 and k - out[-1][0] < chunk:
            out[-1] = (out[-1][0], k)
        else:
            out.append((k, k))
    return out


def _auto_chunk(missing: int, threads: int) -> int:
    # At least ~16 tasks per Dask thread (load balance, and a short tail), and at most 16 frames a
    # task; tasks cost a few milliseconds each, a frame usually far more.
    return max(1, min(16, missing // (16 * max(1, threads))))


def _check_encode(encode: _Path) -> tuple[Path, str, str, tuple[str, ...]]:
    path = Path(encode)
    codec = _CODECS.get(path.suffix.lower())
    if codec is None:
        raise ValueError(
            f"{path}: encode writes .mp4 (H.264) or .webm (VP9) from the frames, with the encoders and "
            "settings of softex animate; for a .gif or an animated .png run `softex animate SCENE -o "
            "NAME.gif` (it renders the frames itself)"
        )
    if not path.parent.is_dir():
        raise FileNotFoundError(f"{path}: the directory `{path.parent}` does not exist (create it first)")
    if path.is_dir():
        raise ValueError(f"{path}: is a directory, expected an output file name")
    encoder = codec[0]
    if shutil.which("ffmpeg") is None:
        raise RuntimeError(f"{path}: encoding video needs the `ffmpeg` program, which is not on PATH")
    listed = subprocess.run(
        ["ffmpeg", "-hide_banner", "-encoders"], capture_output=True, text=True, stdin=subprocess.DEVNULL
    ).stdout
    if not any(line.split()[1:2] == [encoder] for line in listed.splitlines()):
        raise RuntimeError(f"{path}: this ffmpeg has no {encoder} encoder (`ffmpeg -encoders` does not list it)")
    return path, *codec


def _png_size(path: Path) -> tuple[int, int]:
    with open(path, "rb") as f:
        head = f.read(24)
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise ValueError(f"{path}: not a PNG file")
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def _fps_arg(fps: float) -> str:
    # As Rust prints an f64 (softex passes `fps.to_string()`): 24.0 -> "24".
    text = repr(float(fps))
    return text[:-2] if text.endswith(".0") else text


def _ffmpeg_error(what: str, name: Path, log: Path) -> RuntimeError:
    lines = [line for line in log.read_text(errors="replace").splitlines() if line.strip()]
    tail = "\n".join(lines[-20:])
    return RuntimeError(f"{name}: ffmpeg failed ({what})" + (f":\n{tail}" if tail else ""))


def encode_frames(
    out_dir: _Path, output: _Path, first: int, last: int, total: int, fps: float
) -> Path:
    """Encode frames ``first`` through ``last`` of ``out_dir`` into ``output`` (.mp4 or .webm),
    with the encoder and settings of ``softex animate``: the frames' sRGB bytes go to ffmpeg
    as raw RGB (odd sides padded to even by repeating the last column and row), and ``output``
    appears only when complete. Returns ``output``."""
    import numpy as np

    path, encoder, muxer, options = _check_encode(output)
    folder = Path(out_dir)
    digits = len(frame_name(0, total)) - len("frame_.png")
    pattern = str(folder / f"frame_%0{digits}d.png")
    missing = [k for k in range(first, last + 1) if not (folder / frame_name(k, total)).is_file()]
    if missing:
        shown = ", ".join(map(str, missing[:10])) + (", …" if len(missing) > 10 else "")
        raise FileNotFoundError(f"{folder}: cannot encode {path}: frames missing: {shown}")
    width, height = _png_size(folder / frame_name(first, total))
    even = (width + width % 2, height + height % 2)
    count = last - first + 1
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    with tempfile.TemporaryDirectory() as logs:
        dec_log, enc_log = Path(logs, "decode"), Path(logs, "encode")
        try:
            with open(dec_log, "wb") as dl, open(enc_log, "wb") as el:
                decoder = subprocess.Popen(
                    ["ffmpeg", "-hide_banner", "-nostats", "-loglevel", "error"]
                    + ["-framerate", _fps_arg(fps), "-start_number", str(first), "-i", pattern]
                    + ["-frames:v", str(count), "-fps_mode", "passthrough"]
                    + ["-f", "rawvideo", "-pix_fmt", "rgb24", "pipe:1"],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.PIPE,
                    stderr=dl,
                )
                # The arguments of softex animate's video output (sink/video.rs), in its order.
                encoder_proc = subprocess.Popen(
                    ["ffmpeg", "-hide_banner", "-nostats", "-loglevel", "error", "-y"]
                    + ["-f", "rawvideo", "-pixel_format", "rgb24"]
                    + ["-video_size", f"{even[0]}x{even[1]}"]
                    + ["-framerate", _fps_arg(fps), "-i", "pipe:0", "-an"]
                    + ["-vf", "scale=out_color_matrix=bt709:out_range=tv", "-pix_fmt", "yuv420p"]
                    + ["-colorspace", "bt709", "-color_primaries", "bt709", "-color_trc", "bt709"]
                    + ["-color_range", "tv"]
                    + ["-c:v", encoder, *options, "-f", muxer, str(tmp)],
                    stdin=subprocess.PIPE,
                    stdout=subprocess.DEVNULL,
                    stderr=el,
                )
                assert decoder.stdout is not None and encoder_proc.stdin is not None
                size = width * height * 3
                written = 0
                try:
                    while written < count:
                        raw = decoder.stdout.read(size)
                        if len(raw) < size:
                            break
                        if even != (width, height):
                            rgb = np.frombuffer(raw, np.uint8).reshape(height, width, 3)
                            pad = ((0, even[1] - height), (0, even[0] - width), (0, 0))
                            raw = np.pad(rgb, pad, mode="edge").tobytes()
                        encoder_proc.stdin.write(raw)
                        written += 1
                except BrokenPipeError:
                    pass
                finally:
                    try:
                        encoder_proc.stdin.close()
                    except BrokenPipeError:
                        pass
                    decoder.stdout.close()
                    dec_rc = decoder.wait()
                    enc_rc = encoder_proc.wait()
            if dec_rc != 0:
                raise _ffmpeg_error("reading the frames", path, dec_log)
            if enc_rc != 0:
                raise _ffmpeg_error("encoding", path, enc_log)
            if written != count:
                raise RuntimeError(f"{path}: ffmpeg read {written} of the {count} frames of {folder}")
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
    return path


class _Shown:
    """Progress on the client: ``DIR: done/total frames`` on standard error (as Scene.animate
    prints it), a callable ``progress(done, total)``, or nothing."""

    def __init__(self, progress: _Progress, name: str, total: int) -> None:
        if not (progress is None or isinstance(progress, bool) or callable(progress)):
            raise TypeError("progress must be True, False or a callable progress(done, total)")
        self.progress, self.name, self.total, self.done = progress, name, total, 0
        self.shown = False

    def add(self, n: int) -> None:
        self.done += n
        if self.progress is True:
            sys.stderr.write(f"\r{self.name}: {self.done}/{self.total} frames")
            sys.stderr.flush()
            self.shown = True
        elif callable(self.progress):
            self.progress(self.done, self.total)

    def end(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _local_cluster() -> tuple[Client, LocalCluster]:
    """A LocalCluster sized to this machine (distributed's own split of its cores into worker
    processes and threads), each worker with RAYON_NUM_THREADS = its threads."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    workers, threads = nprocesses_nthreads(cores)
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=threads,
        processes=True,
        dashboard_address=None,
        env={RAYON_ENV: str(threads)},
    )
    return Client(cluster), cluster


def render_animation(
    scene: softex.Scene | _Path,
    out_dir: _Path,
    client: Client | None = None,
    frames: int | tuple[int, int] | None = None,
    size: tuple[int, int] | None = None,
    samples: int | None = None,
    renderer: Literal["raster", "raytrace"] | None = None,
    chunk: int | None = None,
    *,
    encode: _Path | None = None,
    retries: int = 2,
    progress: _Progress = True,
) -> dict[str, Any]:
    """Render the animation's frames on a Dask cluster into the directory ``out_dir``.

    ``scene``: a :class:`softex.Scene` (not one from ``Scene.at``), or a scene file's path
    (read here, on the client). ``out_dir``: a directory that every worker sees at this path
    (a shared filesystem), created if missing; frames are written there as ``softex animate
    out_dir/`` writes them (``frame_00000.png``, …, the same bytes), each file atomically. The
    client lists it too (to skip what is there, and to encode).

    ``client``: a ``distributed.Client``; ``None`` starts a ``LocalCluster`` sized to this
    machine for the call (closed at the end). ``frames``: ``N`` or ``(A, B)`` (inclusive, from
    0) as ``softex animate --frames``; ``None`` is every frame. ``size``, ``samples``,
    ``renderer``: as :meth:`softex.Scene.animate` (default: the scene's ``[render]`` table).
    ``chunk``: frames per task (consecutive); ``None`` picks about 16 tasks per Dask thread, at
    most 16 frames a task.

    Frames already in ``out_dir`` are skipped: rerunning after a failure renders only what is
    missing. A task whose worker dies is rerun on another (Dask's ``allowed-failures``); one
    that raises is retried ``retries`` times, then counted as failed while the others go on.
    Workers render with ``RAYON_NUM_THREADS`` = their Dask thread count (see
    :class:`RayonThreads`).

    ``encode``: a ``.mp4`` or ``.webm`` file to encode the frames into once all are there (on
    the client, with ffmpeg and the settings of ``softex animate``: the same bytes). ``progress``:
    ``True`` prints ``out_dir: done/total frames`` on standard error as tasks finish, a callable
    gets ``(done, total)``, ``False`` is quiet.

    Returns a summary dict: ``rendered``, ``skipped``, ``failed`` (frame counts),
    ``failed_frames`` and ``errors`` (one message per failed task), ``time`` (seconds for the
    whole call, a LocalCluster's start included),
    ``workers`` (frames rendered per worker address), ``tasks``, ``chunk``, ``first``, ``last``,
    ``total`` (frames in the animation), ``width``, ``height``, ``samples``, ``renderer`` (of the
    frames rendered, ``None`` when none was), ``output`` (``out_dir``) and ``encoded`` (the video's
    path, or ``None``).
    """
    started = time.perf_counter()
    if not isinstance(scene, softex.Scene):
        scene = softex.load(scene)
    spec = _SceneSpec.of(scene)
    total = scene.frame_count
    first, last = _frame_range(frames, total, scene.name)
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        raise ValueError(f"chunk must be a whole number of frames >= 1, got {chunk!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be a whole number >= 0, got {retries!r}")
    if encode is not None:
        _check_encode(encode)
    options = {k: v for k, v in (("size", size), ("samples", samples), ("renderer", renderer)) if v is not None}
    folder = Path(out_dir)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{folder}: exists and is not a directory (frames go into a directory)")
    wanted = range(first, last + 1)
    on_disk = {k for k in wanted if (folder / frame_name(k, total)).is_file()}
    missing = [k for k in wanted if k not in on_disk]
    shown = _Shown(progress, str(folder), len(missing))

    own: LocalCluster | None = None
    results: list[dict[str, Any]] = []
    failures: list[tuple[tuple[int, int], str]] = []
    tasks: list[tuple[int, int]] = []
    size_of_chunk = chunk or 1
    try:
        if missing:
            if client is None:
                client, own = _local_cluster()
            client.register_plugin(RayonThreads(), name=RayonThreads.name)
            threads = sum(client.nthreads().values())
            size_of_chunk = chunk or _auto_chunk(len(missing), threads)
            tasks = _chunks(missing, size_of_chunk)
            arg: Any = spec
            if len(spec.text) >= SCATTER_BYTES:
                # Once to every worker (not just one, whose loss would lose it).
                arg = client.scatter(spec, broadcast=True, hash=False)
            token = uuid.uuid4().hex[:8]
            futures = client.map(
                _render_chunk,
                [arg] * len(tasks),
                [str(folder)] * len(tasks),
                [a for a, _ in tasks],
                [b for _, b in tasks],
                [options] * len(tasks),
                key=[f"softex-frames-{a}-{b}-{token}" for a, b in tasks],
                retries=retries,
                pure=False,
            )
            span = {f.key: t for f, t in zip(futures, tasks)}
            try:
                for future in as_completed(futures):
                    a, b = span[future.key]
                    try:
                        results.append(future.result())
                    except Exception as e:  # the task's error, or KilledWorker
                        failures.append(((a, b), f"frames {a}..{b}: {type(e).__name__}: {e}"))
                    shown.add(b - a + 1)
                    future.release()
            except BaseException:
                client.cancel(futures)
                raise
            finally:
                shown.end()
    finally:
        if own is not None:
            assert client is not None
            client.close()
            own.close()

    failed_frames: list[int] = []
    for (a, b), _ in failures:
        failed_frames += [k for k in range(a, b + 1) if not (folder / frame_name(k, total)).is_file()]
    workers: dict[str, int] = {}
    for r in sorted(results, key=lambda r: r["worker"]):
        workers[r["worker"]] = workers.get(r["worker"], 0) + r["rendered"]
    one = results[0] if results else {}
    summary: dict[str, Any] = {
        "output": str(folder),
        "first": first,
        "last": last,
        "total": total,
        "rendered": sum(r["rendered"] for r in results),
        "skipped": len(on_disk) + sum(r["skipped"] for r in results),
        "failed": len(failed_frames),
        "failed_frames": sorted(failed_frames),
        "errors": [message for _, message in failures],
        "time": 0.0,
        "workers": workers,
        "tasks": len(tasks),
        "chunk": size_of_chunk,
        "width": one.get("width"),
        "height": one.get("height"),
        "samples": one.get("samples"),
        "renderer": one.get("renderer"),
        "encoded": None,
    }
    if encode is not None and not failed_frames:
        summary["encoded"] = str(encode_frames(folder, encode, first, last, total, scene.fps))
    summary["time"] = time.perf_counter() - started
    return summary


# --- the command line --------------------------------------------------------------------------------


def _parse_frames(text: str) -> int | tuple[int, int]:
    a, sep, b = text.partition("..")
    try:
        return (int(a), int(b)) if sep else int(a)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N or A..B (frame numbers from 0), got {text!r}") from None


def _parse_size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    try:
        if sep and int(w) > 0 and int(h) > 0:
            return int(w), int(h)
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 1280x720, got {text!r}")


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return n


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m softex.farm",
        description=(
            "Render an animation's frames on a Dask cluster into a directory on a shared filesystem: "
            "the frame files of `softex animate DIR/`, those already there skipped."
        ),
        epilog="docs/farm.md: clusters (local, SSH, Slurm, Kubernetes) and job arrays.",
    )
    p.add_argument("scene", nargs="?", help="the scene file (default: the built-in animation)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="the frame directory (shared)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="a running Dask scheduler, e.g. tcp://host:8786 (default: a local cluster on this machine)",
    )
    p.add_argument("--frames", type=_parse_frames, metavar="A..B", help="only frames A through B (or frame N)")
    p.add_argument("--size", type=_parse_size, metavar="WxH", help="image size (default: the scene's, else 640x480)")
    p.add_argument("--samples", type=_positive, metavar="N", help="sub-samples per pixel")
    p.add_argument("--renderer", choices=["raster", "raytrace"], help="the renderer")
    p.add_argument("--chunk", type=_positive, metavar="N", help="frames per task (default: automatic)")
    p.add_argument("--retries", type=int, default=2, metavar="N", help="retries of a failing task (default 2)")
    p.add_argument("--encode", metavar="FILE", help="then encode the frames into FILE (.mp4 or .webm)")
    p.add_argument("--workers", type=_positive, metavar="N", help="local cluster: worker processes")
    p.add_argument("--threads", type=_positive, metavar="N", help="local cluster: threads per worker")
    p.add_argument("--summary", choices=["text", "json"], default="text", help="json: one line on standard output")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress counter")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m softex.farm``: returns the exit status (0 done, 1 frames failed or an error,
    2 a usage error)."""
    args = _parser().parse_args(argv)
    name = "softex.farm"
    try:
        scene = softex.load(args.scene) if args.scene else softex.default_animation()
        client = cluster = None
        if args.scheduler:
            if args.workers or args.threads:
                raise ValueError("--workers and --threads size a local cluster; not with --scheduler")
            client = Client(args.scheduler)
        elif args.workers or args.threads:
            workers, threads = nprocesses_nthreads(
                len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
            )
            workers, threads = args.workers or workers, args.threads or threads
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=threads,
                processes=True,
                dashboard_address=None,
                env={RAYON_ENV: str(threads)},
            )
            client = Client(cluster)
        try:
            s = render_animation(
                scene,
                args.output,
                client=client,
                frames=args.frames,
                size=args.size,
                samples=args.samples,
                renderer=args.renderer,
                chunk=args.chunk,
                encode=args.encode,
                retries=args.retries,
                progress=not args.quiet and args.summary == "text",
            )
        finally:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
    except softex.SceneError as e:
        print(e, file=sys.stderr)
        return 1
    except (ValueError, TypeError, OSError, RuntimeError) as e:
        print(f"{name}: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{name}: interrupted: the frames finished so far are in {args.output}; rerun to go on", file=sys.stderr)
        return 130
    if args.summary == "json":
        print(json.dumps(s))
    else:
        per = ", ".join(f"{w} {n}" for w, n in s["workers"].items())
        line = (
            f"{s['output']}: {s['rendered']} frames rendered, {s['skipped']} skipped, {s['failed']} failed "
            f"in {s['time']:.1f} s ({s['tasks']} tasks of up to {s['chunk']} frame{'s' if s['chunk'] != 1 else ''}"
            + (f"; per worker: {per}" if per else "")
            + ")"
        )
        print(line, file=sys.stderr)
        if s["encoded"]:
            print(f"{s['encoded']}: encoded frames {s['first']}..{s['last']}", file=sys.stderr)
    for e in s["errors"]:
        print(f"{name}: error: {e}", file=sys.stderr)
    if s["failed"]:
        print(f"{name}: {s['failed']} frames failed; fix the cause and rerun the same command to render them", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    # `python -m softex.farm` runs this file as `__main__`; the tasks must name functions of the
    # importable module `softex.farm` (which workers import), not of `__main__`.
    from softex.farm import main as _main

    sys.exit(_main())
