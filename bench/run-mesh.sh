#!/usr/bin/env bash
# Polygonizer benchmark: softex vs scikit-image, VTK Flying Edges and PyMCubes, side by side,
# in one run. Makes bench/.venv (numpy) if missing, installs the pinned peers into it if
# missing, builds the release binary, runs bench/mesh.py, which writes the "## Polygonizer"
# section of BENCHMARKS.md (raw JSON: bench/out/).
# BENCH_SMOKE=1: a quick check of the script (see bench/mesh.py).
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
need_venv numpy scikit-image==0.26.0 vtk==9.7.2 PyMCubes==0.1.6
build softex-bench
exec "$venv/bin/python" "$here/mesh.py" "$@"
