#!/usr/bin/env bash
# Build softex studio (the browser front end, docs/studio.md) into web/dist/; then open it with
#   python3 -m http.server -d web/dist --bind 127.0.0.1
#
# What it fetches, once, into git-ignored folders (a second run only checks them):
#   the wasm32-unknown-unknown target   rustup target add, if missing
#   .tools/wasm-bindgen-cli-VERSION/    wasm-bindgen-cli of exactly the version Cargo.lock has for
#                                       the wasm-bindgen crate (cargo install; several minutes)
#   web/node_modules/                   npm ci from web/package-lock.json (again when the lock changes)
# and what it writes:
#   target/wasm32-unknown-unknown/release/softex_wasm.wasm   cargo build --release -p softex-wasm
#   web/pkg/                                                 wasm-bindgen --target web
#   web/dist/                                                esbuild bundle, index.html, .wasm, examples
#
# Needs cargo and rustup (stable Rust), node and npm on PATH, and crates.io and the npm registry
# reachable for the first run.
set -euo pipefail
cd "$(dirname "$0")/.."
started=$SECONDS

fail() { echo "build-web: $*" >&2; exit 1; }
for tool in cargo rustup node npm; do
    command -v "$tool" >/dev/null || fail "$tool is not on PATH (install Rust with rustup, and Node.js with npm)"
done

if ! rustup target list --installed | grep -qx wasm32-unknown-unknown; then
    rustup target add wasm32-unknown-unknown
fi

# The CLI must be the version of the crate: wasm-bindgen refuses a mismatch.
version=$(awk '$0 == "name = \"wasm-bindgen\"" { getline; gsub(/"/, "", $3); print $3; exit }' Cargo.lock)
[ -n "$version" ] || fail "no wasm-bindgen in Cargo.lock"
tools=.tools/wasm-bindgen-cli-$version
bindgen=$tools/bin/wasm-bindgen
if [ "$("$bindgen" --version 2>/dev/null)" != "wasm-bindgen $version" ]; then
    echo "build-web: installing wasm-bindgen-cli $version into $tools (once; several minutes)"
    cargo install --quiet --force wasm-bindgen-cli --version "$version" --root "$tools"
fi

# npm ci only when the lock differs from the one node_modules was installed from.
stamp=web/node_modules/.softex-package-lock.json
if ! cmp -s web/package-lock.json "$stamp"; then
    (cd web && npm ci --no-audit --no-fund --loglevel=error)
    cp web/package-lock.json "$stamp"
fi

cargo build --release --locked --quiet --target wasm32-unknown-unknown -p softex-wasm
"$bindgen" --target web --no-typescript --out-dir web/pkg \
    target/wasm32-unknown-unknown/release/softex_wasm.wasm
node web/build.mjs
echo "build-web: web/dist/ ready in $((SECONDS - started)) s; serve it with: python3 -m http.server -d web/dist --bind 127.0.0.1"
