"""softex studio in Chromium: every example opens and shows its object; errors are shown at their
line and keep the last good mesh; moving a key (text or mouse) and the time slider remesh; the
WASM mesh is the native one; the Render button's image is `softex render`'s.

Run: bash scripts/setup-web-tools.sh && bash scripts/build-web.sh && .venv-web/bin/pytest -q tests/web
"""

import base64
import io
import json
import os
import re
import shutil
import struct

import numpy as np
import pytest
from PIL import Image
from skimage.metrics import structural_similarity

from conftest import REPO, examples, scene_line

EXAMPLES = [e["name"] for e in examples()]
DEFAULT = (REPO / "crates" / "softex" / "src" / "spec" / "default.toml").read_text()


def canvas_pixels(studio, selector="#view canvas"):
    """The element's pixels as Chromium composited them (H×W×3 uint8)."""
    png = studio.page.locator(selector).screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def object_fraction(pixels, background):
    """Share of pixels clearly unlike the background colour (sum of |difference| > 24)."""
    diff = np.abs(pixels.astype(int) - np.asarray(background, dtype=int)).sum(axis=2)
    return float((diff > 24).mean())


# ---------------------------------------------------------------------------------------------
# Opening


@pytest.mark.parametrize("name", ["", *EXAMPLES], ids=["default", *EXAMPLES])
def test_every_example_opens_and_shows_its_object(studio, name):
    studio.open(name)
    stats = studio.stats()
    assert stats["triangles"] > 0 and stats["vertices"] > 0, stats
    assert studio.errors() == []
    info = studio.js("window.softexStudio.getSceneInfo()")
    share = object_fraction(canvas_pixels(studio), info["background"])
    assert share > 0.01, f"{name or 'default'}: only {share:.2%} of the view differs from the background"
    if name:
        file = next(e["file"] for e in examples() if e["name"] == name)
        assert studio.text() == (REPO / "examples" / file).read_text()
    else:
        assert studio.text() == DEFAULT


# ---------------------------------------------------------------------------------------------
# Errors


def test_a_bad_edit_shows_its_error_at_its_line_and_keeps_the_last_good_mesh(studio):
    studio.open()
    good = studio.stats()
    line = scene_line(DEFAULT, r"^radius = 1\.5") + 0
    bad = DEFAULT.replace("radius = 1.5", "radius = -1.5", 1)
    studio.set_text(bad)
    errors = studio.errors()
    assert len(errors) == 1, errors
    column = bad.splitlines()[line - 1].index("-1.5") + 1
    assert errors[0].startswith(f"{line}:{column} "), errors
    assert "radius" in errors[0]
    # The error is also shown under its line in the editor.
    widget = studio.page.locator(".cm-softex-error")
    assert widget.count() == 1 and "^" in widget.inner_text()
    # The last good surface stays.
    kept = studio.stats()
    assert (kept["vertices"], kept["triangles"]) == (good["vertices"], good["triangles"])
    assert kept["errors"] and kept["errors"][0]["line"] == line
    # A syntax error, elsewhere, is located too.
    studio.set_text(DEFAULT.replace("magic = 0.5", "magic = = 0.5", 1))
    assert studio.errors()[0].startswith(f"{scene_line(DEFAULT, '^magic')}:"), studio.errors()
    # Fixing it clears the error.
    studio.set_text(DEFAULT)
    assert studio.errors() == []
    assert studio.page.locator("#errors").is_hidden()
    assert studio.page.locator(".cm-softex-error").count() == 0
    assert studio.stats()["errors"] == []


# ---------------------------------------------------------------------------------------------
# Moving keys, time


def test_moving_a_key_in_the_text_changes_the_mesh(studio):
    studio.open()
    before = studio.stats()
    assert before["components"] == 1
    studio.set_text(DEFAULT.replace("position = [0.0, 0.85, 0.0]", "position = [0.0, 1.6, 0.0]", 1))
    after = studio.stats()
    assert after["components"] == 2, after  # the droplets parted
    assert after["vertices"] != before["vertices"]


def test_dragging_a_handle_with_the_mouse_moves_the_key_and_changes_the_mesh(studio):
    studio.open()
    before = studio.stats()
    handles = studio.js("window.softexStudio.getHandles()")
    upper = next(h for h in handles if h["name"] == "upper")
    assert upper["draggable"]
    mouse = studio.page.mouse
    # Click the handle to attach the gizmo, then drag its centre (free move in the view plane).
    mouse.click(upper["x"], upper["y"])
    mouse.move(upper["x"], upper["y"])
    mouse.down()
    for i in range(1, 11):
        mouse.move(upper["x"] + 3 * i, upper["y"] - 6 * i)
    mouse.up()
    studio.wait_ready()
    text = studio.text()
    m = re.search(r'name = "upper"\nposition = \[([^\]]*)\]', text)
    assert m, text
    x, y, z = (float(v) for v in m.group(1).split(","))
    assert y > 0.85 + 0.05 and x > 0.0, (x, y, z)  # moved up and right, as the mouse did
    assert text.replace(m.group(0), 'name = "upper"\nposition = [0.0, 0.85, 0.0]') == DEFAULT
    after = studio.stats()
    assert not after["preview"], "the exact mesh follows the preview when the drag ends"
    assert (after["vertices"], after["triangles"]) != (before["vertices"], before["triangles"])
    # The handle is where the key now is.
    moved = next(h for h in studio.js("window.softexStudio.getHandles()") if h["name"] == "upper")
    assert moved["y"] < upper["y"] - 20


def test_set_time_on_an_animated_example_changes_the_mesh(studio):
    studio.open("fig3-merging-slices")
    info = studio.js("window.softexStudio.getSceneInfo()")
    assert info["animated"] and info["duration"] > 0
    assert studio.page.locator("#timeline").is_visible()
    start = studio.stats()
    studio.js("t => window.softexStudio.setTime(t)", info["duration"])
    studio.wait_ready()
    end = studio.stats()
    assert (end["vertices"], end["components"]) != (start["vertices"], start["components"]), (start, end)
    assert studio.js("window.softexStudio.getSceneInfo().time") == info["duration"]


# ---------------------------------------------------------------------------------------------
# Same results as the native build


def read_glb(path):
    """A GLB's first mesh primitive: {attribute name: array, "indices": array}."""
    data = path.read_bytes()
    magic, _version, _length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF"
    json_len, _ = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20 : 20 + json_len])
    bin_start = 20 + json_len + 8
    dtypes = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}
    ncomp = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}

    def accessor(i):
        a = doc["accessors"][i]
        view = doc["bufferViews"][a["bufferView"]]
        dtype = np.dtype(dtypes[a["componentType"]])
        n = ncomp[a["type"]]
        start = bin_start + view.get("byteOffset", 0) + a.get("byteOffset", 0)
        stride = view.get("byteStride", dtype.itemsize * n)
        raw = np.frombuffer(data, dtype=np.uint8, count=stride * (a["count"] - 1) + dtype.itemsize * n, offset=start)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(a["count"], dtype.itemsize * n), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(a["count"], n)

    prim = doc["meshes"][0]["primitives"][0]
    out = {name: accessor(i) for name, i in prim["attributes"].items()}
    out["indices"] = accessor(prim["indices"]).reshape(-1, 3)
    return out


def ulps(a, b):
    """Distance in float32 units in the last place, element-wise (finite values)."""
    ia = a.astype(np.float32).view(np.int32).astype(np.int64)
    ib = b.astype(np.float32).view(np.int32).astype(np.int64)
    ia = np.where(ia < 0, np.int64(-(2**31)) - ia, ia)
    ib = np.where(ib < 0, np.int64(-(2**31)) - ib, ib)
    return np.abs(ia - ib)


# The default scene (at `softex mesh`'s own cell, and finer), textures, fhc expressions with
# transcendental functions (sin) and Blinn's exp kernel, a morph at a time between its keys, a
# rigid group turning, several tracks.
NATIVE_CASES = [
    ("", 0.0, 1),
    ("", 0.0, 2),
    ("fig5-textures", 0.0, 2),
    ("kernels", 0.0, 2),
    ("fig8-sphere-to-torus", 1.3, 2),
    ("fig9-rotating-ellipsoid", 0.7, 2),
    ("concrete-pour", 1.0, 1),
]


@pytest.mark.parametrize(
    "name,time,detail", NATIVE_CASES, ids=[f"{n or 'default'}-x{d}" for n, _, d in NATIVE_CASES]
)
def test_the_wasm_mesh_is_the_native_mesh(studio, softex, tmp_path, name, time, detail):
    studio.open(name)
    if studio.page.input_value("#detail") != str(detail):
        studio.page.select_option("#detail", str(detail))
        studio.wait_ready()
    if time:
        studio.js("t => window.softexStudio.setTime(t)", time)
        studio.wait_ready()
    stats = studio.stats()
    wasm = read_glb(studio.download("dl-glb", tmp_path / "wasm.glb"))
    scene = tmp_path / ("scene.json" if name == "kernels" else "scene.toml")
    scene.write_text(studio.text())
    # Detail 1 is `softex mesh`'s default cell; otherwise the page's cell, exactly.
    cell = [] if detail == 1 else ["--cell", repr(stats["cell"])]
    softex("mesh", scene, "-o", tmp_path / "native.glb", "--colors", "--time", repr(time), *cell)
    native = read_glb(tmp_path / "native.glb")
    assert len(wasm["POSITION"]) == len(native["POSITION"]) == stats["vertices"]
    assert len(wasm["indices"]) == len(native["indices"]) == stats["triangles"]
    np.testing.assert_array_equal(wasm["indices"], native["indices"])
    # Bitwise: the field, vertex placement and normals are IEEE-754 arithmetic that wasm and
    # x86-64 compute alike (no fused multiply-add on either side), and the transcendental
    # functions they use (exp, sin, powf in the colours) are Rust's libm on wasm and glibc's
    # natively, which agree on these scenes (each difference would show here).
    for attr in ("POSITION", "NORMAL", "_FHC", "TEXCOORD_0", "COLOR_0"):
        if attr in native:
            w, n = wasm[attr], native[attr]
            diff = int(ulps(w, n).max()) if w.dtype == np.float32 else int(np.abs(w.astype(int) - n.astype(int)).max())
            print(f"{name or 'default'} t={time} x{detail}: {attr} max difference {diff} {'ulp' if w.dtype == np.float32 else 'levels'}")
            np.testing.assert_array_equal(w, n, err_msg=f"{attr} differs")
    assert set(wasm) == set(native)


def test_the_render_button_gives_softex_renders_image(studio, softex, tmp_path):
    studio.open()
    size = studio.js("window.softexStudio.renderFinal()")
    w, h = size["width"], size["height"]
    assert w >= 200 and h >= 200, size
    wasm_png = studio.download("dl-png", tmp_path / "wasm.png")
    softex("render", "-o", tmp_path / "native.png", "--size", f"{w}x{h}")
    compare_images(studio, wasm_png, tmp_path / "native.png", "default view")


def test_the_render_button_with_the_ray_tracer_gives_softex_renders_image(studio, softex, tmp_path):
    studio.open("fig5-textures")
    studio.page.select_option("#renderer", "raytrace")
    studio.page.click("#render")
    studio.page.wait_for_function("document.getElementById('final-status').textContent.startsWith('raytrace')")
    w, h = studio.js("[document.getElementById('final').width, document.getElementById('final').height]")
    wasm_png = studio.download("dl-png", tmp_path / "wasm.png")
    scene = tmp_path / "scene.toml"
    scene.write_text(studio.text())
    softex("render", scene, "-o", tmp_path / "native.png", "--size", f"{w}x{h}", "--renderer", "raytrace")
    compare_images(studio, wasm_png, tmp_path / "native.png", "ray tracer")


def test_the_render_button_renders_the_current_view(studio, softex, tmp_path):
    studio.open("fig7-bumps-and-colour")
    box = studio.page.locator("#view canvas").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] * 0.85
    # Orbit: drag on the background, away from the handles.
    mouse = studio.page.mouse
    mouse.move(cx, cy)
    mouse.down()
    for i in range(1, 9):
        mouse.move(cx + 12 * i, cy - 4 * i)
    mouse.up()
    camera = studio.js("window.softexStudio.getViewCamera()")
    scene_camera = studio.js("window.softexStudio.getSceneInfo().camera")
    assert camera != scene_camera, "the orbit moved the view"
    size = studio.js("window.softexStudio.renderFinal()")
    wasm_png = studio.download("dl-png", tmp_path / "wasm.png")
    # The same scene with the view's camera, rendered natively.
    text = re.sub(r"(?ms)^\[camera\].*?(?=^\[)", "", studio.text())
    cam = "\n".join(
        ["[camera]"]
        + [f"{k} = [{', '.join(repr(float(x)) for x in camera[k])}]" for k in ("position", "look_at", "up")]
        + [f"fov = {camera['fov']!r}", ""]
    )
    (tmp_path / "view.toml").write_text(text + "\n" + cam)
    softex("render", tmp_path / "view.toml", "-o", tmp_path / "native.png", "--size", f"{size['width']}x{size['height']}")
    compare_images(studio, wasm_png, tmp_path / "native.png", "orbited view")


def compare_images(studio, wasm_png, native_png, what):
    a = np.asarray(Image.open(wasm_png).convert("RGB"))
    b = np.asarray(Image.open(native_png).convert("RGB"))
    assert a.shape == b.shape
    ssim = structural_similarity(a, b, channel_axis=2, data_range=255)
    same = float((a == b).all(axis=2).mean())
    print(f"{what}: SSIM {ssim:.6f}, {same:.2%} of pixels bitwise equal, max |difference| {int(np.abs(a.astype(int) - b.astype(int)).max())}")
    assert ssim >= 0.99, f"{what}: SSIM {ssim:.4f} < 0.99"
    # What the page shows is that image (the canvas's own pixels, losslessly).
    url = studio.js("document.getElementById('final').toDataURL('image/png')")
    shown = np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB"))
    np.testing.assert_array_equal(shown, a)


# ---------------------------------------------------------------------------------------------
# The documentation's screenshot


def test_screenshot_for_the_docs(studio, tmp_path):
    """docs/images/studio.png: Figure 3's merging droplets in the studio, with softex's render beside the
    live view. Written to the docs when SOFTEX_DOC_SCREENSHOTS=1 (scripts/doc-images.sh)."""
    studio.open("fig3-merging-slices")
    studio.js("t => window.softexStudio.setTime(t)", 1.7)
    studio.wait_ready()
    studio.js("window.softexStudio.renderFinal()")
    # A caret in the editor, as when editing.
    studio.page.locator(".cm-line").nth(5).click(position={"x": 100, "y": 5})
    shot = tmp_path / "studio.png"
    studio.page.screenshot(path=str(shot))
    pixels = np.asarray(Image.open(shot).convert("RGB"))
    assert pixels.shape[:2] == (800, 1280) and pixels.std() > 10
    if os.environ.get("SOFTEX_DOC_SCREENSHOTS") == "1":
        out = REPO / "docs" / "images" / "studio.png"
        Image.open(shot).convert("RGB").save(out, optimize=True)
        print(f"wrote {out}")
    else:
        shutil.copy(shot, tmp_path / "kept.png")
