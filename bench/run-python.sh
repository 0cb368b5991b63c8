#!/usr/bin/env bash
# Python package benchmark: `softex` (crates/softex-py) vs the same work by the core in Rust,
# and vs numpy, side by side, in one run. Makes bench/.venv (numpy) if missing, installs the
# package into it as the README does (`pip install ./crates/softex-py`: a release abi3 wheel;
# cargo rebuilds only what changed), builds the Rust side, runs bench/python.py, which writes
# the "## Python package" section of BENCHMARKS.md (raw JSON: bench/out/python/).
# BENCH_SMOKE=1: a quick check of the script (see bench/python.py).
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
need_venv numpy
(cd "$root" && "$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps \
    ./crates/softex-py)
build softex-bench
exec "$venv/bin/python" "$here/python.py" "$@"
