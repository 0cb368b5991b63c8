#!/usr/bin/env bash
# Animation benchmark (issue 24): `softex animate` vs POV-Ray 3.7's animation loop, per frame.
# Installs POV-Ray (Debian's `povray` package, with apt) if missing, makes bench/.venv (numpy,
# Pillow) if missing, builds the release CLI, runs bench/anim.py, which prints the table of
# the "## Animation" section of BENCHMARKS.md (raw JSON, scenes and frames: bench/out/anim/).
# BENCH_SMOKE=1: the 20-key scene only, a quick check of the script.
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
need_povray
need_venv numpy pillow
build softex-cli
exec "$venv/bin/python" "$here/anim.py" "$@"
