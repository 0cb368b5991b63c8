#!/usr/bin/env bash
# Every test softex has: formatting, lints, the Rust test suite, then the independent readers
# (Python plyfile/trimesh and the Khronos glTF validator) on the exported meshes, softex for
# Blender in headless bpy, then softex studio (the core in WebAssembly) in Chromium against the
# native build.
# This is the README's test command, and exactly what CI runs (.ci/run).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings
# The API documentation builds without a warning (broken or private links included).
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked --quiet
# Before the Rust tests: softex animate's video tests need ffmpeg and ffprobe (and fail
# without them; docs/testing.md).
bash scripts/setup-test-tools.sh
# The Rust suite includes the fuzz targets' bounded run (fuzz/tests/smoke.rs, some 40 s;
# docs/fuzzing.md) and the fuzz findings as named tests (crates/softex/tests/fuzz_regressions.rs).
cargo test --workspace --locked
.venv-test/bin/pytest -q tests/python
# softex for Blender: .venv-blender/ (bpy 5.0.1) and the extension's zip with the softex wheel
# (setup-blender-tools.sh; the wheel reuses the release build above), then headless bpy.
bash scripts/setup-blender-tools.sh
.venv-blender/bin/pytest -q tests/blender
# softex studio: chromium and .venv-web/ (setup-web-tools.sh), web/dist/ (build-web.sh), then
# the browser tests, which compare with the target/debug/softex that cargo test built.
bash scripts/setup-web-tools.sh
bash scripts/build-web.sh
.venv-web/bin/pytest -q tests/web
