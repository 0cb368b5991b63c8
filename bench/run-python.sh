#!/usr/bin/env bash
# Python package benchmark: `softex` (crates/softex-py) vs the same work in Rust, and vs numpy, in
# one run. Makes bench/.venv (numpy) if missing, installs the package into it as the README does
# (`pip install ./crates/softex-py`: a release wheel), builds the Rust side, runs
# bench/python.py, which writes the "## Python package" section of BENCHMARKS.md (raw JSON:
# bench/out/python/).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
venv="$here/.venv"

if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import numpy' 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check numpy
fi
(cd "$root" && "$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps \
    ./crates/softex-py)
(cd "$root" && cargo build --release --quiet -p softex-bench --bin python-baseline)

exec "$venv/bin/python" "$here/python.py" "$@"
