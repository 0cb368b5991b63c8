#!/usr/bin/env bash
# Ray-tracer benchmark: `softex render --renderer raytrace` vs POV-Ray 3.7 on the same blob
# scenes, at one sample per pixel and antialiased, in one run. Installs POV-Ray (Debian's
# `povray` package, with apt) if missing, makes bench/.venv (numpy, Pillow) if missing, builds
# the release CLI, runs bench/raytrace.py, which writes the "## Ray tracer" section of
# BENCHMARKS.md (raw JSON, scenes and images: bench/out/raytrace/).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
venv="$here/.venv"

if ! command -v povray >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update
    apt-get install -y povray
fi

if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c 'import numpy, PIL' 2>/dev/null; then
    "$venv/bin/pip" install --quiet --disable-pip-version-check numpy pillow
fi

(cd "$root" && cargo build --release --quiet -p softex-cli)

exec "$venv/bin/python" "$here/raytrace.py" "$@"
