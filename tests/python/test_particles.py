"""`[[particles]]` through the Python package: a scene whose keys come from a particle file
(PLY ASCII and binary, splashsurf's `.xyz`, `.npy` float32 and float64, a `{frame}` sequence)
loads, meshes and renders, with the same bytes and pixels as the `softex` binary on the same
scene; the same f32 points give the same mesh in every format and as inline keys; bad files
raise `softex.SceneError` located at the section's `file`, with the command line's text.

The package is `sx` here: the fixture `softex` runs the binary."""

import subprocess

import numpy as np
import pytest
from PIL import Image as PILImage

import softex as sx

R = 0.12
CELL = 0.03


def block(n=300, seed=17):
    """`n` points uniform in a 1 × 0.4 × 0.7 box, rounded to float32 (what every format stores)."""
    rng = np.random.default_rng(seed)
    return (rng.random((n, 3)) * [1.0, 0.4, 0.7]).astype(np.float32)


def write_ply(path, pts, ids=None, ascii=False):
    props = ["float x", "float y", "float z"] + (["int id"] if ids is not None else [])
    fmt = "ascii" if ascii else "binary_little_endian"
    head = f"ply\nformat {fmt} 1.0\nelement vertex {len(pts)}\n" + "".join(f"property {p}\n" for p in props)
    head += "end_header\n"
    if ascii:
        rows = [" ".join(f"{float(v)!r}" for v in p) + (f" {ids[i]}" if ids is not None else "") for i, p in enumerate(pts)]
        path.write_bytes(head.encode() + ("\n".join(rows) + "\n").encode())
    else:
        dt = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")] + ([("id", "<i4")] if ids is not None else [])
        rec = np.zeros(len(pts), dtype=dt)
        rec["x"], rec["y"], rec["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
        if ids is not None:
            rec["id"] = ids
        path.write_bytes(head.encode() + rec.tobytes())


def particle_files(tmp_path, pts):
    """One file per format, all of the same float32 points: {name: path}."""
    files = {
        "ascii.ply": lambda p: write_ply(p, pts, ids=np.arange(len(pts)) * 3 + 7, ascii=True),
        "binary.ply": lambda p: write_ply(p, pts),
        "p.xyz": lambda p: p.write_bytes(pts.astype("<f4").tobytes()),
        "f32.npy": lambda p: np.save(p, pts),
        "f64.npy": lambda p: np.save(p, pts.astype(np.float64)),
        "fortran.npy": lambda p: np.save(p, np.asfortranarray(pts.astype(np.float64))),
    }
    out = {}
    for name, write in files.items():
        write(tmp_path / name)
        out[name] = tmp_path / name
    return out


def scene_file(tmp_path, particle_name, extra=""):
    path = tmp_path / f"scene-{particle_name.replace('.', '-').replace('{', '').replace('}', '').replace(':', '')}.toml"
    path.write_text(f'{extra}[[particles]]\nfile = "{particle_name}"\nradius = {R!r}\n')
    return path


FORMATS = ["ascii.ply", "binary.ply", "p.xyz", "f32.npy", "f64.npy", "fortran.npy"]


def test_every_format_loads_meshes_and_saves_the_bytes_of_softex_mesh(softex, tmp_path):
    pts = block()
    particle_files(tmp_path, pts)
    meshes = {}
    for name in FORMATS:
        scene = sx.load(scene_file(tmp_path, name))
        assert len(scene.keys) == len(pts), name
        assert np.allclose([k["position"] for k in scene.keys], pts.astype(np.float64), rtol=0, atol=0), name
        mesh = scene.mesh(cell=CELL)
        assert mesh.triangle_count > 2000, name
        ours, theirs = tmp_path / f"py-{name}.ply", tmp_path / f"cli-{name}.ply"
        mesh.save(ours)
        softex.mesh(scene_file(tmp_path, name), theirs, "--cell", repr(CELL))
        assert ours.read_bytes() == theirs.read_bytes(), name
        meshes[name] = mesh
    # The same f32 points: the same mesh (positions, normals, <f,h,c>, faces) from every format.
    first = meshes[FORMATS[0]]
    for name, m in meshes.items():
        for what in ("vertices", "normals", "fhc", "faces"):
            assert np.array_equal(getattr(m, what), getattr(first, what)), f"{name}: {what}"


def test_particles_mesh_like_the_same_keys_written_inline(tmp_path):
    pts = block(200, seed=3)
    particle_files(tmp_path, pts)
    inline = "".join(
        f"[[key]]\nposition = [{float(x)!r}, {float(y)!r}, {float(z)!r}]\nradius = {R!r}\nfhc = \"rest\"\n"
        for x, y, z in pts
    )
    a = sx.load(scene_file(tmp_path, "binary.ply")).mesh(cell=CELL)
    b = sx.loads(inline, name="inline.toml").mesh(cell=CELL)
    for what in ("vertices", "normals", "fhc", "faces"):
        assert np.array_equal(getattr(a, what), getattr(b, what)), what


def png_pixels(path):
    with PILImage.open(path) as im:
        return np.asarray(im)


@pytest.mark.parametrize("renderer", ["raster", "raytrace"])
def test_render_is_the_png_of_softex_render(softex, tmp_path, renderer):
    pts = block(200, seed=5)
    particle_files(tmp_path, pts)
    marble = '[textures.m]\ntype = "marble"\ndirection = [1, 0.3, 0.2]\nperiod = 0.1\n\n[surface]\ncolor = "m"\n\n'
    scene = scene_file(tmp_path, "f32.npy", extra="")
    scene.write_text(f'[[particles]]\nfile = "f32.npy"\nradius = {R!r}\n\n{marble}')
    img = sx.load(scene).render(size=(80, 60), samples=4, renderer=renderer)
    cli = tmp_path / "cli.png"
    softex.run("render", scene, "-o", cli, "--alpha", "--size", "80x60", "--samples", "4", "--renderer", renderer)
    pixels = np.asarray(img)
    assert np.array_equal(pixels, png_pixels(cli))
    assert pixels[..., 3].max() == 255, "the particles are in view"


def test_a_frame_sequence_is_an_animation_and_each_frame_meshes_like_softex(softex, tmp_path):
    pts = block(200, seed=7)
    ids = np.arange(len(pts))
    (tmp_path / "sim").mkdir()
    for k in range(3):
        write_ply(tmp_path / "sim" / f"f_{k:04d}.ply", pts + np.float32(0.05 * k), ids=ids)
    scene_path = tmp_path / "seq.toml"
    scene_path.write_text(f'fps = 10\n[[particles]]\nfile = "sim/f_{{frame:04}}.ply"\nradius = {R!r}\n')
    scene = sx.load(scene_path)
    assert scene.animated and scene.frame_count == 3 and abs(scene.duration - 0.3) < 1e-12
    for k in range(3):
        t = k / 10 + 0.01
        keys = scene.at(t).keys
        assert np.allclose(keys[0]["position"], (pts[0] + np.float32(0.05 * k)).astype(np.float64), rtol=0, atol=0)
        ours, theirs = tmp_path / f"py-{k}.ply", tmp_path / f"cli-{k}.ply"
        scene.mesh(cell=CELL, time=t).save(ours)
        softex.mesh(scene_path, theirs, "--cell", repr(CELL), "--time", repr(t))
        assert ours.read_bytes() == theirs.read_bytes(), k
    # A rigid translation: <f,h,c> stays the rest position (frame 0) at attached points.
    p0 = pts[:50].astype(np.float64)
    _, _, fhc0 = scene.eval(p0, time=0.0)
    _, _, fhc2 = scene.eval(p0 + np.float32(0.1), time=0.21)
    assert np.nanmax(np.abs(fhc0 - fhc2)) < 1e-6


def test_loads_reads_particle_files_beside_its_name(tmp_path):
    pts = block(100, seed=9)
    particle_files(tmp_path, pts)
    text = f'[[particles]]\nfile = "p.xyz"\nradius = {R!r}\n'
    scene = sx.loads(text, name=str(tmp_path / "any.toml"))
    assert len(scene.keys) == len(pts)
    with pytest.raises(sx.SceneError) as info:
        sx.loads(text, name=str(tmp_path / "elsewhere" / "s.toml"))
    assert info.value.field == "particles[0].file" and "cannot read" in info.value.message, str(info.value)


def bad_files(tmp_path):
    """(particle file name, message fragments) of bad particle files."""
    pts = block(10, seed=11)
    write_ply(tmp_path / "ok.ply", pts)
    cut = (tmp_path / "ok.ply").read_bytes()
    (tmp_path / "cut.ply").write_bytes(cut[:-30])
    nan = pts.copy()
    nan[3, 1] = np.nan
    write_ply(tmp_path / "nan.ply", nan, ascii=True)
    inf = pts.astype(np.float64)
    inf[6, 2] = np.inf
    np.save(tmp_path / "inf.npy", inf)
    (tmp_path / "odd.xyz").write_bytes(pts.astype("<f4").tobytes() + b"\0")
    np.save(tmp_path / "wide.npy", np.zeros((4, 2)))
    (tmp_path / "more.ply").write_bytes(
        b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
        b"0 0 0\n1 1 1 4\n"
    )
    return [
        ("cut.ply", ["`cut.ply`", "truncated", "10 vertices"]),
        ("nan.ply", ["`nan.ply`", "particle 3 has a non-finite position"]),
        ("inf.npy", ["`inf.npy`", "particle 6 has a non-finite position"]),
        ("odd.xyz", ["`odd.xyz`", "not a multiple of 12"]),
        ("wide.npy", ["`wide.npy`", "(N, 3)"]),
        ("more.ply", ["`more.ply`", "particle 1", "more values"]),
        ("gone.ply", ["cannot read", "gone.ply"]),
        ("sim/f_{frame:04}.ply", ["`sim/f_0000.ply`", "does not exist"]),
    ]


def test_bad_particle_files_raise_located_scene_errors(softex, tmp_path):
    for name, fragments in bad_files(tmp_path):
        scene = tmp_path / "bad.toml"
        src = f'magic = 0.5\n[[particles]]\nfile = "{name}"\nradius = {R!r}\n'
        scene.write_text(src)
        with pytest.raises(sx.SceneError) as info:
            sx.load(scene)
        e = info.value
        assert isinstance(e, ValueError)
        assert (e.line, e.field) == (3, "particles[0].file"), str(e)
        for f in fragments:
            assert f in e.message, f"{name}: `{f}` not in {e.message}"
        # The same text as `softex check` prints.
        r = subprocess.run([str(softex.path), "check", str(scene)], capture_output=True, text=True)
        assert r.returncode != 0 and "panicked" not in r.stderr
        assert r.stderr.rstrip("\n") == str(e), name
