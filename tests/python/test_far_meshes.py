"""Issue 18, finding 5: a mesh far from the origin (meshed relative to a local origin) read back
by independent readers: plyfile (double positions), trimesh on OBJ and GLB (the node's
translation), and the Khronos glTF validator, each in world space on the exact surface."""

import numpy as np
import plyfile
import pytest
import trimesh

CENTRE = np.array([1e9, -3.0, 7.0])


@pytest.fixture(scope="module")
def far_scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("far")
    scene = d / "far.toml"
    scene.write_text(f"[[key]]\nposition = [{float(CENTRE[0])!r}, {float(CENTRE[1])!r}, {float(CENTRE[2])!r}]\nradius = 1\n")
    return scene


def on_sphere(xyz, tol):
    """Distances from the key's centre are its lone sphere's radius R/2 (magic 0.5)."""
    d = np.linalg.norm(np.asarray(xyz, dtype=np.float64) - CENTRE, axis=1)
    assert len(d) > 100
    assert np.abs(d - 0.5).max() < tol, np.abs(d - 0.5).max()


def test_far_ply_has_double_world_positions(softex, far_scene, tmp_path):
    out = tmp_path / "far.ply"
    softex.mesh(far_scene, out)
    v = plyfile.PlyData.read(str(out))["vertex"]
    assert v["x"].dtype == np.float64 and v["nx"].dtype == np.float32
    on_sphere(np.column_stack([v["x"], v["y"], v["z"]]), 1e-6)


def test_far_obj_has_world_positions(softex, far_scene, tmp_path):
    out = tmp_path / "far.obj"
    softex.mesh(far_scene, out)
    m = trimesh.load(str(out), process=False)
    on_sphere(m.vertices, 1e-6)


def test_far_glb_carries_the_origin_as_translation(softex, far_scene, gltf_validator, tmp_path):
    out = tmp_path / "far.glb"
    softex.mesh(far_scene, out)
    assert gltf_validator(out)["numErrors"] == 0
    scene = trimesh.load(str(out))
    world = scene.to_geometry()
    assert world.is_watertight
    # glTF positions and translation are float32: the mesh keeps its shape, placed to within
    # half a float32 step of 1e9 (32).
    c = np.asarray(world.vertices, dtype=np.float64)
    assert np.abs(c.mean(axis=0) - CENTRE).max() <= 64
    local = np.asarray(scene.geometry[next(iter(scene.geometry))].vertices, dtype=np.float64)
    r = np.linalg.norm(local - local.mean(axis=0), axis=1)
    assert np.abs(r - 0.5).max() < 0.05
