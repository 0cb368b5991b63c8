"""`softex render --aov`'s OpenEXR in Blender 5.0's compositor (headless bpy): the file's layout
is what the Image node reads whole, and its beauty is premultiplied (docs/compositing.md). And
the GLB's UV convention as Blender's glTF importer sees it (docs/exports.md).

Each check builds a compositor node tree on an Image node holding the EXR, renders the scene
(an empty scene: Blender only runs the compositor) and reads Blender's output EXR back with the
`OpenEXR` package, the same independent reader that reads softex's file (tests/python/test_exr.py).
"""

import json
import os
import subprocess
from pathlib import Path

import bpy
import numpy as np
import OpenEXR
import pytest

REPO = Path(__file__).resolve().parents[2]
FIG3 = REPO / "examples" / "fig3-merging-slices.toml"
SIZE = (96, 72)
# The plate: sRGB #808080 as a linear value.
GREY = ((128 / 255 + 0.055) / 1.055) ** 2.4


@pytest.fixture(scope="module")
def softex_bin():
    """$SOFTEX_BIN, else the debug build of the workspace (built if out of date)."""
    env = os.environ.get("SOFTEX_BIN")
    if env:
        assert Path(env).is_file(), f"SOFTEX_BIN={env} is not a file"
        return Path(env)
    subprocess.run(
        ["cargo", "build", "--locked", "--quiet", "--profile", "test", "-p", "softex-cli", "--bin", "softex"],
        cwd=REPO,
        check=True,
    )
    return REPO / "target" / "debug" / "softex"


def render_aov(softex_bin, out, background=None):
    """Figure 3 at SIZE with --aov (the scene's background, or `background`); the EXR's path."""
    scene = FIG3
    if background is not None:
        scene = out.with_suffix(".toml")
        scene.write_text(f'background = "{background}"\n' + FIG3.read_text())
    png = out.with_suffix(".png")
    subprocess.run(
        [str(softex_bin), "render", str(scene), "-o", str(png), "--size", f"{SIZE[0]}x{SIZE[1]}", "--aov"],
        check=True,
        capture_output=True,
    )
    return png.with_suffix(".exr")


def channels(path):
    """Every channel of a single-part EXR as a float32 array (rows top to bottom)."""
    with OpenEXR.File(str(path), separate_channels=True) as f:
        assert len(f.parts) == 1
        return {name: np.array(c.pixels, dtype=np.float32) for name, c in f.channels().items()}


@pytest.fixture(scope="module")
def exr(softex_bin, tmp_path_factory):
    return render_aov(softex_bin, tmp_path_factory.mktemp("aov") / "fig3.png")


def composite(tmp_path, exr_path, build):
    """Render the compositor tree `build(tree, image_node)` wires to the group output's Image,
    and return the result's R, G, B, A (float32, rows top to bottom)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 1
    scene.cycles.device = "CPU"
    scene.view_settings.view_transform = "Standard"
    settings = scene.render.image_settings
    settings.file_format = "OPEN_EXR"
    settings.color_depth = "32"
    settings.color_mode = "RGBA"
    tree = bpy.data.node_groups.new("softex-aov", "CompositorNodeTree")
    tree.interface.new_socket(name="Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    scene.compositing_node_group = tree
    image = tree.nodes.new("CompositorNodeImage")
    image.image = bpy.data.images.load(str(exr_path))
    out = tree.nodes.new("NodeGroupOutput")
    tree.links.new(build(tree, image), out.inputs["Image"])
    scene.render.filepath = str(tmp_path / "composite.exr")
    bpy.ops.render.render(write_still=True)
    c = channels(tmp_path / "composite.exr")
    return c["R"], c["G"], c["B"], c["A"]


def test_the_image_node_has_a_socket_per_pass(exr):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    tree = bpy.data.node_groups.new("sockets", "CompositorNodeTree")
    node = tree.nodes.new("CompositorNodeImage")
    node.image = bpy.data.images.load(str(exr))
    sockets = {s.name: s.type for s in node.outputs if s.enabled}
    assert sockets == {"Combined": "RGBA", "Alpha": "VALUE", "Depth": "VALUE", "N": "VECTOR", "fhc": "VECTOR"}
    # Blender takes a float EXR's colour as premultiplied, as softex writes it.
    assert node.image.alpha_mode == "PREMUL"


@pytest.mark.parametrize("socket,channels_of", [("fhc", "fhc"), ("N", "N")])
def test_vector_sockets_are_the_channels_exactly(exr, tmp_path, socket, channels_of):
    r, g, b, _ = composite(tmp_path, exr, lambda tree, image: image.outputs[socket])
    want = channels(exr)
    for got, axis in zip((r, g, b), "XYZ"):
        np.testing.assert_array_equal(got, want[f"{channels_of}.{axis}"], err_msg=f"{socket} {axis}")
    # A real texture space, not zeros: each droplet's h runs across it.
    covered = want["A"] > 0
    assert covered.mean() > 0.05 and np.ptp(want["fhc.Y"][covered]) > 1


def test_depth_socket_is_z_and_finite(exr, tmp_path):
    r, _, _, _ = composite(tmp_path, exr, lambda tree, image: image.outputs["Depth"])
    z = channels(exr)["Z"]
    np.testing.assert_array_equal(r, z)
    assert np.isfinite(r).all() and (r[channels(exr)["A"] == 0] == np.float32(1e10)).all()


def test_combined_is_premultiplied(exr, tmp_path):
    r, g, b, a = composite(tmp_path, exr, lambda tree, image: image.outputs["Combined"])
    want = channels(exr)
    np.testing.assert_array_equal(a, want["A"])
    empty = a == 0
    assert empty.mean() > 0.3
    for c in (r, g, b):
        assert (c[empty] == 0).all(), "RGB = 0 where A = 0"
        # Premultiplied colour never exceeds the coverage times the brightest surface colour.
        assert (c <= a * c.max() + 1e-6).all()


def test_alpha_over_a_grey_plate_leaves_no_fringe(softex_bin, exr, tmp_path):
    """Alpha Over (premultiplied) of the EXR on a grey plate is, to float rounding, softex's own
    render of the scene on that grey: the edges blend into the plate with no halo of the
    render's dark background."""

    def over(tree, image):
        node = tree.nodes.new("CompositorNodeAlphaOver")
        node.inputs["Straight Alpha"].default_value = False
        node.inputs["Background"].default_value = (GREY, GREY, GREY, 1.0)
        tree.links.new(image.outputs["Combined"], node.inputs["Foreground"])
        return node.outputs[0]

    got = composite(tmp_path, exr, over)
    on_grey = channels(render_aov(softex_bin, tmp_path / "grey.png", background="#808080"))
    a = on_grey["A"]
    edge = (a > 0.05) & (a < 0.95)
    assert edge.sum() > 50, "the silhouette has partly covered pixels"
    dark = channels(exr)
    for k, name in enumerate("RGB"):
        # softex's straight pixel on the grey background: premultiplied + (1 − A)·grey.
        want = on_grey[name] + (1 - a) * GREY
        assert np.abs(got[k] - want).max() < 1e-5, name
        # The check sees a fringe: straight colour over the scene's dark background, treated as
        # premultiplied (as the EXR was written before), lifts or darkens every edge pixel.
        background = np.float32([0x1D, 0x23, 0x30][k] / 255)
        background = ((background + 0.055) / 1.055) ** 2.4
        straight = dark[name] + (1 - dark["A"]) * background
        fringe = straight + (1 - dark["A"]) * GREY
        assert np.abs(fringe - want)[edge].mean() > 2e-3, name
    np.testing.assert_array_equal(got[3], np.ones_like(a))


def test_the_retexturing_recipe(exr, tmp_path):
    """docs/compositing.md's recipe: a Checker Texture on the fhc pass, masked by Alpha and laid
    over a plate, is the checker of the EXR's own <f,h,c>, antialiased by the coverage."""
    scale, plate = 4.0, 0.2

    def recipe(tree, image):
        nodes, link = tree.nodes, tree.links.new
        checker = nodes.new("ShaderNodeTexChecker")
        checker.inputs["Scale"].default_value = scale
        link(image.outputs["fhc"], checker.inputs["Vector"])
        mask = nodes.new("CompositorNodeSetAlpha")
        assert mask.inputs["Type"].default_value == "Apply Mask"
        link(checker.outputs["Color"], mask.inputs["Image"])
        link(image.outputs["Alpha"], mask.inputs["Alpha"])
        over = nodes.new("CompositorNodeAlphaOver")
        over.inputs["Background"].default_value = (plate, plate, plate, 1.0)
        link(mask.outputs["Image"], over.inputs["Foreground"])
        return over.outputs[0]

    r, _, _, a = composite(tmp_path, exr, recipe)
    c = channels(exr)
    # Blender's checker: p = (fhc·scale + 1e-6)·0.999999, odd/even squares by floor(p).
    p = [(c[f"fhc.{k}"].astype(np.float64) * scale + 1e-6) * 0.999999 for k in "XYZ"]
    xi, yi, zi = (np.abs(np.floor(q)).astype(int) for q in p)
    white = ((xi % 2) == (yi % 2)) == (zi % 2).astype(bool)
    colour = np.where(white, 0.8, 0.2)  # the node's default colours (linear)
    want = colour * c["A"] + plate * (1 - c["A"])
    # Pixels whose coordinates lie within float rounding of a square's edge may go either way.
    # (The background's fhc is 0, on an edge, but its coverage 0 hides the checker.)
    covered = c["A"] == 1
    clear = np.all([np.abs(q - np.round(q)) > 1e-4 for q in p], axis=0)
    assert clear[covered].mean() > 0.9
    clear |= c["A"] == 0
    assert np.abs(r - want)[clear].max() < 1e-5
    assert len(np.unique(np.round(r[covered & clear], 4))) == 2, "both squares show on the surface"
    np.testing.assert_array_equal(a, np.ones_like(a))


def test_blender_imports_the_glb_with_uvs_f_h_and_the_exact_fhc(softex_bin, tmp_path):
    """TEXCOORD_0 = (f, 1 − h): Blender's glTF importer flips V, so its UV map is (f, h); `_FHC`
    arrives as a point vector attribute, bit for bit the file's."""
    glb = tmp_path / "d.glb"
    subprocess.run(
        [str(softex_bin), "mesh", str(REPO / "examples" / "droplets.toml"), "-o", str(glb), "--colors"],
        check=True,
        capture_output=True,
    )
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.import_scene.gltf(filepath=str(glb)) == {"FINISHED"}
    (ob,) = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    me = ob.data
    attr = me.attributes["_FHC"]
    assert (attr.domain, attr.data_type) == ("POINT", "FLOAT_VECTOR")
    fhc = np.zeros((len(me.vertices), 3), np.float32)
    attr.data.foreach_get("vector", fhc.ravel())
    uv = np.zeros((len(me.loops), 2), np.float32)
    me.uv_layers[0].data.foreach_get("uv", uv.ravel())
    corner = np.zeros(len(me.loops), np.int64)
    me.loops.foreach_get("vertex_index", corner)
    # Blender computes 1 − (1 − h) in float32: h to within two roundings.
    tol = 2.5e-7 * max(1.0, float(np.abs(fhc).max()))
    np.testing.assert_allclose(uv, fhc[corner, :2], rtol=0, atol=tol)
    assert np.ptp(fhc[:, 1]) > 1, "a real h range"
    assert len(me.color_attributes) == 1
    # The file's own `_FHC` (every view is tightly packed, 4-byte aligned): the same set of rows.
    data = glb.read_bytes()
    (json_len,) = np.frombuffer(data, "<u4", 1, 12)
    doc = json.loads(data[20 : 20 + json_len])
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["_FHC"]]
    view = doc["bufferViews"][acc["bufferView"]]
    start = 20 + json_len + 8 + view.get("byteOffset", 0)
    want = np.frombuffer(data, "<f4", 3 * acc["count"], start).reshape(-1, 3)
    np.testing.assert_array_equal(np.unique(fhc, axis=0), np.unique(want, axis=0))
