"""Fixtures for the tests of softex for Blender (blender/softex_blender/) under headless bpy.

Blender runs as the `bpy` module (5.0.1, pinned in requirements.txt) with a scratch user folder
(BLENDER_USER_RESOURCES, set before bpy is imported), into which the session installs the
extension zip that scripts/build-blender-addon.sh made, exactly as a user's *Install from
Disk* does; `softex` is then imported from the wheel the extension bundles (the venv has no
softex of its own). A missing zip is an error, never a skip.
"""

import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
EXAMPLES = REPO / "examples"

_USER = tempfile.mkdtemp(prefix="softex-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = _USER

import bpy  # noqa: E402  (after BLENDER_USER_RESOURCES)

ADDON = "bl_ext.user_default.softex_blender"


def pytest_sessionfinish(session, exitstatus):
    shutil.rmtree(_USER, ignore_errors=True)
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = len(reporter.stats.get("skipped", [])) if reporter else 0
    if exitstatus == 0 and (session.testscollected == 0 or skipped):
        print(f"\nerror: {skipped} test(s) skipped, {session.testscollected} collected; all must run")
        session.exitstatus = 1


def scene_files():
    """Every scene in examples/ (TOML and JSON, the tutorial's steps too)."""
    files = sorted(EXAMPLES.glob("*.toml")) + sorted(EXAMPLES.glob("*.json")) + sorted(EXAMPLES.glob("tutorial/*.toml"))
    assert len(files) > 20
    return files


@pytest.fixture(scope="session")
def addon():
    """The installed, enabled extension module."""
    zips = sorted((REPO / "blender" / "dist").glob("softex_blender-*.zip"))
    assert zips, "no blender/dist/softex_blender-*.zip: run scripts/setup-blender-tools.sh"
    assert "softex" not in sys.modules
    r = bpy.ops.extensions.package_install_files(
        filepath=str(zips[-1]), repo="user_default", enable_on_install=True
    )
    assert r == {"FINISHED"}
    assert ADDON in sys.modules, sorted(m for m in sys.modules if "softex" in m)
    return sys.modules[ADDON]


@pytest.fixture
def blank(addon):
    """An empty Blender scene (objects, meshes, materials, ... of earlier tests removed)."""
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.materials, bpy.data.cameras, bpy.data.lights,
                 bpy.data.collections, bpy.data.images, bpy.data.node_groups):
        for item in list(coll):
            coll.remove(item)
    sc = bpy.context.scene
    sc.frame_start, sc.frame_end = 1, 250
    sc.frame_set(1)
    addon._pending.clear()
    return addon
