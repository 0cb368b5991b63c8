#!/usr/bin/env bash
# Polygonizer benchmark: softex vs scikit-image, VTK Flying Edges and PyMCubes, side by side,
# in one run. Makes bench/.venv (numpy) if missing, installs the pinned peers into it if
# missing, builds the release binary, runs bench/mesh.py, which writes the "## Polygonizer"
# section of BENCHMARKS.md (raw JSON: bench/out/).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
venv="$here/.venv"
peers=(scikit-image==0.26.0 vtk==9.7.2 PyMCubes==0.1.6)

if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import numpy' 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check numpy
fi
if ! "$venv/bin/python" - "${peers[@]}" <<'PY' 2>/dev/null; then
import sys
from importlib.metadata import version
sys.exit(any(version(n) != v for n, v in (p.split("==") for p in sys.argv[1:])))
PY
    "$venv/bin/pip" install --quiet --disable-pip-version-check "${peers[@]}"
fi

(cd "$root" && cargo build --release --quiet -p softex-bench)

exec "$venv/bin/python" "$here/mesh.py" "$@"
