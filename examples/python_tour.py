#!/usr/bin/env python3
"""The pictures of docs/python.md, made with the `softex` package itself: the tour's steps
(load, eval, mesh, trimesh, render in a notebook, animate) as one script.

    .venv-test/bin/python examples/python_tour.py [OUT_DIR]     # default: docs/images/python

Needs the package (`pip install ./crates/softex-py`), Pillow and trimesh, and, for the notebook
step, nbclient and ipykernel (all in .venv-test, which scripts/setup-test-tools.sh makes).
"""

from __future__ import annotations

import base64
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

import softex

EXAMPLES = Path(__file__).resolve().parent
OUT = Path(sys.argv[1]) if len(sys.argv) > 1 else EXAMPLES.parent / "docs" / "images" / "python"
BACKGROUND = np.array([29, 35, 48])  # the renders' default background, #1d2330


def save(pixels: np.ndarray, name: str) -> None:
    Image.fromarray(np.ascontiguousarray(pixels, dtype=np.uint8)).save(OUT / name, optimize=True)
    print(f"wrote {OUT / name}")


def slice_picture(scene: softex.Scene) -> None:
    """eval: the field on the plane x = 0 (dark outside, the texture coordinate h as bands
    inside, the surface F = magic as a white line)."""
    y, z = np.meshgrid(np.linspace(2.6, -2.6, 260), np.linspace(-2.0, 2.0, 200), indexing="ij")
    points = np.stack([np.zeros_like(y), y, z], axis=-1)  # (260, 200, 3): rows go down in y
    field, grad, fhc = scene.eval(points)
    inside = field > scene.magic
    t = np.clip(field / field.max(), 0, 1)[..., None]
    outside = BACKGROUND + t * (np.array([90, 120, 170]) - BACKGROUND)
    bands = (np.floor(np.nan_to_num(fhc[..., 1]) * 2.5) % 2)[..., None]
    warm = np.array([217, 199, 171]) * (1 - bands) + np.array([200, 80, 50]) * bands
    rgb = np.where(inside[..., None], warm, outside)
    # The surface: where F crosses magic between neighbours (a 1-pixel line).
    edge = np.zeros_like(inside)
    edge[1:, :] |= inside[1:, :] != inside[:-1, :]
    edge[:, 1:] |= inside[:, 1:] != inside[:, :-1]
    rgb[edge] = 255
    save(rgb, "eval-slice.png")


def mesh_picture(mesh: softex.Mesh) -> None:
    """mesh: the triangles seen along -z (orthographic), flat-shaded, coloured by <f,h,c>'s h
    (blue low, sand high), their edges drawn: the mesh's own arrays and nothing else."""
    v, f, n, fhc = mesh.vertices, mesh.faces, mesh.normals, mesh.fhc
    width, height, scale = 240, 300, 300 / 5.0
    xy = np.stack([v[:, 0] * scale + width / 2, -v[:, 1] * scale + height / 2], axis=1)
    light = np.array([-0.4, 0.5, 0.77])
    tri_n = n[f].mean(axis=1)
    shade = np.clip(tri_n @ light, 0, 1) * 0.75 + 0.25
    h = fhc[f, 1].mean(axis=1)
    t = ((h - h.min()) / (h.max() - h.min()))[:, None]
    base = np.array([58, 110, 165]) * (1 - t) + np.array([217, 199, 171]) * t
    colour = (base * shade[:, None]).astype(int)
    order = np.argsort(v[f, 2].mean(axis=1))  # back to front
    im = Image.new("RGB", (width, height), tuple(int(c) for c in BACKGROUND))
    draw = ImageDraw.Draw(im)
    for i in order:
        if tri_n[i, 2] <= 0:  # facing away
            continue
        edge = tuple(int(c) for c in colour[i] * 0.6)
        draw.polygon([tuple(p) for p in xy[f[i]]], fill=tuple(colour[i]), outline=edge)
    im.save(OUT / "mesh.png", optimize=True)
    print(f"wrote {OUT / 'mesh.png'}")


def aov_picture(img: softex.Image) -> None:
    """render(aov=True): the beauty next to its <f,h,c> plane (f, h, c as red, green, blue)."""
    fhc = img.aov["fhc"]
    cov = img.aov["coverage"][..., None]
    lo, hi = np.nanmin(fhc, axis=(0, 1)), np.nanmax(fhc, axis=(0, 1))
    rgb = np.nan_to_num((fhc - lo) / (hi - lo)) * 255 * cov + BACKGROUND * (1 - cov)
    save(np.concatenate([np.asarray(img)[..., :3], rgb], axis=1), "render-aov.png")


def notebook_picture() -> None:
    """The notebook, run as the tests run it: the first image it shows (a render)."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(EXAMPLES / "notebook.ipynb", as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(EXAMPLES)}}).execute()
    shown = [o["data"]["image/png"] for c in nb.cells if c.cell_type == "code" for o in c.outputs
             if "image/png" in o.get("data", {})]
    (OUT / "notebook-render.png").write_bytes(base64.b64decode(shown[0]))
    print(f"wrote {OUT / 'notebook-render.png'} (the first of {len(shown)} images the notebook shows)")


def animation_picture(anim: softex.Scene) -> None:
    """animate: six frames of the animation side by side, each `anim.at(k / fps)`, and the GIF
    that `animate` writes checked against them."""
    k = np.linspace(0, anim.frame_count - 1, 6).round().astype(int)
    frames = [np.asarray(anim.at(i / anim.fps).render(size=(120, 160), samples=4))[..., :3] for i in k]
    save(np.concatenate(frames, axis=1), "animate-frames.png")
    with tempfile.TemporaryDirectory() as tmp:
        summary = anim.animate(Path(tmp) / "frames", size=(120, 160), samples=4, progress=False)
        for i, frame in zip(k, frames):
            with Image.open(Path(tmp) / "frames" / f"frame_{i:05d}.png") as im:
                assert np.array_equal(np.asarray(im), frame), i
    print(f"  (animate wrote {summary['frames']['rendered']} frames; those shown are identical)")


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    scene = softex.load(EXAMPLES / "droplets.toml")
    slice_picture(scene)
    mesh = scene.mesh(cell=0.2)
    tm = mesh.to_trimesh()
    assert tm.is_watertight and np.array_equal(tm.vertex_attributes["fhc"], mesh.fhc)
    mesh_picture(mesh)
    aov_picture(softex.default_scene().render(size=(240, 180), aov=True))
    notebook_picture()
    animation_picture(softex.default_animation())
    return 0


if __name__ == "__main__":
    sys.exit(main())
