#!/usr/bin/env bash
# Every test softex has: formatting, lints, the Rust test suite, then the independent readers
# (Python plyfile/trimesh and the Khronos glTF validator) on the exported meshes.
# This is the README's test command, and exactly what CI runs (.ci/run).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
bash scripts/setup-test-tools.sh
.venv-test/bin/pytest -q tests/python
