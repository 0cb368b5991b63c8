"""Read softex's mesh exports with independent readers: plyfile and trimesh (and, for the third
`vt` component that trimesh drops, a few lines of OBJ parsing here).

Each reader returns a dict of numpy arrays: positions, normals, fhc (N×3 float32), triangles
(M×3 int64) and colors (N×3 uint8: sRGB for PLY and OBJ; for GLB the linear bytes of COLOR_0,
which `srgb_to_linear_bytes` predicts from the sRGB ones) or None.
"""

from pathlib import Path

import numpy as np
import plyfile
import trimesh

FHC_COMMENT = "f h c are the abstract texture coordinates <f,h,c> of softex (solid-texture space), not UVs"


def _empty():
    return {
        "positions": np.zeros((0, 3), np.float32),
        "normals": np.zeros((0, 3), np.float32),
        "fhc": np.zeros((0, 3), np.float32),
        "triangles": np.zeros((0, 3), np.int64),
        "colors": None,
    }


def read_ply(path):
    """plyfile: every property by name, with the types the format promises."""
    ply = plyfile.PlyData.read(str(path))
    assert any("softex" in c for c in ply.comments), ply.comments
    assert FHC_COMMENT in ply.comments, ply.comments
    v = ply["vertex"]
    names = [p.name for p in v.properties]
    floats = ["x", "y", "z", "nx", "ny", "nz", "f", "h", "c"]
    assert names[:9] == floats, names
    assert all(v.ply_property(n).val_dtype in ("f4", "float", "float32") for n in floats)
    colored = len(names) == 12
    if colored:
        assert names[9:] == ["red", "green", "blue"], names
        assert all(v.ply_property(n).val_dtype in ("u1", "uchar", "uint8") for n in names[9:])
    else:
        assert len(names) == 9, names
    f = ply["face"]
    prop = f.ply_property("vertex_indices")
    assert (prop.len_dtype, prop.val_dtype) in (("u1", "u4"), ("uchar", "uint")), (prop.len_dtype, prop.val_dtype)
    data = v.data
    col = lambda *n: np.stack([data[k] for k in n], axis=-1).astype(np.float32).reshape(-1, 3)
    tris = [np.asarray(t) for t in f.data["vertex_indices"]]
    assert all(len(t) == 3 for t in tris)
    return {
        "positions": col("x", "y", "z"),
        "normals": col("nx", "ny", "nz"),
        "fhc": col("f", "h", "c"),
        "triangles": np.array(tris, dtype=np.int64).reshape(-1, 3),
        "colors": np.stack([data["red"], data["green"], data["blue"]], axis=-1).astype(np.uint8) if colored else None,
        "format": "ascii" if ply.text else {"<": "binary_little_endian", ">": "binary_big_endian"}[ply.byte_order],
    }


def trimesh_ply(path):
    """trimesh's own PLY reader (positions, faces, normals; no merging)."""
    m = trimesh.load(str(path), file_type="ply", process=False)
    return m


def _obj_vt(path):
    """The `vt` lines, all three components (trimesh keeps two)."""
    vts = [l.split()[1:] for l in Path(path).read_text().splitlines() if l.startswith("vt ")]
    assert all(len(t) == 3 for t in vts), "vt with three components"
    return np.array(vts, dtype=np.float64).astype(np.float32).reshape(-1, 3)


def read_obj(path):
    """trimesh for positions, normals, UVs (= f, h), colours and faces; `vt` parsed here for c."""
    text = Path(path).read_text()
    if not any(l.startswith("v ") for l in text.splitlines()):
        return _empty()
    m = trimesh.load(str(path), file_type="obj", process=False, maintain_order=True)
    assert isinstance(m, trimesh.Trimesh), type(m)
    fhc = _obj_vt(path)
    uv = np.asarray(m.visual.uv, dtype=np.float32)
    assert np.array_equal(uv, fhc[:, :2]), "trimesh's UVs are (f, h)"
    # Colours (`v x y z r g b`, 0..1): trimesh drops them when the file has UVs, so read them here.
    vs = [l.split()[1:] for l in text.splitlines() if l.startswith("v ")]
    colors = None
    if len(vs[0]) == 6:
        assert all(len(v) == 6 for v in vs)
        colors = np.round(np.array([v[3:] for v in vs], dtype=np.float64) * 255).astype(np.uint8)
    return {
        "positions": np.asarray(m.vertices, dtype=np.float32),
        "normals": np.asarray(m.vertex_normals, dtype=np.float32),
        "fhc": fhc,
        "triangles": np.asarray(m.faces, dtype=np.int64),
        "colors": colors,
        "trimesh": m,
    }


def srgb_to_linear_bytes(srgb):
    """sRGB bytes as the nearest linear bytes: what the GLB's COLOR_0 (normalized bytes) holds."""
    s = np.asarray(srgb, dtype=np.float64) / 255
    lin = np.where(s <= 0.04045, s / 12.92, np.power((s + 0.055) / 1.055, 2.4))
    return np.round(lin * 255).astype(np.uint8)


def read_glb(path):
    """trimesh's glTF reader: `_FHC` from its vertex_attributes, COLOR_0 (linear RGBA bytes)
    from its visual's vertex attributes; TEXCOORD_0 holds (f, 1 - h), which trimesh flips to
    show (f, h)."""
    scene = trimesh.load(str(path), file_type="glb", process=False)
    geoms = list(scene.geometry.values())
    if not geoms:
        return _empty()
    assert len(geoms) == 1, geoms
    m = geoms[0]
    attrs = m.vertex_attributes
    assert "_FHC" in attrs, list(attrs)
    fhc = np.asarray(attrs["_FHC"], dtype=np.float32)
    visual_attrs = getattr(m.visual, "vertex_attributes", {})
    # trimesh flips V to put the origin at the lower left: uv = 1 - (1 - h) = h, to the
    # float32 rounding of the two subtractions.
    uv = np.asarray(m.visual.uv, dtype=np.float64)
    assert np.array_equal(uv[:, 0].astype(np.float32), fhc[:, 0])
    assert np.allclose(uv[:, 1], fhc[:, 1], rtol=0, atol=2.5e-7 * np.maximum(1, np.abs(fhc[:, 1])))
    colors = None
    if "color" in visual_attrs:
        rgba = np.asarray(visual_attrs["color"])
        assert rgba.dtype == np.uint8 and rgba.shape == (len(fhc), 4), (rgba.dtype, rgba.shape)
        assert (rgba[:, 3] == 255).all()
        colors = rgba[:, :3]
    return {
        "positions": np.asarray(m.vertices, dtype=np.float32),
        "normals": np.asarray(m.vertex_normals, dtype=np.float32),
        "fhc": fhc,
        "triangles": np.asarray(m.faces, dtype=np.int64),
        "colors": colors,
        "trimesh": m,
    }


def glb_json(path):
    """The JSON chunk of a GLB."""
    import json
    import struct

    b = Path(path).read_bytes()
    magic, version, length = struct.unpack_from("<4sII", b, 0)
    assert (magic, version, length) == (b"glTF", 2, len(b))
    json_len, kind = struct.unpack_from("<I4s", b, 12)
    assert kind == b"JSON"
    return json.loads(b[20 : 20 + json_len])
