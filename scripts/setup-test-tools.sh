#!/usr/bin/env bash
# Install what the tests need beyond Rust; safe to run again.
#
#   ffmpeg, ffprobe              softex animate's video output and its tests (apt, only if missing)
#   oiiotool                     OpenImageIO's reader of the EXR AOVs (apt openimageio-tools, if missing)
#   .venv-test/                  Python venv with tests/python/requirements.txt (every package pinned)
#                                and the softex package (crates/softex-py, `pip install`ed: one release
#                                build of the extension, redone only when its inputs change)
#   tests/python/node_modules/   the Khronos glTF validator (npm package gltf-validator, pinned below)
#
# Needs python3 (>= 3.11, with the venv module), node and npm on PATH, PyPI and the npm
# registry reachable, and, where ffmpeg is missing, apt-get with Debian's packages (as root, or
# with sudo). A second run only checks that everything is there.
# Then: .venv-test/bin/pytest -q tests/python   (see tests/python/README.md)
set -euo pipefail
cd "$(dirname "$0")/.."

REQUIREMENTS=tests/python/requirements.txt
GLTF_VALIDATOR_VERSION=2.0.0-dev.3.10
NODE_DIR=tests/python
VENV=.venv-test

for tool in python3 node npm; do
    command -v "$tool" >/dev/null || { echo "setup-test-tools: $tool is not on PATH" >&2; exit 1; }
done

# ffmpeg (with libx264 and libvpx-vp9, which Debian's build has) writes softex animate's .mp4 and
# .webm; ffprobe reads them back in crates/softex-cli/tests/animate_cli.rs. oiiotool
# (OpenImageIO, Debian's openimageio-tools) reads the EXR AOVs back in tests/python/test_exr.py.
apt_missing=()
if ! command -v ffmpeg >/dev/null || ! command -v ffprobe >/dev/null; then apt_missing+=(ffmpeg); fi
if ! command -v oiiotool >/dev/null; then apt_missing+=(openimageio-tools); fi
if [ "${#apt_missing[@]}" -gt 0 ]; then
    command -v apt-get >/dev/null || {
        echo "setup-test-tools: ${apt_missing[*]} not installed and there is no apt-get: install them" >&2
        exit 1
    }
    sudo=()
    if [ "$(id -u)" -ne 0 ]; then sudo=(sudo); fi
    "${sudo[@]}" apt-get update -qq
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        "${apt_missing[@]}" >/dev/null
fi

if ! "$VENV/bin/python" -c 'import sys' 2>/dev/null; then
    rm -rf "$VENV"
    python3 -m venv "$VENV"
fi
# Install only when `pip freeze` (less softex itself) differs from the pins.
wanted="$(grep -Ev '^\s*(#|$)' "$REQUIREMENTS" | tr 'A-Z' 'a-z' | sort)"
installed="$("$VENV/bin/python" -m pip freeze --disable-pip-version-check 2>/dev/null | tr 'A-Z' 'a-z' \
    | { grep -Ev '^softex( |=|$)' || true; } | sort)"
if [ "$wanted" != "$installed" ]; then
    "$VENV/bin/python" -m pip install --disable-pip-version-check --quiet -r "$REQUIREMENTS"
fi

# The Python package, exactly as the README installs it (`pip install ./crates/softex-py`: maturin,
# the PEP 517 backend, builds a release abi3 wheel), with the pinned maturin of the venv rather
# than a fresh download, and Cargo.lock as it is. Rebuilt only when what goes into it changed:
# the key is a hash of the Rust sources of the three crates, the manifests, the lock file and
# the package's Python files, kept in the venv.
package_key="$(
    {
        find crates/softex/src crates/softex-cli/src crates/softex-py/src crates/softex-py/python -type f \
            ! -name '*.pyc' -print0 | sort -z | xargs -0 sha256sum
        sha256sum Cargo.toml Cargo.lock crates/softex/Cargo.toml crates/softex-cli/Cargo.toml \
            crates/softex-py/Cargo.toml crates/softex-py/pyproject.toml crates/softex-py/README.md
    } | sha256sum | cut -d' ' -f1
)"
package_stamp="$VENV/softex-package.sha256"
if [ "$(cat "$package_stamp" 2>/dev/null)" != "$package_key" ] \
    || ! "$VENV/bin/python" -c 'import softex' 2>/dev/null; then
    started=$SECONDS
    # (maturin's PEP 517 hooks run `maturin` from the PATH: the venv's.)
    PATH="$PWD/$VENV/bin:$PATH" MATURIN_PEP517_ARGS="--locked" "$VENV/bin/python" -m pip install --disable-pip-version-check --quiet \
        --no-build-isolation --no-deps --force-reinstall ./crates/softex-py
    echo "$package_key" >"$package_stamp"
    echo "setup-test-tools: built and installed the softex package in $((SECONDS - started)) s"
fi

have="$(node -e 'try { console.log(require(process.argv[1]).version) } catch (e) {}' \
    "$PWD/$NODE_DIR/node_modules/gltf-validator/package.json")"
if [ "$have" != "$GLTF_VALIDATOR_VERSION" ]; then
    # --no-save with --prefix: npm writes no package.json or lock file into the repository.
    npm install --silent --no-audit --no-fund --no-save --prefix "$NODE_DIR" \
        "gltf-validator@$GLTF_VALIDATOR_VERSION"
fi

echo "setup-test-tools: ok ($("$VENV/bin/python" --version); $(grep -Ec '^[A-Za-z]' "$REQUIREMENTS") Python packages; softex $("$VENV/bin/python" -c 'import softex; print(softex.__version__)'); gltf-validator $GLTF_VALIDATOR_VERSION; $(ffmpeg -version | head -n 1 | cut -d' ' -f1-3))"
