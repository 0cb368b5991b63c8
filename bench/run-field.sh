#!/usr/bin/env bash
# Field-evaluation benchmark: softex vs numpy, side by side, in one run.
# Makes bench/.venv (numpy) if missing, builds the release binary, runs bench/field.py,
# which writes the "## Field evaluation" section of BENCHMARKS.md (raw JSON: bench/out/).
# BENCH_SMOKE=1: a quick check of the script (see bench/field.py).
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
need_venv numpy
build softex-bench
exec "$venv/bin/python" "$here/field.py" "$@"
