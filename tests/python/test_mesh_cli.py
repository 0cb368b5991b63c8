"""`softex mesh` on the example scenes, read back by independent readers (plyfile, trimesh, the
Khronos glTF validator) and checked against `softex eval` at the vertices."""

from pathlib import Path

import numpy as np
import pytest

import readers

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

# (scene file or None for the built-in default, expected number of components or None)
SCENES = {
    "default": (None, 1),
    "droplets": (EXAMPLES / "droplets.toml", 1),
    "ellipsoid-and-capsule": (EXAMPLES / "ellipsoid-and-capsule.toml", None),
    "centroid-texture": (EXAMPLES / "centroid-texture.toml", 2),
    "world-texture": (EXAMPLES / "world-texture.toml", 1),
}
FORMATS = ["ply", "ascii.ply", "obj", "glb"]
# Coarse enough to keep the suite quick, fine enough for a few thousand triangles.
CELL = "0.08"


@pytest.fixture(scope="module")
def exports(softex, tmp_path_factory):
    """{scene: {"counts": summary counts, "stderr": ..., ext: path}} for every scene and format."""
    out = {}
    for name, (scene, _) in SCENES.items():
        d = tmp_path_factory.mktemp(name)
        entry = {}
        for ext in FORMATS:
            path = d / f"{name}.{ext}"
            extra = ["--ascii"] if ext == "ascii.ply" else []
            counts, err = softex.mesh(scene, path, "--cell", CELL, *extra)
            entry[ext] = path
            entry.setdefault("counts", counts)
            assert counts == entry["counts"], f"{ext}: {counts} vs {entry['counts']}"
        assert sorted(p.name for p in d.iterdir()) == sorted(f"{name}.{e}" for e in FORMATS), "stray files"
        out[name] = entry
    return out


def read(path, ext):
    if ext.endswith("ply"):
        return readers.read_ply(path)
    if ext == "obj":
        return readers.read_obj(path)
    return readers.read_glb(path)


def canonical(mesh):
    """Vertices sorted (with their attributes) and triangles renumbered and sorted, each rotated
    to start at its smallest index (orientation kept): equal for the same mesh in any order."""
    keys = np.hstack([mesh["positions"], mesh["normals"], mesh["fhc"]])
    order = np.lexsort(keys.T[::-1])
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    t = rank[mesh["triangles"]]
    shift = np.argmin(t, axis=1)
    t = np.stack([np.roll(row, -s) for row, s in zip(t, shift)]) if len(t) else t
    t = t[np.lexsort(t.T[::-1])] if len(t) else t
    return keys[order], t


def count_components(faces):
    """Connected components of the triangles (sharing a vertex), by union-find."""
    parent = np.arange(faces.max() + 1 if len(faces) else 0)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b, c in faces:
        ra, rb, rc = find(a), find(b), find(c)
        parent[rb] = ra
        parent[find(rc)] = ra
    return len({find(i) for i in np.unique(faces)})


@pytest.mark.parametrize("name", SCENES)
def test_formats_agree_and_match_the_summary(exports, name):
    e = exports[name]
    ref = read(e["ply"], "ply")
    n, m = e["counts"]["vertices"], e["counts"]["triangles"]
    assert ref["positions"].shape == (n, 3) and ref["triangles"].shape == (m, 3)
    assert m > 100, e["counts"]
    ref_v, ref_t = canonical(ref)
    for ext in FORMATS[1:]:
        got_v, got_t = canonical(read(e[ext], ext))
        assert np.array_equal(got_v, ref_v), f"{ext}: vertex attributes differ from the binary PLY"
        assert np.array_equal(got_t, ref_t), f"{ext}: triangles differ from the binary PLY"


@pytest.mark.parametrize("name", SCENES)
def test_attributes_match_softex_eval(softex, exports, name):
    """<f,h,c> per vertex is the field's <f,h,c> at that vertex (to f32 precision), the normal is
    −∇F/|∇F| there, and the vertex lies on the surface F = magic (to the mesh's accuracy)."""
    scene = SCENES[name][0]
    mesh = readers.read_ply(exports[name]["ply"])
    field, gradient, fhc = softex.eval(scene, mesh["positions"])
    assert not np.isnan(fhc).any(), "every vertex is inside some key's support"
    scale = 1.0 + np.abs(fhc)
    err = np.abs(mesh["fhc"].astype(np.float64) - fhc) / scale
    assert err.max() < 2e-5, f"fhc differs by up to {err.max():.3g} (relative) from softex eval"
    want_n = -gradient / np.linalg.norm(gradient, axis=1, keepdims=True)
    dots = np.einsum("ij,ij->i", mesh["normals"].astype(np.float64), want_n)
    assert dots.min() > 1 - 1e-5, f"normal off by up to {np.degrees(np.arccos(dots.min())):.3g}°"
    assert np.allclose(np.linalg.norm(mesh["normals"], axis=1), 1.0, atol=1e-5)
    # On the surface to the f32 rounding of the stored position (|Δv| ≤ 2^-24·√3·|v| per vertex),
    # times |∇F|, with 8× to spare (the worst vertex of these scenes is at 0.31 of that). A
    # vertex placed by linear interpolation along its edge, without root refinement, misses the
    # curved surface by a fair fraction of a percent of the cell: far outside this bound.
    magic = 0.5
    slack = np.linalg.norm(gradient, axis=1) * 8 * 2.0**-24 * np.sqrt(3) * (1 + np.linalg.norm(mesh["positions"], axis=1))
    off = np.abs(field - magic) / slack
    assert off.max() < 1, f"vertices off the surface: |F - magic| up to {off.max():.3g}× the f32 rounding bound"


@pytest.mark.parametrize("ext", FORMATS)
@pytest.mark.parametrize("name", SCENES)
def test_closed_surface(exports, name, ext):
    """trimesh, without merging vertices: watertight, consistently wound, outward (positive
    volume), with as many components as the summary says (and as the scene should have)."""
    path = exports[name][ext]
    m = readers.trimesh_ply(path) if ext.endswith("ply") else read(path, ext)["trimesh"]
    assert m.is_watertight, f"{name}.{ext} is not watertight"
    assert m.is_winding_consistent
    assert m.volume > 0, "triangles are counter-clockwise from outside"
    components = count_components(np.asarray(m.faces))
    assert components == exports[name]["counts"]["components"]
    want = SCENES[name][1]
    if want is not None:
        assert components == want


@pytest.mark.parametrize("name", SCENES)
def test_glb_passes_khronos_validator(exports, gltf_validator, name):
    report = gltf_validator(exports[name]["glb"])
    assert report["numErrors"] == 0, report["messages"]
    assert report["numWarnings"] == 0, report["messages"]
    assert report["info"]["totalVertexCount"] == exports[name]["counts"]["vertices"]
    assert report["info"]["totalTriangleCount"] == exports[name]["counts"]["triangles"]


def test_time_on_a_still_scene_changes_nothing(softex, exports, tmp_path):
    out = tmp_path / "t.ply"
    softex.mesh(SCENES["droplets"][0], out, "--cell", CELL, "--time", "12.5")
    assert out.read_bytes() == exports["droplets"]["ply"].read_bytes()


def test_time_moves_an_animated_scene(softex, tmp_path):
    """Figure 3's droplets are apart at t = 0 and merged at t = 2 (the end of its tracks)."""
    scene = EXAMPLES / "fig3-merging-slices.toml"
    counts = {}
    for t in ("0", "2"):
        out = tmp_path / f"t{t}.ply"
        counts[t], _ = softex.mesh(scene, out, "--cell", "0.1", "--time", t)
        m = readers.read_ply(out)
        assert count_components(m["triangles"]) == counts[t]["components"]
    assert counts["0"]["components"] == 2 and counts["2"]["components"] == 1, counts


def test_vertex_colours_are_the_texture_at_each_vertex(softex, gltf_validator, tmp_path):
    """`--colors`: every format carries the same sRGB colour per vertex, and it is the scene's
    texture at that vertex's <f,h,c>: Figure 3's stripes, slab floor(h / 0.3) taking colour
    k mod 4 of its list (docs/textures.md)."""
    scene = EXAMPLES / "fig3-merging-slices.toml"
    palette = np.array([[0xD9, 0x48, 0x2B], [0xF2, 0xE3, 0xC6], [0x3A, 0x6E, 0xA5], [0xF2, 0xE3, 0xC6]], np.uint8)
    meshes = {}
    for ext in FORMATS:
        out = tmp_path / f"c.{ext}"
        extra = ["--ascii"] if ext == "ascii.ply" else []
        softex.mesh(scene, out, "--cell", CELL, "--colors", *extra)
        meshes[ext] = read(out, ext)
    ref = meshes["ply"]
    assert ref["colors"] is not None and ref["colors"].shape == ref["positions"].shape
    slab = ref["fhc"][:, 1].astype(np.float64) / 0.3
    want = palette[np.floor(slab).astype(int) % 4]
    # Vertices within f32 rounding of a slab boundary may fall either side.
    clear = np.abs(slab - np.round(slab)) > 1e-5
    assert clear.mean() > 0.9  # (lattice-plane vertices share their h, a few planes near boundaries)
    assert np.array_equal(ref["colors"][clear], want[clear])
    assert len(np.unique(ref["colors"], axis=0)) == 3
    order = np.lexsort(ref["positions"].T[::-1])
    for ext in FORMATS[1:]:
        got = meshes[ext]
        assert got["colors"] is not None, f"{ext} has no colours"
        o = np.lexsort(got["positions"].T[::-1])
        assert np.array_equal(got["positions"][o], ref["positions"][order]), ext
        want = readers.srgb_to_linear_bytes(ref["colors"]) if ext == "glb" else ref["colors"]
        assert np.array_equal(got["colors"][o], want[order]), f"{ext}: colours differ from the PLY's"
    report = gltf_validator(tmp_path / "c.glb")
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"]


def test_trimesh_re_exports_a_coloured_glb(softex, tmp_path):
    """trimesh reads a `--colors` GLB and writes it again (its glTF writer assumes RGBA bytes for
    the colours it read, which COLOR_0 now is): colours, `_FHC` and the (f, h) it shows as UVs
    come back unchanged, and the file it writes reads back the same."""
    import trimesh

    glb = tmp_path / "c.glb"
    softex.mesh(EXAMPLES / "fig3-merging-slices.toml", glb, "--cell", CELL, "--colors")
    (m,) = trimesh.load(glb, process=False).geometry.values()
    trimesh.Scene(m).export(tmp_path / "again.glb")
    m.export(tmp_path / "again.ply")
    (back,) = trimesh.load(tmp_path / "again.glb", process=False).geometry.values()
    assert np.array_equal(back.visual.vertex_attributes["color"], m.visual.vertex_attributes["color"])
    assert np.array_equal(back.vertex_attributes["_FHC"], m.vertex_attributes["_FHC"])
    assert np.array_equal(back.visual.uv, m.visual.uv)
    assert np.array_equal(back.vertices, m.vertices) and np.array_equal(back.faces, m.faces)


def test_the_docs_snippets_read_fhc(softex, tmp_path):
    """docs/exports.md's trimesh lines: `f h c` of a PLY (trimesh keeps unknown properties in
    metadata["_ply_raw"]) and `_FHC` of a GLB are the same <f,h,c>, and the GLB's UVs show (f, h)."""
    import trimesh

    ply, glb = tmp_path / "d.ply", tmp_path / "d.glb"
    softex.mesh(EXAMPLES / "droplets.toml", ply, "--cell", CELL)
    softex.mesh(EXAMPLES / "droplets.toml", glb, "--cell", CELL)
    # -- the snippet
    m = trimesh.load(ply, process=False)
    v = m.metadata["_ply_raw"]["vertex"]["data"]
    fhc_ply = np.column_stack([v["f"], v["h"], v["c"]])  # (V, 3) float32, in vertex order
    g = trimesh.load(glb, process=False, force="mesh")
    fhc_glb = g.vertex_attributes["_FHC"]  # (V, 3) float32, exact
    uv = g.visual.uv  # (f, h): trimesh flips glTF's V back
    # --
    assert fhc_ply.dtype == np.float32 and fhc_ply.shape == (len(m.vertices), 3)
    order_ply, order_glb = np.lexsort(m.vertices.T[::-1]), np.lexsort(g.vertices.T[::-1])
    np.testing.assert_array_equal(fhc_ply[order_ply], fhc_glb[order_glb])
    np.testing.assert_allclose(uv, fhc_glb[:, :2], rtol=0, atol=2.5e-7 * max(1, np.abs(fhc_glb).max()))


def test_empty_mesh(softex, gltf_validator, tmp_path):
    scene = tmp_path / "weak.toml"
    scene.write_text("magic = 0.5\n\n[[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\nstrength = 0.4\n")
    for ext in FORMATS:
        out = tmp_path / f"empty.{ext}"
        extra = ["--ascii"] if ext == "ascii.ply" else []
        counts, err = softex.mesh(scene, out, *extra)
        assert "warning: the mesh is empty" in err
        assert counts["vertices"] == 0 and counts["triangles"] == 0
        got = read(out, ext)
        assert len(got["positions"]) == 0 and len(got["triangles"]) == 0
    report = gltf_validator(tmp_path / "empty.glb")
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"]
