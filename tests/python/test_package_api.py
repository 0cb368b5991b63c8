"""The Python package's API: scenes and their properties, `eval` on any input layout, meshes,
images, trimesh and Pillow round trips, the type stubs."""

import ast
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image as PILImage

import softex as sx

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"
DROPLETS = EXAMPLES / "droplets.toml"
ANIM = EXAMPLES / "fig2-centroid-split.toml"


@pytest.fixture(scope="module")
def droplets():
    return sx.load(DROPLETS)


def test_version_is_the_workspace_version():
    cargo = tomllib.loads((REPO / "Cargo.toml").read_text())
    assert sx.__version__ == cargo["workspace"]["package"]["version"]


def test_scene_properties(droplets):
    assert droplets.name == str(DROPLETS)
    assert (droplets.duration, droplets.fps, droplets.frame_count, droplets.animated) == (0.0, 24.0, 1, False)
    keys = droplets.keys
    assert [k["position"] for k in keys] == [[0.0, 0.8, 0.0], [0.0, -0.8, 0.0]]
    assert set(keys[0]) >= {"position", "radius", "strength", "rotation", "axes", "shape", "kernel", "fhc"}
    assert keys[0]["shape"] == "point" and isinstance(keys[0]["fhc"], list)
    assert droplets.keys is not droplets.keys, "a new list each time"
    assert droplets.text == DROPLETS.read_text()
    assert "2 keys" in repr(droplets) and "still" in repr(droplets)
    assert "2 keys (2 point" in droplets.summary()


def test_animated_scene_and_at():
    scene = sx.load(ANIM)
    assert scene.animated and scene.duration == 2.0 and scene.frame_count == round(2.0 * scene.fps)
    later = scene.at(1.5)
    assert (later.time, later.animated, later.duration, later.frame_count, later.text) == (1.5, False, 0.0, 1, None)
    assert later.keys != scene.keys, "the keys move"
    assert later.keys == scene.at(1.5).keys
    pts = np.random.default_rng(0).uniform(-2, 2, (100, 3))
    # A scene from `at` is still: its time is its own, whatever `time` says.
    assert np.array_equal(later.eval(pts)[0], scene.eval(pts, time=1.5)[0])
    assert np.array_equal(later.eval(pts, time=0.25)[0], later.eval(pts)[0])
    assert "at t = 1.5 s" in repr(later)


def test_loads_from_dict_to_dict_round_trip():
    text = DROPLETS.read_text()
    a = sx.loads(text)
    b = sx.Scene.from_dict(tomllib.loads(text))
    c = sx.Scene.from_dict(a.to_dict())
    d = sx.loads(json.dumps(a.to_dict()), format="json")
    pts = np.random.default_rng(1).uniform(-2, 2, (500, 3))
    ref = a.eval(pts)
    for s in (b, c, d):
        for x, y in zip(s.eval(pts), ref):
            assert x.tobytes() == y.tobytes()
    assert a.to_dict() == tomllib.loads(text)
    # numpy values in the dict are fine
    e = sx.Scene.from_dict({"key": [{"position": np.array([0.0, 0.8, 0.0]), "radius": np.float64(1.5)}]})
    assert e.keys[0]["position"] == [0.0, 0.8, 0.0]


def test_default_scenes_and_schema():
    assert len(sx.default_scene().keys) == 2
    assert sx.default_animation().animated
    assert "key" in sx.schema()["properties"]


@pytest.mark.parametrize(
    "make",
    [
        lambda p: p,
        lambda p: np.asfortranarray(p),
        lambda p: np.repeat(p, 2, axis=0)[::2],
        lambda p: np.concatenate([p, p], axis=1)[:, :3],
        lambda p: p.tolist(),
        lambda p: p[::-1][::-1],
    ],
)
def test_eval_takes_any_layout(droplets, make):
    p = np.random.default_rng(2).uniform(-2, 2, (300, 3))
    ref = droplets.eval(p)
    got = droplets.eval(make(p))
    for x, y in zip(got, ref):
        assert x.tobytes() == y.tobytes()


def test_eval_dtypes_shapes_and_fresh_outputs(droplets):
    p32 = np.random.default_rng(3).uniform(-2, 2, (64, 3)).astype(np.float32)
    field, grad, fhc = droplets.eval(p32)
    ref = droplets.eval(p32.astype(np.float64))
    assert all(a.tobytes() == b.tobytes() for a, b in zip((field, grad, fhc), ref))
    assert (field.shape, grad.shape, fhc.shape) == ((64,), (64, 3), (64, 3))
    for a in (field, grad, fhc):
        assert a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable
    assert not np.shares_memory(field, droplets.eval(p32)[0])
    ints = droplets.eval(np.array([[0, 1, 0], [0, 0, 0]]))
    assert ints[0].tobytes() == droplets.eval(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]))[0].tobytes()
    grid = np.stack(np.meshgrid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 4), [0.0], indexing="ij"), axis=-1)
    g_field, g_grad, _ = droplets.eval(grid)
    assert g_field.shape == (5, 4, 1) and g_grad.shape == (5, 4, 1, 3)
    assert g_field.ravel().tobytes() == droplets.eval(grid.reshape(-1, 3))[0].tobytes()
    assert droplets.eval(np.zeros((0, 3)))[0].shape == (0,)
    # Inside the upper droplet; fhc undefined far away.
    assert field.dtype == np.float64
    assert droplets.eval([[0, 0.8, 0]])[0][0] > droplets.magic
    assert np.isnan(droplets.eval([[50, 50, 50]])[2]).all()


def test_eval_matches_finite_differences(droplets):
    p = np.random.default_rng(4).uniform(-1, 1, (50, 3))
    _, grad, _ = droplets.eval(p)
    h = 1e-6
    for axis in range(3):
        d = np.zeros(3)
        d[axis] = h
        fd = (droplets.eval(p + d)[0] - droplets.eval(p - d)[0]) / (2 * h)
        assert np.allclose(fd, grad[:, axis], atol=1e-5)


def test_mesh_arrays(droplets):
    mesh = droplets.mesh(cell=0.08)
    v, n, f, faces = mesh.vertices, mesh.normals, mesh.fhc, mesh.faces
    assert v.dtype == n.dtype == f.dtype == np.float32 and faces.dtype == np.uint32
    assert v.shape == n.shape == f.shape == (mesh.vertex_count, 3) and faces.shape == (mesh.triangle_count, 3)
    assert all(a.flags.c_contiguous and a.flags.writeable for a in (v, n, f, faces))
    assert faces.max() < len(v) and mesh.colors is None
    assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-5)
    # Vertices on the surface; fhc from the field there (to f32 precision).
    field, grad, fhc = droplets.eval(v)
    assert np.abs(field - droplets.magic).max() < 1e-4
    assert np.allclose(fhc, f, atol=1e-5)
    assert mesh.stats["components"] == 1 and mesh.stats["cell"] == 0.08
    assert "vertices" in repr(mesh)
    v[:] = 0
    assert mesh.vertices.any(), "the mesh does not change"
    coloured = droplets.mesh(cell=0.08, colors=True)
    assert coloured.colors.dtype == np.uint8 and coloured.colors.shape == (coloured.vertex_count, 3)


def test_empty_mesh_warns():
    scene = sx.loads("[[key]]\nposition = [0, 0, 0]\nradius = 1\nstrength = 0.1\n")
    with pytest.warns(RuntimeWarning, match="the mesh is empty"):
        mesh = scene.mesh()
    assert mesh.vertices.shape == (0, 3) and mesh.faces.shape == (0, 3)


def test_trimesh_round_trip_keeps_fhc(droplets, tmp_path):
    mesh = droplets.mesh(cell=0.08, colors=True)
    tm = mesh.to_trimesh()
    assert isinstance(tm, trimesh.Trimesh)
    assert np.array_equal(tm.vertices, mesh.vertices) and np.array_equal(tm.faces, mesh.faces)
    assert np.allclose(tm.vertex_normals, mesh.normals, atol=1e-6)
    assert np.array_equal(tm.vertex_attributes["fhc"], mesh.fhc)
    assert tm.is_watertight and tm.is_winding_consistent
    assert np.array_equal(tm.visual.vertex_colors[:, :3], mesh.colors)
    # Through files and back: trimesh writes the attribute into GLB (as `_fhc`, glTF's custom
    # attribute form) and PLY (a list property), and reads both again.
    tm.export(tmp_path / "tm.glb")
    (back,) = trimesh.load(tmp_path / "tm.glb", process=False).geometry.values()
    assert np.array_equal(back.vertex_attributes["_fhc"], mesh.fhc)
    assert np.array_equal(back.vertices, tm.vertices)
    tm.export(tmp_path / "tm.ply", include_attributes=True)
    raw = trimesh.load(tmp_path / "tm.ply", process=False).metadata["_ply_raw"]["vertex"]["data"]
    assert np.array_equal(raw["fhc"]["f1"], mesh.fhc)  # (count, values) per vertex
    # And softex's own GLB, read by trimesh: `_FHC`.
    mesh.save(tmp_path / "sx.glb")
    (ours,) = trimesh.load(tmp_path / "sx.glb", process=False).geometry.values()
    assert np.array_equal(ours.vertex_attributes["_FHC"], mesh.fhc)


def test_image_arrays(droplets):
    img = droplets.render(size=(96, 64), aov=True)
    px = np.asarray(img)
    assert (img.width, img.height, img.size) == (96, 64, (96, 64))
    assert px.shape == (64, 96, 4) and px.dtype == np.uint8 and px.flags.c_contiguous
    lin = img.linear
    assert lin.shape == (64, 96, 4) and lin.dtype == np.float32
    assert np.array_equal(lin[..., 3], img.aov["coverage"])
    assert np.array_equal(px[..., 3], np.floor(np.clip(lin[..., 3], 0, 1) * 255 + 0.5).astype(np.uint8))
    aov = img.aov
    assert set(aov) == {"fhc", "normal", "depth", "coverage"}
    assert aov["fhc"].shape == aov["normal"].shape == (64, 96, 3) and aov["depth"].shape == (64, 96)
    assert np.isinf(aov["depth"][0, 0]) and np.isfinite(aov["depth"][32, 48])
    assert droplets.render(size=(8, 8)).aov is None
    assert np.asarray(img, dtype=np.float32).dtype == np.float32
    stats = img.stats
    assert (stats["renderer"], stats["width"], stats["height"], stats["samples"]) == ("raster", 96, 64, 16)
    assert stats["mesh"]["triangles"] > 0 and stats["trace"] is None
    assert "96×64" in repr(img)


def test_pil_and_png(droplets):
    img = droplets.render(size=(40, 30))
    pil = img.to_pil()
    assert pil.mode == "RGBA" and pil.size == (40, 30)
    assert np.array_equal(np.asarray(pil), np.asarray(img))
    import io

    with PILImage.open(io.BytesIO(img._repr_png_())) as shown:
        assert shown.mode == "RGB" and np.array_equal(np.asarray(shown), np.asarray(img)[..., :3])


def test_render_defaults_come_from_the_scene():
    scene = sx.loads("[render]\nwidth = 32\nheight = 24\nsamples = 4\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n")
    img = scene.render()
    assert img.size == (32, 24) and img.stats["samples"] == 4
    assert sx.default_scene().render().size == (640, 480)


def test_stubs_cover_the_api():
    stub = (Path(sx.__file__).parent / "__init__.pyi").read_text()
    tree = ast.parse(stub)
    names = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    assert set(sx.__all__) - {"__version__"} <= names
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    for cls in ("Scene", "Mesh", "Image"):
        stubbed = {m.name for m in classes[cls].body if isinstance(m, ast.FunctionDef)}
        public = {m for m in dir(getattr(sx, cls)) if not m.startswith("__") or m == "__array__"}
        public -= {"_repr_png_"} if cls != "Image" else set()
        assert public <= stubbed, f"{cls}: not in the stubs: {public - stubbed}"
    assert (Path(sx.__file__).parent / "py.typed").is_file()


def test_docstrings_everywhere():
    for name in sx.__all__:
        obj = getattr(sx, name)
        if name != "__version__":
            assert obj.__doc__ and len(obj.__doc__) > 20, name
    for cls in (sx.Scene, sx.Mesh, sx.Image):
        for m in dir(cls):
            if not m.startswith("_") or m in ("__array__", "_repr_png_"):
                assert getattr(cls, m).__doc__, f"{cls.__name__}.{m}"


def test_animate_progress(tmp_path, capsys):
    scene = sx.default_animation()  # (fps=25 below: GIF delays are whole hundredths)
    calls = []
    summary = scene.animate(tmp_path / "a.gif", frames=(0, 5), fps=25, size=(16, 12), samples=1,
                            progress=lambda done, total: calls.append((done, total)))
    assert summary["frames"]["rendered"] == 6
    assert calls[-1] == (6, 6) and calls.count((6, 6)) == 1, calls
    assert [d for d, _ in calls] == sorted(set(d for d, _ in calls)), "each count once, in order"
    assert all(t == 6 for _, t in calls)
    scene.animate(tmp_path / "b.gif", frames=(0, 5), fps=25, size=(16, 12), samples=1, progress=True)
    err = capsys.readouterr().err
    assert err.endswith("6/6 frames\n") and err.count("6/6 frames") == 1, repr(err)
    scene.animate(tmp_path / "c.gif", frames=(0, 5), fps=25, size=(16, 12), samples=1, progress=False)
    assert capsys.readouterr().err == ""

    # A callback's error stops the animation, and nothing is written.
    def fail(done, total):
        raise RuntimeError("stop here")

    # (Frames big enough that the animation outlasts the first report, 50 ms in.)
    with pytest.raises(RuntimeError, match="stop here"):
        scene.animate(tmp_path / "d.gif", fps=25, size=(320, 240), progress=fail)
    assert not (tmp_path / "d.gif").exists()
    with pytest.raises(TypeError, match="progress must be"):
        scene.animate(tmp_path / "e.gif", progress=3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "b.gif", "c.gif"]
