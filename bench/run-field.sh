#!/usr/bin/env bash
# Field-evaluation benchmark: softex vs numpy, side by side, in one run.
# Makes bench/.venv (numpy) if missing, builds the release binary, runs bench/field.py,
# which writes the "## Field evaluation" section of BENCHMARKS.md (raw JSON: bench/out/).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
venv="$here/.venv"

if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import numpy' 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check numpy
fi

(cd "$root" && cargo build --release --quiet -p softex-bench)

exec "$venv/bin/python" "$here/field.py" "$@"
