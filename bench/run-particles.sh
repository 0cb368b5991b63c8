#!/usr/bin/env bash
# Particle meshing benchmark: `softex mesh` on a `[[particles]]` scene against splashsurf
# 0.14.1, side by side, in one run, on generated particle sets (a uniform slab and a splash:
# a dense pool and a sparse spray) at 10⁴ and 10⁵ particles (BENCH_SIZES to change, e.g.
# "10000 100000 1000000"). Installs splashsurf with `cargo install --locked` into
# bench/.splashsurf (git-ignored; it compiles for many minutes, once) if missing, builds the
# release binary, runs bench/particles.py, which prints a Markdown table (and writes it with
# the raw figures to bench/out/particles.md and .json).
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
splashsurf="$here/.splashsurf/bin/splashsurf"
if [ ! -x "$splashsurf" ]; then
    nice cargo install splashsurf --version 0.14.1 --locked --root "$here/.splashsurf"
fi
build softex-cli
exec python3 "$here/particles.py" --softex "$root/target/release/softex" --splashsurf "$splashsurf" "$@"
