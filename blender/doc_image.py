"""The pictures of docs/blender.md: a scene rendered by Blender's Cycles through softex for
Blender, beside softex's own render of the same view.

    .venv-blender/bin/python blender/doc_image.py [OUT_DIR]      (default docs/images/)

(after scripts/setup-blender-tools.sh) writes blender-fig3.png (Figure 3 at frame 46, t =
1.875 s, as the droplets merge: stripes) and blender-ellipsoids.png (examples/ellipsoids.toml:
wood rings warped by turbulence, the exact noise). The extension is installed into a scratch
Blender user folder, as the tests do.
"""

import os
import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
user = tempfile.mkdtemp(prefix="softex-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = user

import bpy  # noqa: E402
import numpy as np  # noqa: E402

W, H = 480, 360
PICTURES = [("blender-fig3.png", "fig3-merging-slices.toml", 46, 0.03), ("blender-ellipsoids.png", "ellipsoids.toml", 1, 0.02)]


def picture(out: Path, scene_name: str, frame: int, cell: float) -> None:
    import softex

    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.materials, bpy.data.images):
        for item in list(coll):
            coll.remove(item)
    sc = bpy.context.scene
    sc.frame_set(frame)
    scene_path = REPO / "examples" / scene_name
    assert bpy.ops.import_scene.softex(filepath=str(scene_path), cell=cell) == {"FINISHED"}
    sc.frame_set(frame)
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = 64
    sc.cycles.use_denoising = False
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = W, H, 100
    sc.view_settings.view_transform = "Standard"
    sc.render.image_settings.file_format = "PNG"
    sc.render.image_settings.color_mode = "RGB"
    tmp = Path(user) / "blender.png"
    sc.render.filepath = str(tmp)
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(tmp))
    px = np.empty(W * H * 4, np.float32)
    img.pixels.foreach_get(px)
    blender = (np.flipud(px.reshape(H, W, 4))[..., :3] * 255 + 0.5).astype(np.uint8)
    scene = softex.load(scene_path)
    t = (frame - 1) / scene.fps if scene.animated else 0.0
    ours = np.asarray(scene.render(size=(W, H), time=t))[..., :3]
    gap = np.full((H, 8, 3), 255, np.uint8)
    both = np.concatenate([blender, gap, ours], axis=1)
    # Written through Blender's image API (no Pillow in the venv).
    h, w = both.shape[:2]
    im = bpy.data.images.new("doc", w, h, alpha=False)
    rgba = np.ones((h, w, 4), np.float32)
    rgba[..., :3] = np.flipud(both) / 255.0
    im.pixels.foreach_set(rgba.ravel())
    im.filepath_raw = str(out)
    im.file_format = "PNG"
    im.save()
    print(f"wrote {out} ({w}x{h}: Blender Cycles, {sc.cycles.samples} samples | softex)")


def main(out_dir: Path) -> None:
    (zip_path,) = sorted((REPO / "blender" / "dist").glob("softex_blender-*.zip"))[-1:]
    bpy.ops.extensions.package_install_files(filepath=str(zip_path), repo="user_default", enable_on_install=True)
    for name, scene_name, frame, cell in PICTURES:
        picture(out_dir / name, scene_name, frame, cell)


if __name__ == "__main__":
    try:
        main(Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "docs" / "images")
    finally:
        shutil.rmtree(user, ignore_errors=True)
