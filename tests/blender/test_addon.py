"""softex for Blender under headless bpy 5.0.1: install, import, fhc, animation, keys, bake,
the texture material (Cycles vertex-colour bakes against softex's own colours) and a Cycles
render of Figure 3 against softex's render of the same view."""

import json
from pathlib import Path

import bpy
import numpy as np
import pytest

from conftest import EXAMPLES, scene_files


def import_scene(path, **opts):
    r = bpy.ops.import_scene.softex(filepath=str(path), **opts)
    assert r == {"FINISHED"}, path
    obj = bpy.context.view_layer.objects.active
    assert obj is not None and "softex_scene" in obj
    return obj


def vertices(obj):
    a = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", a)
    return a.reshape(-1, 3)


def fhc_attribute(obj):
    attr = obj.data.attributes["fhc"]
    assert (attr.data_type, attr.domain) == ("FLOAT_VECTOR", "POINT")
    a = np.empty(len(obj.data.vertices) * 3, np.float32)
    attr.data.foreach_get("vector", a)
    return a.reshape(-1, 3)


def triangles(obj):
    a = np.empty(len(obj.data.loops), np.int32)
    obj.data.loops.foreach_get("vertex_index", a)
    return a.reshape(-1, 3)


def test_installed_as_an_extension(addon):
    import softex

    # softex comes from the wheel bundled in the extension, installed by Blender.
    assert Path(softex.__file__).is_relative_to(Path(bpy.utils.user_resource("EXTENSIONS")))
    assert addon.__name__ == "bl_ext.user_default.softex_blender"
    assert hasattr(bpy.types, "IMPORT_SCENE_OT_softex")
    # The File › Import menu entry.
    assert addon._menu in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()


@pytest.mark.parametrize("path", scene_files(), ids=lambda p: str(p.relative_to(EXAMPLES)))
def test_imports_every_example_with_exact_fhc(blank, path):
    import softex

    obj = import_scene(path)
    scene = softex.load(path)
    mesh = scene.mesh(time=0.0, colors=True)
    # The surface is softex's mesh, vertex for vertex, triangle for triangle.
    np.testing.assert_array_equal(vertices(obj), mesh.vertices)
    np.testing.assert_array_equal(triangles(obj), mesh.faces.astype(np.int32))
    fhc = fhc_attribute(obj)
    np.testing.assert_array_equal(fhc, mesh.fhc)
    # ... and an independent path: softex's field evaluated at Blender's vertices gives the same
    # <f,h,c> (to float32: the positions were rounded to it).
    field, _, want = scene.eval(vertices(obj).astype(np.float64), time=0.0)
    np.testing.assert_allclose(field, scene.magic, atol=1e-4)
    err = np.abs(fhc - want).max() / max(1.0, np.abs(want).max())
    print(f"{path.name}: max |fhc - eval(vertex)| = {err:.1e} (relative to the largest |fhc|)")
    assert err < 1e-4
    # Texture colours as a colour attribute, sRGB bytes as softex computes them.
    ca = obj.data.color_attributes["softex_color"]
    assert (ca.data_type, ca.domain) == ("BYTE_COLOR", "POINT")
    rgba = np.empty(len(obj.data.vertices) * 4, np.float32)
    ca.data.foreach_get("color_srgb", rgba)
    np.testing.assert_array_equal(np.round(rgba.reshape(-1, 4)[:, :3] * 255), mesh.colors)
    # softex's normals, as Blender's corner normals (Blender keeps custom normals as two 16-bit
    # numbers per corner in the corner's normal space: to within about 0.05°).
    corner = np.empty(len(obj.data.loops) * 3, np.float32)
    obj.data.corner_normals.foreach_get("vector", corner)
    cos = np.sum(corner.reshape(-1, 3) * mesh.normals[triangles(obj).ravel()], axis=1)
    assert np.degrees(np.arccos(np.clip(cos.min(), -1, 1))) < 0.25
    # A material reading fhc with an Attribute node, or (per-key textures) the vertex colours.
    mat = obj.data.materials[0]
    info = json.loads(mat["softex_texture"])
    attrs = [n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeAttribute"]
    assert [a.attribute_name for a in attrs] == ["fhc"]
    if info["mode"] == "nodes":
        assert attrs[0].outputs["Vector"].is_linked or not info["types"], info
    else:
        assert json.loads(obj["softex_scene"]).get("surface", {}).get("blend") == "colours", info
    # Key empties, one per key, where softex has the keys.
    empties = blank.key_empties(obj)
    assert len(empties) == len(scene.keys)
    for e in empties:
        np.testing.assert_allclose(e.location, scene.keys[e["softex_key"]]["position"], atol=1e-6)


def test_bad_scene_is_reported(blank, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[[key]]\nposition = [0, 0, 0]\nradius = -1\n")
    with pytest.raises(RuntimeError, match=r"bad.toml:3:10: error: in `key\[0\].radius`"):
        bpy.ops.import_scene.softex(filepath=str(bad))
    assert not [o for o in bpy.data.objects if "softex_scene" in o]


def test_animated_scene_follows_the_frame(blank):
    import softex

    path = EXAMPLES / "fig3-merging-slices.toml"
    obj = import_scene(path)
    scene = softex.load(path)
    sc = bpy.context.scene
    assert (sc.frame_start, sc.frame_end, sc.render.fps) == (1, scene.frame_count, 24)
    first = vertices(obj).copy()
    sc.frame_set(25)  # t = 1 s
    moved = vertices(obj)
    assert moved.shape != first.shape or not np.array_equal(moved, first)
    want = scene.mesh(time=1.0)
    np.testing.assert_array_equal(moved, want.vertices)
    np.testing.assert_array_equal(fhc_attribute(obj), want.fhc)
    upper = next(e for e in blank.key_empties(obj) if e.name == "key upper")
    np.testing.assert_allclose(upper.location, scene.at(1.0).keys[0]["position"], atol=1e-6)
    sc.frame_set(1)
    np.testing.assert_array_equal(vertices(obj), first)


def test_moving_a_key_empty_repolygonizes(blank):
    import softex

    obj = import_scene(EXAMPLES / "droplets.toml")
    before = vertices(obj).copy()
    upper = next(e for e in blank.key_empties(obj) if e.name == "key upper")
    upper.location.x += 0.5
    bpy.context.view_layer.update()  # the depsgraph handler notes the move ...
    assert obj.name in blank._pending
    np.testing.assert_array_equal(vertices(obj), before)  # ... and waits (debounced)
    blank.flush()  # what the timer does once the key rests
    d = json.loads(obj["softex_scene"])
    np.testing.assert_allclose(d["key"][0]["position"], [0.5, 0.8, 0.0], atol=1e-6)
    want = softex.Scene.from_dict(d).mesh(colors=True)
    np.testing.assert_array_equal(vertices(obj), want.vertices)
    np.testing.assert_array_equal(fhc_attribute(obj), want.fhc)
    assert not np.array_equal(vertices(obj)[:10], before[:10]) or len(before) != len(want.vertices)


def test_moving_an_animated_key_shifts_its_track(blank):
    import softex

    obj = import_scene(EXAMPLES / "fig3-merging-slices.toml")
    bpy.context.scene.frame_set(13)
    lower = next(e for e in blank.key_empties(obj) if e.name == "key lower")
    lower.location.y -= 0.25
    bpy.context.view_layer.update()
    blank.flush()
    d = json.loads(obj["softex_scene"])
    track = next(t for t in d["track"] if t["target"] == "key.lower.position")
    np.testing.assert_allclose([k[1][1] for k in track["keys"]], [-2.15, -1.0], atol=1e-6)
    t = 12 / 24
    np.testing.assert_array_equal(vertices(obj), softex.Scene.from_dict(d).mesh(time=t).vertices)
    bpy.context.scene.frame_set(49)  # the moved track goes on being followed, to its end
    np.testing.assert_allclose(lower.location, [0.0, -1.0, 0.0], atol=1e-6)


def test_bake_stores_one_mesh_per_frame(blank):
    import softex

    obj = import_scene(EXAMPLES / "fig3-merging-slices.toml")
    sc = bpy.context.scene
    sc.frame_end = 4
    coll = blank.bake(obj)
    assert len(coll.objects) == 4 and obj.hide_render
    scene = softex.load(EXAMPLES / "fig3-merging-slices.toml")
    for frame in (2, 4):
        sc.frame_set(frame)
        shown = [o for o in coll.objects if not o.hide_render]
        assert [o["softex_frame"] for o in shown] == [frame]
        want = scene.mesh(time=(frame - 1) / 24, colors=True)
        np.testing.assert_array_equal(vertices(shown[0]), want.vertices)
        np.testing.assert_array_equal(fhc_attribute(shown[0]), want.fhc)
    name = coll.name
    blank.unbake(obj)
    assert not obj.hide_render and name not in bpy.data.collections


# ---- the material: Blender's nodes against softex's colours at the vertices -------------------

EXACT = {
    "stripes": {"type": "stripes", "axis": "h", "period": 0.3, "colors": ["#d9482b", "#f2e3c6", "#3a6ea5"]},
    "stripes_width": {"type": "stripes", "direction": [1, 2, 0.5], "period": 0.25, "width": 0.1,
                      "colors": ["#d9482b", "#f2e3c6", "#3a6ea5", "#202020"]},
    "checks": {"type": "checks", "size": 0.4, "colors": ["#101010", "#e0e0c0"]},
    "checks_width": {"type": "checks", "size": 0.5, "width": 0.2, "colors": ["#2040a0", "#e0e0c0"]},
    "rings": {"type": "rings", "axis": "c", "period": 0.2, "width": 0.05, "colors": ["#6b4226", "#c49a6c"]},
    "onion": {"type": "onion", "period": 0.25, "colors": ["#000000", "#ffffff", "#ff0000"]},
    "marble": {"type": "marble", "axis": "f", "period": 0.5, "amount": 0},
    "ramp": {"type": "ramp", "input": {"type": "coordinate", "axis": "f", "scale": 0.5},
             "stops": [[-0.5, "#000080"], [0.0, "#ffffff"], [0.0, "#ff0000"], [0.5, "#ffff00"]]},
    "mix": {"type": "mix", "a": {"type": "stripes", "axis": "f", "period": 0.4},
            "b": {"type": "checks", "size": 0.3, "colors": ["#ff0000", "#00ff00"]},
            "by": {"type": "coordinate", "axis": "h"}},
    "layers": {"type": "layers", "stack": [
        {"texture": {"type": "solid", "color": "#204060"}},
        {"texture": {"type": "onion", "period": 0.3}, "opacity": {"type": "coordinate", "axis": "c", "scale": 2}}]},
    "transform": {"type": "transform", "scale": 2, "rotation": [0, 0, 30], "offset": [0.1, 0.2, 0.3],
                  "texture": {"type": "checks", "size": 0.5, "colors": ["#ffffff", "#303030"]}},
    "noise": {"type": "ramp", "input": {"type": "noise", "scale": 3}, "stops": [[-1, "#000000"], [1, "#ffffff"]]},
    "fbm": {"type": "ramp", "input": {"type": "fbm", "scale": 3}, "stops": [[-0.5, "#000000"], [0.5, "#ffffff"]]},
    "turbulence": {"type": "turbulence", "scale": 2, "octaves": 5, "lacunarity": 2.5, "gain": 0.6},
    "marble_warped": {"type": "marble", "axis": "f", "period": 0.5, "amount": 1, "scale": 2},
    "rings_warped": {"type": "rings", "axis": "c", "period": 0.3, "amount": 0.5, "scale": 3, "octaves": 3},
    "granite": {"type": "granite", "scale": 4},
    "granite_width": {"type": "granite", "scale": 3, "width": 0.1, "colors": ["#000000", "#808080", "#ffffff"]},
    "constant": {"type": "mix", "a": 0.3, "b": {"type": "solid", "color": [0.1, 0.2, 0.9]}, "by": 0.6},
}
APPROXIMATE = {
    "cells": {"type": "cells", "scale": 3, "mortar": 0.1},
    "cells_f1": {"type": "ramp", "input": {"type": "cells", "output": "f1", "scale": 3},
                 "stops": [[0, "#000000"], [1, "#ffffff"]]},
}


CELL = 0.0437


def baked_colors(obj):
    """The material's Base Color as Cycles evaluates it at each vertex (an EMIT bake into a
    vertex colour attribute), as sRGB bytes."""
    me = obj.data
    nt = me.materials[0].node_tree
    bsdf = nt.nodes["Principled BSDF"]
    em = nt.nodes.new("ShaderNodeEmission")
    link = bsdf.inputs["Base Color"].links
    if link:
        nt.links.new(link[0].from_socket, em.inputs["Color"])
    else:
        em.inputs["Color"].default_value = bsdf.inputs["Base Color"].default_value
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    nt.links.new(em.outputs["Emission"], out.inputs["Surface"])
    ca = me.color_attributes.new("baked", "FLOAT_COLOR", "POINT")
    me.color_attributes.active_color = ca
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = 1
    for o in bpy.context.view_layer.objects:
        o.select_set(o == obj)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.bake(type="EMIT", target="VERTEX_COLORS") == {"FINISHED"}
    got = np.empty(len(me.vertices) * 4, np.float32)
    ca.data.foreach_get("color", got)
    lin = got.reshape(-1, 4)[:, :3].astype(np.float64)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * np.power(np.clip(lin, 0, None), 1 / 2.4) - 0.055)
    return np.round(np.clip(srgb, 0, 1) * 255)


def texture_scene(tmp_path, node):
    d = {
        "magic": 0.5,
        "textures": {"t": node},
        "surface": {"color": "t"},
        # The polygonizer's lattice has planes through 0 (and every multiple of the cell): a
        # texture space shifted off it keeps whole rows of vertices off the textures' boundaries
        # (where Cycles' interpolation at a vertex may round to the other side).
        "key": [{"name": "a", "position": [0.0, 0.0, 0.0], "radius": 1.5, "axes": [1.0, 0.8, 0.6],
                 "fhc": ["x + 0.0123", "y + 0.0217", "z - 0.0071"]}],
    }
    path = tmp_path / "texture.json"
    path.write_text(json.dumps(d))
    return path


@pytest.mark.parametrize("name", sorted(EXACT))
def test_exact_textures_match_softex_at_the_vertices(blank, tmp_path, name):
    import softex

    path = texture_scene(tmp_path, EXACT[name])
    obj = import_scene(path, cell=CELL, keys=False, camera=False, lights=False)
    info = json.loads(obj.data.materials[0]["softex_texture"])
    assert info["mode"] == "nodes" and not info["approximate"], info
    want = softex.load(path).mesh(cell=CELL, colors=True).colors
    diff = np.abs(baked_colors(obj) - want).max(axis=1)
    # Blender's nodes work in float32 from the float32 fhc: a vertex within ~1e-7 of a band or
    # check boundary may fall on the other side; everywhere else the colours agree to a level.
    print(f"{name}: {np.count_nonzero(diff > 1)} of {len(want)} vertices differ by more than a level")
    assert len(want) > 2000
    # granite's hard thresholds cut the fbm at iso-lines, where float32 noise (coordinates up to
    # ~50 in its last octave) and Cycles' vertex bake leave a few vertices on the other side.
    assert np.mean(diff <= 1) >= (0.99 if name == "granite" else 0.999), (name, np.unique(diff, return_counts=True))


@pytest.mark.parametrize("name", sorted(APPROXIMATE) + ["fbm with Blender's noise"])
def test_approximate_textures_build_and_vary(blank, tmp_path, name):
    import softex

    fast = name == "fbm with Blender's noise"
    path = texture_scene(tmp_path, EXACT["fbm"] if fast else APPROXIMATE[name])
    obj = import_scene(path, cell=CELL, keys=False, camera=False, lights=False, exact_noise=not fast)
    info = json.loads(obj.data.materials[0]["softex_texture"])
    assert info["mode"] == "nodes" and info["approximate"], info
    got = baked_colors(obj)
    want = softex.load(path).mesh(cell=CELL, colors=True).colors.astype(np.float64)
    # Not the same noise, but the same kind of texture: a similar mean and spread of luminance.
    luma = lambda c: c @ np.array([0.2126, 0.7152, 0.0722])  # noqa: E731
    print(f"{name}: mean |Blender - softex| = {np.abs(got - want).mean():.1f} levels; luminance mean "
          f"{luma(got).mean():.0f} vs {luma(want).mean():.0f}, sd {luma(got).std():.0f} vs {luma(want).std():.0f}")
    assert luma(got).std() > 5
    assert abs(luma(got).mean() - luma(want).mean()) < 40


# ---- a Cycles render of Figure 3 against softex's own ---------------------------------------

def classify(rgba):
    """Each pixel of a column: -1 for the background (alpha < 0.5), else the nearest of Figure
    3's three stripe colours by chromaticity (so that shading does not matter)."""
    palette = np.array([[0xD9, 0x48, 0x2B], [0xF2, 0xE3, 0xC6], [0x3A, 0x6E, 0xA5]], np.float64)
    chroma = lambda c: c / np.maximum(c.sum(axis=-1, keepdims=True), 1e-6)  # noqa: E731
    rgb, alpha = rgba[:, :3].astype(np.float64), rgba[:, 3]
    d = ((chroma(rgb)[:, None, :] - chroma(palette)[None, :, :]) ** 2).sum(axis=-1)
    return np.where(alpha >= 0.5, d.argmin(axis=1), -1)


def transitions(classes):
    """Changes of stripe colour down a column, the background left out."""
    c = classes[classes >= 0]
    return int(np.count_nonzero(c[1:] != c[:-1]))


def test_cycles_render_of_figure_3_shows_softex_stripes(blank, tmp_path):
    import softex

    path = EXAMPLES / "fig3-merging-slices.toml"
    obj = import_scene(path, cell=0.05)
    w, h = 120, 160
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = 8
    sc.cycles.use_denoising = False
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = w, h, 100
    sc.render.film_transparent = True
    sc.view_settings.view_transform = "Standard"
    sc.render.image_settings.file_format = "PNG"
    sc.render.image_settings.color_mode = "RGBA"
    sc.render.filepath = str(tmp_path / "blender.png")
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(tmp_path / "blender.png"))
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    blender = np.flipud(px.reshape(h, w, 4)) * 255  # Blender's rows go bottom to top
    ours = np.asarray(softex.load(path).render(size=(w, h), time=0.0)).astype(np.float64)
    assert blender.shape == ours.shape
    # The silhouettes agree (the same camera, the same surface) ...
    cover_b, cover_s = blender[..., 3] >= 128, ours[..., 3] >= 128
    assert np.mean(cover_b != cover_s) < 0.02, np.mean(cover_b != cover_s)
    # ... and so do the stripes down the middle columns.
    for x in (w // 2 - 10, w // 2, w // 2 + 10):
        tb, ts = transitions(classify(blender[:, x])), transitions(classify(ours[:, x]))
        print(f"column {x}: {tb} stripe transitions in Blender's render, {ts} in softex's")
        assert ts >= 8
        assert abs(tb - ts) <= 2, (x, tb, ts)


@pytest.mark.parametrize("example", ["fig6-bumps.toml", "tutorial/06-finishing.toml"])
def test_bumped_noise_compiles_in_cycles(blank, tmp_path, example):
    """A bump of fbm (Blender's Bump node evaluates its height three times side by side) fits
    Cycles' shader stack: the surface renders lit, not black."""
    obj = import_scene(EXAMPLES / example)
    info = json.loads(obj.data.materials[0]["softex_texture"])
    assert any(a.startswith("bump: ") for a in info["approximate"]), info
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    sc.cycles.device, sc.cycles.samples = "CPU", 2
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = 48, 36, 100
    sc.render.film_transparent = True
    sc.render.image_settings.file_format, sc.render.image_settings.color_mode = "PNG", "RGBA"
    sc.render.filepath = str(tmp_path / "bump.png")
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(tmp_path / "bump.png"))
    px = np.empty(48 * 36 * 4, np.float32)
    img.pixels.foreach_get(px)
    px = px.reshape(-1, 4)
    covered = px[:, 3] > 0.9
    assert covered.mean() > 0.05
    assert px[covered, :3].mean() > 0.15, px[covered, :3].mean()


def test_saved_blend_keeps_working(blank, tmp_path):
    """After saving and opening the .blend, the exact noise's table is still there (packed) and
    the surface still follows the frame (the handlers are persistent, the scene is stored on it)."""
    import softex

    import_scene(EXAMPLES / "ellipsoids.toml")  # rings warped by turbulence: the noise group
    import_scene(EXAMPLES / "fig3-merging-slices.toml")
    path = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    assert bpy.data.images["softex noise table"].packed_file is not None
    obj = bpy.data.objects["fig3-merging-slices"]
    bpy.context.scene.frame_set(25)
    want = softex.load(EXAMPLES / "fig3-merging-slices.toml").mesh(time=1.0)
    np.testing.assert_array_equal(vertices(obj), want.vertices)


def test_blenders_own_importers_read_softex_files(blank, tmp_path):
    """What docs/blender.md says Blender 5.0's importers keep of `softex mesh`'s files: the GLB's
    `_FHC` as an exact POINT FLOAT_VECTOR attribute, PLY's `f h c` as three float attributes,
    OBJ's only a two-dimensional UV map."""
    import softex

    mesh = softex.load(EXAMPLES / "droplets.toml").mesh()
    for ext in ("glb", "ply", "obj"):
        mesh.save(tmp_path / f"d.{ext}")

    def imported(op, path):
        before = set(bpy.data.objects)
        assert op(filepath=str(path)) == {"FINISHED"}
        (obj,) = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
        return obj.data

    me = imported(bpy.ops.import_scene.gltf, tmp_path / "d.glb")
    attr = me.attributes["_FHC"]
    assert (attr.data_type, attr.domain) == ("FLOAT_VECTOR", "POINT")
    got = np.empty(len(me.vertices) * 3, np.float32)
    attr.data.foreach_get("vector", got)
    np.testing.assert_array_equal(np.unique(got.reshape(-1, 3), axis=0), np.unique(mesh.fhc, axis=0))

    me = imported(bpy.ops.wm.ply_import, tmp_path / "d.ply")
    for i, name in enumerate("fhc"):
        assert (me.attributes[name].data_type, me.attributes[name].domain) == ("FLOAT", "POINT")
        got = np.empty(len(me.vertices), np.float32)
        me.attributes[name].data.foreach_get("value", got)
        np.testing.assert_array_equal(got, mesh.fhc[:, i])

    me = imported(bpy.ops.wm.obj_import, tmp_path / "d.obj")
    assert not any(a.name.lower() in ("fhc", "_fhc", "c") for a in me.attributes)
    assert [(a.name, a.data_type) for a in me.attributes if a.domain == "CORNER" and a.data_type == "FLOAT2"] == [
        ("UVMap", "FLOAT2")
    ]
