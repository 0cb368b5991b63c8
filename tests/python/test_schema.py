"""`softex schema` checked by an independent JSON Schema validator (python-jsonschema):
every example scene and the built-in default scene validate, and typical mistakes don't."""

import json
import tomllib

import jsonschema
import pytest

from conftest import EXAMPLES, REPO


@pytest.fixture(scope="module")
def validator(softex):
    schema = json.loads(softex.run("schema").stdout)
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def scenes():
    for path in sorted(EXAMPLES.rglob("*.toml")) + sorted(EXAMPLES.rglob("*.json")):
        yield path
    yield REPO / "crates" / "softex" / "src" / "spec" / "default.toml"


def load(path):
    if path.suffix == ".json":
        return json.loads(path.read_text())
    return tomllib.loads(path.read_text())


@pytest.mark.parametrize("path", list(scenes()), ids=lambda p: p.name)
def test_every_shipped_scene_validates(validator, path):
    errors = [e.message for e in validator.iter_errors(load(path))]
    assert errors == [], f"{path}: {errors}"


@pytest.mark.parametrize(
    "mistake",
    [
        {"key": [{"position": [0, 0, 0], "raduis": 1}]},
        {"key": [{"position": [0, 0, 0], "radius": -1}]},
        # The numeric-range rule (docs/limits.md): magnitudes up to 1e30, positive ones from 1e-30.
        {"key": [{"position": [0, 0, 0], "radius": 1e160}]},
        {"key": [{"position": [0, 0, 0], "radius": 1e-31}]},
        {"key": [{"position": [1e308, 0, 0], "radius": 1}]},
        {"key": [{"position": [0, 0, 0], "radius": 1, "axes": [1e300, 1, 1]}]},
        {"key": [{"position": [0, 0], "radius": 1}]},
        {"key": []},
        {"kernel": "wyvil", "key": [{"position": [0, 0, 0], "radius": 1}]},
        {"magik": 0.5, "key": [{"position": [0, 0, 0], "radius": 1}]},
    ],
)
def test_the_schema_rejects_what_softex_rejects(validator, softex, tmp_path, mistake):
    assert not validator.is_valid(mistake)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(mistake))
    r = softex.run("check", f, check=False)
    assert r.returncode == 1, r.stderr
