"""The writers on hand-built meshes (an octahedron, a coloured icosphere, an empty mesh), read back
by independent readers and compared with the exact values the Rust side wrote (JSON)."""

import json

import numpy as np
import pytest

import readers

MESHES = ["octahedron", "octahedron-colored", "icosphere-colored", "empty"]
FILES = ["ply", "ascii.ply", "obj", "glb"]


def expected(fixtures, name):
    e = json.loads((fixtures / f"{name}.json").read_text())
    out = {k: np.array(e[k], dtype=np.float32).reshape(-1, 3) for k in ("positions", "normals", "fhc")}
    out["triangles"] = np.array(e["triangles"], dtype=np.int64).reshape(-1, 3)
    out["colors"] = None if e["colors"] is None else np.array(e["colors"], dtype=np.uint8)
    return out


def read(path, ext):
    if ext.endswith("ply"):
        return readers.read_ply(path)
    if ext == "obj":
        return readers.read_obj(path)
    return readers.read_glb(path)


@pytest.mark.parametrize("ext", FILES)
@pytest.mark.parametrize("name", MESHES)
def test_reads_back_exactly(export_fixtures, name, ext):
    want = expected(export_fixtures, name)
    got = read(export_fixtures / f"{name}.{ext}", ext)
    for k in ("positions", "normals", "fhc"):
        assert got[k].shape == want[k].shape, k
        assert np.array_equal(got[k], want[k]), f"{k} differs"
    assert np.array_equal(got["triangles"], want["triangles"])
    if name == "empty":
        return
    if want["colors"] is None:
        assert got["colors"] is None
    elif ext == "glb":
        assert np.array_equal(got["colors"], readers.srgb_to_linear_bytes(want["colors"]))
    else:
        assert np.array_equal(got["colors"], want["colors"])


@pytest.mark.parametrize("name", ["octahedron", "icosphere-colored"])
def test_ply_encodings(export_fixtures, name):
    assert readers.read_ply(export_fixtures / f"{name}.ply")["format"] == "binary_little_endian"
    assert readers.read_ply(export_fixtures / f"{name}.ascii.ply")["format"] == "ascii"


@pytest.mark.parametrize("ext", FILES)
@pytest.mark.parametrize("name", ["octahedron", "icosphere-colored"])
def test_closed_and_outward(export_fixtures, name, ext):
    """trimesh (no merging) sees a watertight, consistently wound mesh with positive volume: the
    triangles are counter-clockwise from outside and the vertices shared."""
    path = export_fixtures / f"{name}.{ext}"
    if ext.endswith("ply"):
        m = readers.trimesh_ply(path)
    else:
        m = read(path, ext)["trimesh"]
    assert m.is_watertight and m.is_winding_consistent
    assert m.volume > 0
    # Normals agree with the faces' orientation.
    assert (np.einsum("ij,ij->i", m.vertex_normals[m.faces[:, 0]], m.face_normals) > 0).all()


@pytest.mark.parametrize("name", MESHES)
def test_glb_passes_khronos_validator(export_fixtures, gltf_validator, name):
    report = gltf_validator(export_fixtures / f"{name}.glb")
    assert report["numErrors"] == 0, report["messages"]
    assert report["numWarnings"] == 0, report["messages"]
    if name != "empty":
        info = report["info"]
        assert info["drawCallCount"] == 1 and info["totalTriangleCount"] > 0, info


def test_glb_layout(export_fixtures):
    doc = readers.glb_json(export_fixtures / "icosphere-colored.glb")
    prim = doc["meshes"][0]["primitives"][0]
    acc = doc["accessors"]
    attrs = prim["attributes"]
    assert set(attrs) == {"POSITION", "NORMAL", "_FHC", "TEXCOORD_0", "COLOR_0"}
    kinds = {k: (acc[i]["componentType"], acc[i]["type"]) for k, i in attrs.items()}
    assert kinds == {
        "POSITION": (5126, "VEC3"),
        "NORMAL": (5126, "VEC3"),
        "_FHC": (5126, "VEC3"),
        "TEXCOORD_0": (5126, "VEC2"),
        "COLOR_0": (5121, "VEC4"),
    }
    assert acc[attrs["COLOR_0"]]["normalized"] is True
    assert "normalized" not in acc[attrs["TEXCOORD_0"]]
    assert "min" in acc[attrs["POSITION"]] and "max" in acc[attrs["POSITION"]]
    assert (acc[prim["indices"]]["componentType"], acc[prim["indices"]]["type"]) == (5125, "SCALAR")
    assert "pbrMetallicRoughness" in doc["materials"][prim["material"]]
    assert doc["asset"]["generator"].startswith("softex ")
