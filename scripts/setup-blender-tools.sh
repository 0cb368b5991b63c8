#!/usr/bin/env bash
# Install what tests/blender needs; safe to run again (a second run only checks).
#
#   .venv-blender/                  Python 3.11 venv with tests/blender/requirements.txt: bpy
#                                   5.0.1 (Blender as a Python module, from PyPI, ~370 MB; it pins
#                                   numpy < 2, so it cannot share .venv-test/), pytest, maturin
#   blender/dist/softex_blender-*.zip   the extension, with the softex wheel it bundles
#                                   (scripts/build-blender-addon.sh; the wheel is rebuilt only
#                                   when the Rust or package sources change)
#
# Needs python3.11 (bpy 5.0 wheels exist for CPython 3.11 only) with the venv module, and PyPI.
# The softex package is deliberately NOT installed into the venv: the tests install the
# extension into a scratch Blender user folder and import softex from the wheel it bundles.
# Then: .venv-blender/bin/pytest -q tests/blender
set -euo pipefail
cd "$(dirname "$0")/.."

REQUIREMENTS=tests/blender/requirements.txt
VENV=.venv-blender

python="$(command -v python3.11 || true)"
if [ -z "$python" ] && python3 -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
    python="$(command -v python3)"
fi
[ -n "$python" ] || { echo "setup-blender-tools: bpy 5.0.1 needs Python 3.11 (python3.11 or python3)" >&2; exit 1; }

if ! "$VENV/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
    rm -rf "$VENV"
    "$python" -m venv "$VENV"
fi
wanted="$(grep -Ev '^\s*(#|$)' "$REQUIREMENTS" | tr 'A-Z' 'a-z' | sort)"
installed="$("$VENV/bin/python" -m pip freeze --disable-pip-version-check 2>/dev/null | tr 'A-Z' 'a-z' | sort)"
if [ "$wanted" != "$installed" ]; then
    "$VENV/bin/python" -m pip install --disable-pip-version-check --quiet -r "$REQUIREMENTS"
fi

bash scripts/build-blender-addon.sh >/dev/null
echo "setup-blender-tools: ok ($("$VENV/bin/python" --version); bpy $("$VENV/bin/python" -c 'import bpy; print(bpy.app.version_string)' 2>/dev/null); $(ls blender/dist/softex_blender-*.zip))"
