#!/usr/bin/env bash
# Renderer benchmark: `softex render` vs POV-Ray 3.7 on the same blob scenes, in one run.
# Installs POV-Ray (Debian's `povray` package, with apt) if missing, makes bench/.venv (numpy,
# Pillow) if missing, builds the release CLI, runs bench/render.py, which writes the
# "## Renderer" section of BENCHMARKS.md (raw JSON, scenes and images: bench/out/render/;
# the side-by-side picture: docs/images/bench/).
# BENCH_SMOKE=1: a quick check of the script (see bench/render.py).
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
need_povray
need_venv numpy pillow
build softex-cli
exec "$venv/bin/python" "$here/render.py" "$@"
