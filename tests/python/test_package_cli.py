"""The Python package against the `softex` binary on the same scenes and options: the same
numbers, bytes and pixels (`eval`, `mesh`, `render`, `animate`).

The package is `sx` here: the fixture `softex` runs the binary."""

import io
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image as PILImage

import softex as sx

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
DROPLETS = EXAMPLES / "droplets.toml"
ANIM = EXAMPLES / "fig2-centroid-split.toml"  # keys that move apart
SCENES = ["droplets.toml", "ellipsoid-and-capsule.toml", "centroid-texture.toml", "world-texture.toml"]


def points_around(scene, n, seed=0):
    """Random points over the keys' boxes (some inside, some outside, some out of reach)."""
    rng = np.random.default_rng(seed)
    pos = np.array([k["position"] for k in scene.keys])
    r = max(k["radius"] for k in scene.keys) * 1.5
    return rng.uniform(pos.min(axis=0) - r, pos.max(axis=0) + r, size=(n, 3))


@pytest.mark.parametrize("name", SCENES)
def test_eval_is_bitwise_softex_eval(softex, name):
    scene = sx.load(EXAMPLES / name)
    pts = points_around(scene, 2000)
    pts[0] = [1e3, 1e3, 1e3]  # out of every key's reach: fhc undefined (in key texture space)
    field, grad, fhc = scene.eval(pts)
    cli_field, cli_grad, cli_fhc = softex.eval(EXAMPLES / name, pts)
    # Bitwise: the CLI prints shortest round-trip floats, which parse back to the same bits.
    assert field.tobytes() == cli_field.tobytes()
    assert grad.tobytes() == cli_grad.tobytes()
    assert np.array_equal(np.isnan(fhc), np.isnan(cli_fhc))
    assert fhc.tobytes() == cli_fhc.tobytes()
    # Per-key texture spaces leave <f,h,c> undefined out of reach; "centroid" and "world"
    # define it everywhere.
    undefined_far = "texture_space" not in scene.to_dict()
    assert np.isnan(fhc[0]).all() == undefined_far
    assert not np.isnan(fhc[1:]).all()


def test_eval_at_a_time_is_softex_eval_at_that_time(softex, tmp_path):
    scene = sx.load(ANIM)
    pts = points_around(scene, 500, seed=3)
    lines = "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in pts.tolist())
    r = softex.run("eval", ANIM, "--time", "0.75", input=lines)
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    field, grad, fhc = scene.eval(pts, time=0.75)
    assert field.tolist() == [row["field"] for row in rows]
    assert grad.tolist() == [row["gradient"] for row in rows]
    assert not np.array_equal(field, scene.eval(pts)[0]), "the time changes the field"


FORMATS = [("ply", []), ("ascii.ply", ["--ascii"]), ("obj", []), ("glb", [])]


@pytest.mark.parametrize("name", ["droplets.toml", "ellipsoid-and-capsule.toml"])
@pytest.mark.parametrize("colors", [False, True])
def test_mesh_save_writes_the_bytes_of_softex_mesh(softex, tmp_path, name, colors):
    scene = sx.load(EXAMPLES / name)
    mesh = scene.mesh(cell=0.08, colors=colors)
    for ext, flags in FORMATS:
        ours, theirs = tmp_path / f"py.{ext}", tmp_path / f"cli.{ext}"
        mesh.save(ours, ascii=bool(flags))
        softex.mesh(EXAMPLES / name, theirs, "--cell", "0.08", *flags, *(["--colors"] if colors else []))
        assert ours.read_bytes() == theirs.read_bytes(), ext
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"{who}.{ext}" for who in ("py", "cli") for ext, _ in FORMATS
    ), "no temporary files left"


def test_mesh_defaults_are_softex_mesh_defaults(softex, tmp_path):
    scene = sx.load(DROPLETS)
    scene.mesh().save(tmp_path / "py.glb")
    softex.mesh(DROPLETS, tmp_path / "cli.glb")
    assert (tmp_path / "py.glb").read_bytes() == (tmp_path / "cli.glb").read_bytes()


def png_pixels(path):
    with PILImage.open(path) as im:
        return np.asarray(im)


@pytest.mark.parametrize(
    "name, kwargs, flags",
    [
        ("droplets.toml", {}, []),
        ("droplets.toml", {"size": (96, 64), "samples": 4}, ["--size", "96x64", "--samples", "4"]),
        ("centroid-texture.toml", {"size": (80, 60)}, ["--size", "80x60"]),
        (
            "fig4-offset.toml",
            {"size": (80, 60), "texture_filter": "none"},
            ["--size", "80x60", "--texture-filter", "none"],
        ),
        (
            "droplets.toml",
            {"size": (64, 48), "renderer": "raytrace", "samples": 9, "shadows": True},
            ["--size", "64x48", "--renderer", "raytrace", "--samples", "9", "--shadows"],
        ),
    ],
)
def test_render_pixels_are_the_png_of_softex_render(softex, tmp_path, name, kwargs, flags):
    img = sx.load(EXAMPLES / name).render(**kwargs)
    rgba, rgb = tmp_path / "rgba.png", tmp_path / "rgb.png"
    softex.run("render", EXAMPLES / name, "-o", rgba, "--alpha", *flags)
    softex.run("render", EXAMPLES / name, "-o", rgb, *flags)
    pixels = np.asarray(img)
    assert pixels.dtype == np.uint8 and pixels.flags.c_contiguous
    assert np.array_equal(pixels, png_pixels(rgba))
    assert np.array_equal(pixels[..., :3], png_pixels(rgb))
    # img.save writes the same file, byte for byte.
    img.save(tmp_path / "py.png")
    img.save(tmp_path / "py-alpha.png", alpha=True)
    assert (tmp_path / "py.png").read_bytes() == rgb.read_bytes()
    assert (tmp_path / "py-alpha.png").read_bytes() == rgba.read_bytes()
    assert img._repr_png_() == rgb.read_bytes()


def test_aov_exr_and_png16_are_those_of_softex_render(softex, tmp_path):
    img = sx.load(DROPLETS).render(size=(64, 48), aov=True)
    softex.run("render", DROPLETS, "-o", tmp_path / "cli.png", "--size", "64x48", "--aov", "--png16")
    img.save(tmp_path / "py.exr")
    img.save(tmp_path / "py.png", png16=True)
    assert (tmp_path / "py.exr").read_bytes() == (tmp_path / "cli.exr").read_bytes()
    assert (tmp_path / "py.png").read_bytes() == (tmp_path / "cli.png").read_bytes()


def test_animate_into_a_directory_writes_the_frames_of_softex_animate(softex, tmp_path):
    scene = sx.load(ANIM)
    ours, theirs = tmp_path / "py", tmp_path / "cli"
    summary = scene.animate(ours, frames=(0, 5), fps=12, size=(48, 32), samples=4, progress=False)
    softex.run("animate", ANIM, "-o", theirs, "--frames", "0..5",
               "--fps", "12", "--size", "48x32", "--samples", "4")
    names = sorted(p.name for p in theirs.iterdir())
    assert names == [f"frame_{k:05d}.png" for k in range(6)]
    assert sorted(p.name for p in ours.iterdir()) == names
    for n in names:
        assert (ours / n).read_bytes() == (theirs / n).read_bytes(), n
    assert summary["kind"] == "frames" and summary["frames"]["rendered"] == 6
    assert (summary["width"], summary["height"], summary["fps"]) == (48, 32, 12)


def test_animate_gif_is_the_gif_of_softex_animate(softex, tmp_path):
    scene = sx.default_animation()
    scene.animate(tmp_path / "py.gif", frames=(0, 3), size=(40, 30), samples=1, progress=False)
    softex.run("animate", "-o", tmp_path / "cli.gif", "--frames", "0..3", "--size", "40x30", "--samples", "1")
    assert (tmp_path / "py.gif").read_bytes() == (tmp_path / "cli.gif").read_bytes()


def test_a_frame_of_an_animation_is_the_scene_at_its_time(softex, tmp_path):
    scene = sx.load(ANIM)
    k, fps = 7, scene.fps
    frame = scene.at(k / fps).render(size=(48, 32), samples=4)
    scene.animate(tmp_path / "f", frames=k, size=(48, 32), samples=4, progress=False)
    assert np.array_equal(np.asarray(frame)[..., :3], png_pixels(tmp_path / "f" / f"frame_{k:05d}.png"))

