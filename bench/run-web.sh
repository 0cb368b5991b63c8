#!/usr/bin/env bash
# Studio benchmark: edit → mesh in softex studio, in headless Chromium, for the default scene and
# the renderer benchmark's 200-key scene, with `softex mesh` on the same cell beside it.
# Installs the browser test tools (scripts/setup-web-tools.sh: Debian's chromium, .venv-web/
# with Playwright), builds web/dist/ (scripts/build-web.sh) and the release CLI, then runs
# bench/web.py, which writes the "## Studio (edit → mesh in Chromium)" section of
# BENCHMARKS.md (raw results: bench/out/web/).
# BENCH_SMOKE=1: a quick check of the script (see bench/web.py).
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
bash "$root/scripts/setup-web-tools.sh"
bash "$root/scripts/build-web.sh"
build softex-cli
exec "$root/.venv-web/bin/python" "$here/web.py" "$@"
