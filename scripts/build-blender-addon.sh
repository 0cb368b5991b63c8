#!/usr/bin/env bash
# Build softex for Blender (blender/softex_blender/) into an installable extension zip:
#
#   bash scripts/build-blender-addon.sh [WHEEL]      (or SOFTEX_WHEEL=WHEEL)
#
# 1. the softex Python package as a release abi3 wheel (WHEEL if given, else built from
#    crates/softex-py by maturin into target/blender-wheel/KEY/, again only when its inputs
#    change: with .venv-test/'s pip and maturin when there, as setup-test-tools.sh builds it);
# 2. the wheel copied into blender/softex_blender/wheels/ (git-ignored);
# 3. the extension staged in blender/dist/stage/ with `wheels` and `platforms` written into its
#    blender_manifest.toml, and packaged by Blender's own `extension build` (bl_pkg's
#    blender_ext.py, taken from the bpy of .venv-blender/ or a `blender` on PATH) into
#    blender/dist/softex_blender-VERSION.zip (git-ignored).
#
# Install the zip: blender --command extension install-file -r user_default -e blender/dist/softex_blender-*.zip
# (or Edit › Preferences › Get Extensions › Install from Disk).
set -euo pipefail
cd "$(dirname "$0")/.."

SRC=blender/softex_blender
DIST=blender/dist
VENV=.venv-blender

wheel="${1:-${SOFTEX_WHEEL:-}}"
if [ -z "$wheel" ]; then
    key="$(
        {
            find crates/softex/src crates/softex-cli/src crates/softex-py/src crates/softex-py/python -type f \
                ! -name '*.pyc' -print0 | sort -z | xargs -0 sha256sum
            sha256sum Cargo.toml Cargo.lock crates/softex/Cargo.toml crates/softex-cli/Cargo.toml \
                crates/softex-py/Cargo.toml crates/softex-py/pyproject.toml crates/softex-py/README.md
        } | sha256sum | cut -c1-16
    )"
    out="target/blender-wheel/$key"
    wheel="$(ls "$out"/softex-*-abi3-*.whl 2>/dev/null | head -n 1 || true)"
    if [ -z "$wheel" ]; then
        rm -rf target/blender-wheel
        if .venv-test/bin/python -c 'import maturin' 2>/dev/null; then
            # Exactly scripts/setup-test-tools.sh's build of the package (the same maturin, the
            # same interpreter, the same flags), so cargo reuses its release build.
            PATH="$PWD/.venv-test/bin:$PATH" MATURIN_PEP517_ARGS="--locked" .venv-test/bin/python -m pip wheel \
                --disable-pip-version-check --quiet --no-build-isolation --no-deps ./crates/softex-py -w "$out" >&2
        else
            maturin="$VENV/bin/maturin"
            [ -x "$maturin" ] || maturin="$(command -v maturin || true)"
            [ -n "$maturin" ] || { echo "build-blender-addon: no maturin (run scripts/setup-blender-tools.sh)" >&2; exit 1; }
            "$maturin" build --release --locked --quiet -m crates/softex-py/Cargo.toml -o "$out" >&2
        fi
        wheel="$(ls "$out"/softex-*-abi3-*.whl | head -n 1)"
    fi
fi
[ -f "$wheel" ] || { echo "build-blender-addon: no wheel at $wheel" >&2; exit 1; }
name="$(basename "$wheel")"

# Blender's platform names for the wheel's platform tag.
case "$name" in
    *linux*x86_64*) platform=linux-x64 ;;  # manylinux_* or, from a local pip build, linux_x86_64
    *linux*aarch64*) platform=linux-arm64 ;;
    *macosx*arm64*) platform=macos-arm64 ;;
    *macosx*x86_64*) platform=macos-x64 ;;
    *win_amd64*) platform=windows-x64 ;;
    *) echo "build-blender-addon: unknown platform in $name" >&2; exit 1 ;;
esac

rm -rf "$SRC/wheels" "$DIST"
mkdir -p "$SRC/wheels" "$DIST/stage"
cp "$wheel" "$SRC/wheels/"
cp -r "$SRC" "$DIST/stage/"
find "$DIST/stage" -name __pycache__ -prune -exec rm -rf {} +
sed -i "s|^# wheels, platforms: added here by scripts/build-blender-addon.sh\$|wheels = [\"./wheels/$name\"]\nplatforms = [\"$platform\"]|" \
    "$DIST/stage/softex_blender/blender_manifest.toml"
grep -q '^wheels = ' "$DIST/stage/softex_blender/blender_manifest.toml"

blender_ext="$(ls "$VENV"/lib/python3*/site-packages/bpy/*/scripts/addons_core/bl_pkg/cli/blender_ext.py 2>/dev/null | head -n 1 || true)"
if [ -n "$blender_ext" ]; then
    "$VENV/bin/python" "$blender_ext" build --source-dir "$DIST/stage/softex_blender" --output-dir "$DIST" >&2
elif command -v blender >/dev/null; then
    blender --factory-startup --command extension build --source-dir "$DIST/stage/softex_blender" --output-dir "$DIST" >&2
else
    echo "build-blender-addon: neither $VENV (scripts/setup-blender-tools.sh) nor blender on PATH" >&2
    exit 1
fi
ls "$DIST"/softex_blender-*.zip
