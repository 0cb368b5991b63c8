#!/usr/bin/env bash
# Render farm benchmark: softex.farm.render_animation on a Dask LocalCluster (2 workers × 1
# thread) against one `softex animate` with 2 threads, the same 48 frames, side by side in one
# run. Makes bench/.venv (numpy, dask, distributed at the versions tests/python pins) if
# missing, installs the package into it as the README does (`pip install ./crates/softex-py`),
# builds the release binary, runs bench/farm.py, which writes the "## Render farm (Dask)"
# section of BENCHMARKS.md (raw JSON: bench/out/farm/).
# BENCH_SMOKE=1: a quick check of the script (see bench/farm.py).
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
need_venv numpy dask==2026.8.0 distributed==2026.8.0
(cd "$root" && "$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps \
    ./crates/softex-py)
build softex-cli
exec "$venv/bin/python" "$here/farm.py" "$@"
