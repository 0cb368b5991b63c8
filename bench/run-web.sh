#!/usr/bin/env bash
# Studio benchmark: edit → mesh in softex studio, in headless Chromium, for the default scene and
# the renderer benchmark's 200-key scene. Builds web/dist (scripts/build-web.sh), the browser
# test tools (scripts/setup-web-tools.sh: chromium, .venv-web) and the release CLI (the native
# comparison), then runs bench/web.py, which writes the "## Studio" section of BENCHMARKS.md.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/setup-web-tools.sh
bash scripts/build-web.sh
cargo build --release --locked --quiet -p softex-cli
exec .venv-web/bin/python bench/web.py "$@"
