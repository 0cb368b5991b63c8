"""Errors from the Python package: every bad-input class of the scene tests
(crates/softex/tests/scene.rs and anim.rs) raises `softex.SceneError` at the right line and
column, with the text `softex check` prints; bad arrays and options raise `ValueError`; and no
bad input crashes the interpreter."""

import json
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import softex as sx

# (syntax, source, line, column, field, message fragment): crates/softex/tests/scene.rs, one
# row per case of its error-class tests.
TOML, JSON = "toml", "json"
CASES = [
    # unknown_field_suggests_the_nearest_name
    (TOML, "[[key]]\nposition = [0, 0, 0]\nraduis = 1.5\n", 3, 1, "key[0].raduis", "did you mean `radius`?"),
    (TOML, "magik = 0.5\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n", 1, 1, "magik", "did you mean `magic`?"),
    (JSON, '{"key": [{"position": [0, 0, 0], "raduis": 1}]}', 1, 34, "key[0].raduis", "did you mean `radius`?"),
    # unknown_kernel_or_mode_suggests_the_nearest_value
    (TOML, 'kernel = "wyvil"\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n', 1, 10, "kernel", "did you mean `wyvill`?"),
    (TOML, 'texture_space = "word"\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n', 1, 17, "texture_space", "`world`"),
    (TOML, '[[key]]\nposition = [0, 0, 0]\nradius = 1\nshape = "capsule"\n', 4, 9, "key[0].shape", "`capsule`"),
    # wrong_types_name_what_is_expected
    (TOML, '[[key]]\nposition = [0.0, "a", 0.0]\nradius = 1.5\n', 2, 18, "key[0].position[1]", "expected a number"),
    (TOML, "[[key]]\nposition = [0.0, 0.0]\nradius = 1.5\n", 2, 12, "key[0].position", "invalid length 2"),
    (TOML, 'magic = "high"\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n', 1, 9, "magic", "expected a number > 0"),
    (TOML, '[[key]]\nposition = [0, 0, 0]\nradius = 1\nfhc = ["x", "y"]\n', 4, 7, "key[0].fhc", "invalid length 2"),
    (TOML, "key = 3\n", 1, 7, "key", "expected an array of key tables"),
    (JSON, '{"key": [{"position": [0, 0, 0], "radius": true}]}', 1, 44, "key[0].radius", "invalid type: boolean"),
    # non_finite_numbers_are_rejected
    (TOML, "[[key]]\nposition = [0.0, nan, 0.0]\nradius = 1.5\n", 2, 18, "key[0].position", "y is NaN"),
    (TOML, "[[key]]\nposition = [0, 0, 0]\nradius = inf\n", 3, 10, "key[0].radius", "found inf"),
    (TOML, "[[key]]\nposition = [0, 0, 0]\nradius = 1\nstrength = -inf\n", 4, 12, "key[0].strength", "finite"),
    (TOML, "[[key]]\nposition = [0, 0, 0]\nradius = 1\nrotation = [0, 0, nan]\n", 4, 19, "key[0].rotation", "z is NaN"),
    # radius_and_magic_must_be_positive
    (TOML, "[[key]]\nposition = [0.0, 0.8, 0.0]\nradius = -1.5\n", 3, 10, "key[0].radius", "found -1.5"),
    (TOML, "[[key]]\nposition = [0.0, 0.8, 0.0]\nradius = 0\n", 3, 10, "key[0].radius", "found 0"),
    (TOML, "magic = 0\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n", 1, 9, "magic", "expected a number > 0"),
    (JSON, '{\n  "key": [\n    {"position": [0, 0, 0], "radius": -1}\n  ]\n}', 3, 39, "key[0].radius", "found -1"),
    # zero_axes_are_rejected_at_the_offending_axis
    (TOML, "[[key]]\nposition = [0, 0, 0]\nradius = 1\naxes = [1, 0, 1]\n", 4, 12, "key[0].axes", "axis y is 0"),
    (TOML, "[[key]]\nposition = [0, 0, 0]\nradius = 1\naxes = [1, 1, -2]\n", 4, 15, "key[0].axes", "axis z is -2"),
    (JSON, '{"key": [{"position": [0, 0, 0], "radius": 1, "axes": [0, 1, 1]}]}', 1, 56, "key[0].axes", "axis x is 0"),
    # bad_expressions_point_inside_the_string
    (TOML, '[[key]]\nposition = [0, 0, 0]\nradius = 1\nfhc = ["x", "y - 1.5 +", "z"]\n', 4, 22, "key[0].fhc[1]", "column 9"),
    (TOML, '[[key]]\nposition = [0, 0, 0]\nradius = 1\nfhc = ["x", "y", "2*x + sn(z)"]\n', 4, 25, "key[0].fhc[2]", "`sin`"),
    (TOML, "[[key]]\nposition = [0, 0, 0]\nradius = 1\nfhc = ['w', 'y', 'z']\n", 4, 9, "key[0].fhc[0]", "column 1"),
    (JSON, '{"key": [{"position": [0, 0, 0], "radius": 1, "fhc": ["x", "(y", "z"]}]}', 1, 61, "key[0].fhc[1]", "column 1"),
    # missing_and_inconsistent_fields
    (TOML, "[[key]]\nposition = [0, 0, 0]\n", 1, 2, "key[0]", "missing required field `radius`"),
    (TOML, "magic = 0.5\n", 1, 1, "", "a scene needs at least one key"),
    (TOML, "key = []\n", 1, 7, "key", "a scene needs at least one key"),
    (TOML, '[[key]]\nposition = [0, 0, 0]\nradius = 1\nshape = "segment"\n', 1, 2, "key[0]", "needs `length`"),
    (TOML, "[[key]]\nposition = [0, 0, 0]\nradius = 1\nlength = 2\n", 1, 2, "key[0]", "`length` is only allowed"),
    # syntax_errors_are_located
    (TOML, "[[key]\nposition = [0, 0, 0]\n", 1, 7, "", "expected `]`"),
    (JSON, '{"key": [{"position": [0, 0, 0], "radius": 1,}]}', 1, 46, "key[0]", "trailing comma"),
    (JSON, '{"key": [{"position": [0,0,0], "radius": 1}]} x', 1, 47, "", "unexpected text after"),
]

# crates/softex/tests/anim.rs, errors_are_located_and_name_the_time: (source, fragments).
ANIM_CASES = [
    ('[[key]]\nname = "a"\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n[[track]]\ntarget = "key.b.radius"\n'
     "keys = [[0.0, 1.0]]\n", ["s.toml:6:", "no element of `key` is named `b`"]),
    ('[[key]]\nname = "a"\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n[[track]]\ntarget = "key.a.radius"\n'
     "keys = [[0.0, 1.0], [1.0, -1.0]]\n", ["track[0]", "at t = ", "> 0"]),
    ('[[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n[[track]]\ntarget = "key[0].radius"\n'
     "keys = [[1.0, 1.0], [0.5, 2.0]]\n", ["track[0].keys[1]", "must increase"]),
    ('[[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n[[track]]\ntarget = "key[0].position"\n'
     "keys = [[0.0, 1.0]]\n", ["an array of 3 numbers"]),
    ('[[key]]\nname = "a"\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n[[group]]\nkeys = ["b"]\n',
     ["group[0].keys[0]", "no key is named `b`"]),
    ("[params]\nsin = 1.0\n[[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n",
     ["params.sin", "cannot name a parameter"]),
    ('[[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\nfhc = "resting"\n', ['"rest"']),
]


def ids(cases):
    return [f"{c[0]}-{i}" for i, c in enumerate(cases)]


@pytest.mark.parametrize("syntax, src, line, column, field, fragment", CASES, ids=ids(CASES))
def test_scene_errors_are_located(softex, tmp_path, syntax, src, line, column, field, fragment):
    name = f"s.{syntax}"
    with pytest.raises(sx.SceneError) as info:
        sx.loads(src, format=syntax, name=name)
    e = info.value
    assert isinstance(e, ValueError)
    assert (e.path, e.line, e.column, e.field) == (name, line, column, field), str(e)
    assert fragment in e.message, str(e)
    assert str(e).startswith(f"{name}:{line}:{column}: error: "), str(e)
    # The same error from a file, and the same text as `softex check` prints.
    (tmp_path / name).write_text(src)
    with pytest.raises(sx.SceneError) as from_file:
        sx.load(tmp_path / name)
    assert (from_file.value.line, from_file.value.column, from_file.value.field) == (line, column, field)
    r = subprocess.run([str(softex.path), "check", name], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.rstrip("\n") == str(e)


@pytest.mark.parametrize("src, fragments", ANIM_CASES, ids=[f"anim-{i}" for i in range(len(ANIM_CASES))])
def test_animation_errors_are_located(softex, tmp_path, src, fragments):
    with pytest.raises(sx.SceneError) as info:
        sx.loads(src, name="s.toml")
    text = str(info.value)
    for f in fragments:
        assert f in text, text
    assert info.value.line >= 1, text
    (tmp_path / "s.toml").write_text(src)
    r = subprocess.run([str(softex.path), "check", "s.toml"], cwd=tmp_path, capture_output=True, text=True)
    assert r.stderr.rstrip("\n") == text


def test_scene_error_pickles_and_has_its_parts():
    with pytest.raises(sx.SceneError) as info:
        sx.loads("[[key]]\nposition = [0.0, 0.8, 0.0]\nradius = -1.5\n", name="s.toml")
    e = info.value
    assert str(e).endswith("3 | radius = -1.5\n  |          ^^^^")
    back = pickle.loads(pickle.dumps(e))
    assert (type(back), str(back), back.line, back.column, back.field, back.message) == (
        sx.SceneError, str(e), 3, 10, "key[0].radius", e.message)


def test_from_dict_errors_name_the_field():
    with pytest.raises(sx.SceneError) as info:
        sx.Scene.from_dict({"key": [{"position": [0, 0, 0], "radius": -1}]})
    assert info.value.field == "key[0].radius" and info.value.path == "<dict>"
    with pytest.raises(TypeError, match="scene values are numbers"):
        sx.Scene.from_dict({"key": [{"position": [0, 0, 0], "radius": object()}]})


def test_reading_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="cannot read the scene file"):
        sx.load(tmp_path / "missing.toml")
    with pytest.raises(IsADirectoryError, match="is a directory"):
        sx.load(tmp_path)
    (tmp_path / "latin1.toml").write_bytes(b"# caf\xe9\n")
    with pytest.raises(sx.SceneError, match="not UTF-8"):
        sx.load(tmp_path / "latin1.toml")
    with pytest.raises(ValueError, match='format must be "toml" or "json"'):
        sx.loads("", format="yaml")


@pytest.fixture(scope="module")
def scene():
    return sx.default_scene()


@pytest.mark.parametrize(
    "points, message",
    [
        (np.zeros((4, 2)), r"points must have shape \(N, 3\) .*got shape \(4, 2\)"),
        (np.zeros(3), None),  # one point, shape (3,): fine
        (np.zeros((2, 3, 4)), r"got shape \(2, 3, 4\)"),
        (np.zeros(()), r"got shape \(\)"),
        (np.array([["a", "b", "c"]]), "real numbers .* got dtype <U1"),
        (np.zeros((2, 3), dtype=complex), "got dtype complex128"),
        ([[0, 0, 0], [1, 2]], None),  # ragged: numpy refuses it (ValueError)
        (np.array([[0.0, np.nan, 0.0]]), r"points\[0\] is \[0, NaN, 0\]: coordinates must be finite"),
        (np.array([[0.0, 0.0, 0.0], [np.inf, 0.0, 0.0]]), r"points\[1\] is \[inf, 0, 0\]"),
    ],
)
def test_bad_arrays_raise_value_error(scene, points, message):
    if message is None and np.asarray(points, dtype=object).shape == (3,):
        field, grad, fhc = scene.eval(points)
        assert field.shape == () and grad.shape == (3,) and fhc.shape == (3,)
        return
    with pytest.raises(ValueError, match=message):
        scene.eval(points)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda s: s.render(size=(0, 10)), "image size 0×10 is out of range"),
        (lambda s: s.render(size=(-5, 10)), r"size must be \(width, height\)"),
        (lambda s: s.render(samples=3), "3 samples per pixel is not supported by the rasterizer"),
        (lambda s: s.render(renderer="raytrace", samples=2), "not supported by the ray tracer"),
        (lambda s: s.render(renderer="pathtrace"), 'renderer must be "raster" or "raytrace"'),
        (lambda s: s.render(shadows=True), "`shadows` needs the ray tracer"),
        (lambda s: s.render(aa_threshold=0.2), "`aa_threshold` needs the ray tracer"),
        (lambda s: s.render(renderer="raytrace", cell=0.1), "`cell` sets the rasterizer's mesh"),
        (lambda s: s.render(renderer="raytrace", aa_threshold=-1.0), "finite number >= 0"),
        (lambda s: s.render(texture_filter="gauss"), 'texture_filter must be "box" or "none"'),
        (lambda s: s.render(time=float("nan")), "the time must be a finite number"),
        (lambda s: s.mesh(cell=0.0), "cell size must be a finite number > 0"),
        (lambda s: s.mesh(cell=float("inf")), "cell size must be a finite number > 0"),
        (lambda s: s.mesh(max_triangles=0), "max_triangles must be at least 1"),
        (lambda s: s.mesh(cell=0.01, max_cells=1000), "raise max_cells or use a larger cell"),
        (lambda s: s.mesh(cell=0.02, max_triangles=100), "raise max_triangles or use a larger cell"),
        (lambda s: s.render(cell=0.001, max_cells=1000), "raise max_cells or max_triangles"),
        (lambda s: s.at(float("inf")), "the time must be a finite number"),
        (lambda s: s.animate("x.avi", progress=False), "x.avi"),
        (lambda s: s.animate("out/", frames=(3, 1), progress=False), "is empty"),
        (lambda s: s.animate("out.gif", frames=5, progress=False), "outside the animation"),
        (lambda s: s.animate("out.gif", resume=True, progress=False), "--resume needs a directory output"),
        (lambda s: s.animate("out.gif", frames="all", progress=False), "frames must be a frame number"),
        (lambda s: s.animate("out.gif", fps=0.0, progress=False), "the frame rate must be"),
    ],
)
def test_bad_options_raise_value_error(scene, tmp_path, monkeypatch, call, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=message):
        call(scene)
    assert list(tmp_path.iterdir()) == [], "nothing written"


def test_bad_outputs(scene, tmp_path):
    mesh = scene.mesh(cell=0.1)
    with pytest.raises(ValueError, match="unknown mesh format `.stl`"):
        mesh.save(tmp_path / "m.stl")
    with pytest.raises(ValueError, match="ascii=True applies to PLY only"):
        mesh.save(tmp_path / "m.obj", ascii=True)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        mesh.save(tmp_path / "no" / "m.ply")
    (tmp_path / "d.ply").mkdir()
    with pytest.raises(IsADirectoryError, match="is a directory"):
        mesh.save(tmp_path / "d.ply")
    (tmp_path / "d.ply").rmdir()
    img = scene.render(size=(8, 8))
    with pytest.raises(ValueError, match="must be a .png"):
        img.save(tmp_path / "i.jpg")
    with pytest.raises(ValueError, match="render with aov=True"):
        img.save(tmp_path / "i.exr")
    with pytest.raises(FileNotFoundError):
        img.save(tmp_path / "no" / "i.png")
    with pytest.raises(ValueError, match="a single moment"):
        scene.at(0.5).animate(tmp_path / "a.gif")
    assert list(tmp_path.iterdir()) == []


BAD_INPUTS = r"""
import numpy as np, softex
scene = softex.default_scene()
bad = [
    lambda: softex.loads("\x00\xff[[[[" * 1000),
    # The core's default camera cannot frame this (`softex render` panics too): RuntimeError.
    lambda: softex.loads("[[key]]\nposition = [1e308, 1e308, 1e308]\nradius = 1e308\n").render(size=(16, 16)),
    lambda: softex.loads("[[key]]\nposition = [0, 0, 0]\nradius = 1e-300\n").mesh(),
    lambda: scene.eval(np.zeros((0, 3))),
    lambda: scene.eval(np.zeros((5, 0))),
    lambda: scene.eval(np.full((4, 3), 1e308)),
    lambda: scene.eval(np.zeros((1, 3), dtype=np.float16)[:, ::-1]),
    lambda: scene.eval(np.lib.stride_tricks.as_strided(np.zeros(3), (1000, 3), (0, 8))),
    lambda: scene.eval(np.zeros((10, 3), dtype=np.uint8)),
    lambda: scene.eval(np.zeros((10, 3), dtype=np.longdouble)),
    lambda: scene.eval(None),
    lambda: scene.eval("points"),
    lambda: scene.render(size=(100000, 100000)),
    lambda: scene.render(size=(2**40, 1)),
    lambda: scene.render(samples=-1),
    lambda: scene.mesh(cell=1e-300),
    lambda: scene.mesh(max_cells=-1),
    lambda: scene.mesh(time=1e308),
    lambda: scene.at(-1e308).render(size=(8, 8)),
    lambda: softex.Scene.from_dict({"key": [{"position": [0, 0, 0], "radius": float("nan")}]}),
    lambda: softex.Scene.from_dict({"key": [{"position": np.array([0.0, 0.0, 0.0]), "radius": np.float32(1)}]}),
    lambda: softex.Scene.from_dict([1, 2, 3]),
    lambda: softex.loads("[[key]]\nposition = [0, 0, 0]\nradius = 1\n").animate("/", progress=False),
]
for i, f in enumerate(bad):
    try:
        f()
        print(i, "ok")
    except (ValueError, TypeError, OverflowError, OSError, RuntimeError) as e:
        print(i, type(e).__name__)
print("survived")
"""


def test_bad_inputs_do_not_crash_the_interpreter(tmp_path):
    r = subprocess.run([sys.executable, "-c", BAD_INPUTS], capture_output=True, text=True, timeout=300,
                       cwd=tmp_path)
    assert r.returncode == 0, f"exit {r.returncode}:\n{r.stdout}\n{r.stderr}"
    assert r.stdout.strip().endswith("survived"), r.stdout
    assert "PanicException" not in r.stderr, r.stderr


def test_eval_raises_for_non_finite_texture_coordinates_as_softex_eval_does():
    # Issue 18, item 7: `Scene.eval` returned the NaN of `sqrt(y)` below the key's centre as
    # if it were an answer; it raises with `softex eval`'s message, naming key and expression.
    scene = sx.loads('[[key]]\nname = "drop"\nposition = [0, 0, 0]\nradius = 1\nfhc = ["x", "sqrt(y)", "z"]\n')
    field, _, fhc = scene.eval([[0, 0.5, 0]])
    assert np.isfinite(fhc).all() and field[0] > 0
    with pytest.raises(ValueError) as e:
        scene.eval([[0, 0.5, 0], [0, -0.5, 0]])
    assert str(e.value).startswith('points[1]: key[0] (`drop`).fhc[1] = "sqrt(y)" is not finite at (0, -0.5, 0): NaN')
    # Undefined (no key reaches the point) is still a NaN row, not an error.
    assert np.isnan(scene.eval([[50, 50, 50]])[2]).all()


def test_frame_count_past_the_frame_limit_raises_as_check_does():
    # Issue 18, item 9: `frame_count` clamped at 1 000 000 where `check` and `animate` refuse.
    src = 'duration = 100000\nfps = 1000\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n'
    src += '[[track]]\ntarget = "key[0].radius"\nkeys = [[0, 1], [1, 1.5]]\n'
    scene = sx.loads(src)
    with pytest.raises(ValueError, match=r"100000 s at 1000 fps is 100000000 frames; an animation has at most 1000000"):
        scene.frame_count
