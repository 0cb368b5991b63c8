"""Shared fixtures for the independent-reader tests of softex's mesh exports.

The `softex` binary: $SOFTEX_BIN if set, otherwise built (or found up to date) with
`cargo build --locked --profile test -p softex-cli --bin softex`, i.e. the same
target/debug/softex that `cargo test` builds. The Khronos glTF validator: the npm package that
scripts/setup-test-tools.sh installs into tests/python/node_modules. A missing tool is an error,
never a skip.
"""

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

# What the tests need beyond the standard library, checked before anything imports it: a missing
# one fails the run at once with how to install it (never a skip, never a bare ImportError).
_MODULES = ["numpy", "plyfile", "trimesh", "PIL", "jsonschema", "nbformat", "nbclient", "softex"]
_missing = [m for m in _MODULES if importlib.util.find_spec(m) is None]
_missing += [t for t in ["node"] if shutil.which(t) is None]
if _missing:
    raise pytest.UsageError(
        f"tests/python needs {', '.join(_missing)}, which this Python ({sys.executable}) or PATH lacks: "
        "run `bash scripts/setup-test-tools.sh`, then `.venv-test/bin/pytest -q tests/python`"
    )

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
EXAMPLES = REPO / "examples"


def pytest_sessionfinish(session, exitstatus):
    # A run that collected nothing, or skipped a test, did not test everything: make it fail.
    # (pytest itself already exits 5 when it collects nothing.)
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = len(reporter.stats.get("skipped", [])) if reporter else 0
    if exitstatus == 0 and (session.testscollected == 0 or skipped):
        print(f"\nerror: {skipped} test(s) skipped, {session.testscollected} collected; all must run")
        session.exitstatus = 1


@pytest.fixture(scope="session")
def softex_bin():
    env = os.environ.get("SOFTEX_BIN")
    if env:
        path = Path(env)
        assert path.is_file(), f"SOFTEX_BIN={env} is not a file"
        return path
    subprocess.run(
        ["cargo", "build", "--locked", "--quiet", "--profile", "test", "-p", "softex-cli", "--bin", "softex"],
        cwd=REPO,
        check=True,
    )
    path = REPO / "target" / "debug" / "softex"
    assert path.is_file(), f"cargo built no {path}"
    return path


class Softex:
    """Runs the softex binary."""

    def __init__(self, path):
        self.path = path

    def run(self, *args, input=None, check=True):
        r = subprocess.run(
            [str(self.path), *map(str, args)], input=input, capture_output=True, text=True, timeout=600
        )
        if check and r.returncode != 0:
            raise AssertionError(f"softex {' '.join(map(str, args))} exited {r.returncode}:\n{r.stderr}")
        return r

    def mesh(self, scene, out, *extra):
        """`softex mesh [scene] -o out extra... --summary json`; returns the summary's counts
        (vertices, triangles, components) and stderr."""
        args = ["mesh", *([scene] if scene else []), "-o", out, *extra, "--summary", "json"]
        r = self.run(*args)
        lines = r.stdout.strip().splitlines()
        assert len(lines) == 1, f"expected one JSON summary line on stdout, got: {r.stdout!r}"
        summary = json.loads(lines[0])
        assert summary["command"] == "mesh", summary
        counts = {k: summary[k] for k in ("vertices", "triangles", "components")}
        return counts, r.stderr

    def eval(self, scene, points):
        """`softex eval [scene]` at `points` (N×3, float32 or float64): field, gradient, fhc arrays."""
        lines = "".join(f"{float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in np.asarray(points, dtype=np.float64))
        r = self.run("eval", *([scene] if scene else []), input=lines)
        rows = [json.loads(l) for l in r.stdout.splitlines()]
        assert len(rows) == len(points)
        field = np.array([row["field"] for row in rows])
        gradient = np.array([row["gradient"] for row in rows])
        fhc = np.array([row["fhc"] if row["fhc"] is not None else [np.nan] * 3 for row in rows])
        return field, gradient, fhc


@pytest.fixture(scope="session")
def softex(softex_bin):
    return Softex(softex_bin)


@pytest.fixture(scope="session")
def gltf_validator():
    """A function: path → the Khronos validator's report (dict) for that GLB."""
    script = HERE / "validate_gltf.js"
    assert (HERE / "node_modules" / "gltf-validator").is_dir(), (
        "gltf-validator is not installed: run bash scripts/setup-test-tools.sh"
    )

    def validate(path):
        r = subprocess.run(["node", str(script), str(path)], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"validator failed to run: {r.stderr}"
        report = json.loads(r.stdout.strip().splitlines()[-1])
        # Shown with `pytest -s` or on failure.
        print(
            f"gltf-validator {report['validatorVersion']}: {Path(path).name}: {report['numErrors']} errors, "
            f"{report['numWarnings']} warnings, {report['numInfos']} infos, {report['numHints']} hints"
        )
        for m in report["messages"]:
            print(f"  {m['severity']} {m['code']} {m.get('pointer', '')}: {m['message']}")
        return report

    return validate


@pytest.fixture(scope="session")
def export_fixtures(tmp_path_factory):
    """The writers' hand-built test meshes in every format, with the exact values as JSON
    (written by the Rust test `export::fixtures::write_fixture_files`)."""
    out = tmp_path_factory.mktemp("export-fixtures")
    subprocess.run(
        ["cargo", "test", "--locked", "--quiet", "-p", "softex", "--lib", "export::fixtures::write_fixture_files",
         "--", "--exact"],
        cwd=REPO,
        check=True,
        env={**os.environ, "SOFTEX_EXPORT_FIXTURES": str(out)},
        stdout=subprocess.DEVNULL,
    )
    names = sorted(p.stem for p in out.glob("*.json"))
    assert names, f"no fixtures written to {out}"
    return out
