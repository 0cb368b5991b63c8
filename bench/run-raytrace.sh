#!/usr/bin/env bash
# Ray-tracer benchmark: `softex render --renderer raytrace` vs POV-Ray 3.7 on the same blob
# scenes, at one sample per pixel and antialiased, in one run. Installs POV-Ray (Debian's
# `povray` package, with apt) if missing, makes bench/.venv (numpy, Pillow) if missing, builds
# the release CLI, runs bench/raytrace.py, which writes the "## Ray tracer" section of
# BENCHMARKS.md (raw JSON, scenes and images: bench/out/raytrace/).
# BENCH_SMOKE=1: a quick check of the script (see bench/raytrace.py).
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
need_povray
need_venv numpy pillow
build softex-cli
exec "$venv/bin/python" "$here/raytrace.py" "$@"
