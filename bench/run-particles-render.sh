#!/usr/bin/env bash
# Rendering particle frames (issue 17's render targets), side by side in one run: `softex render`
# at 1280x720 of a 10^5-particle frame against `softex mesh` of it, and the ray tracer against
# POV-Ray's blob on the 2*10^4-particle slab. Installs POV-Ray (Debian's package) and makes
# bench/.venv (numpy, Pillow) if missing, builds the release CLI, runs
# bench/particles_render.py (tables and raw figures: bench/out/particles-render/).
# PARTICLES_RENDER_REPS: runs per measurement (median; default 3). --part raster|raytrace.
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
need_povray
need_venv numpy pillow
build softex-cli
exec "$venv/bin/python" "$here/particles_render.py" --softex "$root/target/release/softex" "$@"
