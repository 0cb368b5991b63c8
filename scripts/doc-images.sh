#!/usr/bin/env bash
# Regenerate the pictures of the README and docs/ with one command:
#   docs/images/gallery/ID.png    the gallery's strips (softex gallery --no-video --size 240x180)
#   docs/images/tutorial/stepN.png the six tutorial steps, examples/tutorial/0N-*.toml, 320x240
#                                  (steps 5 and 6 are animations: shown at t = 2 s)
#   docs/images/studio.png         softex studio in Chromium, taken by tests/web's screenshot
#                                  test (after scripts/setup-web-tools.sh and build-web.sh)
# Usage: bash scripts/doc-images.sh
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --release --locked -p softex-cli
softex=target/release/softex

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

"$softex" gallery --no-video --size 240x180 -o "$tmp/gallery"
mkdir -p docs/images/gallery
cp "$tmp"/gallery/*.png docs/images/gallery/

mkdir -p docs/images/tutorial
for scene in examples/tutorial/0[1-6]-*.toml; do
    n=$(basename "$scene" | cut -c2)
    time=0
    if [ "$n" -ge 5 ]; then time=2; fi
    "$softex" render "$scene" -o "docs/images/tutorial/step$n.png" --size 320x240 --time "$time"
done

bash scripts/setup-web-tools.sh
bash scripts/build-web.sh
SOFTEX_DOC_SCREENSHOTS=1 .venv-web/bin/pytest -q tests/web -k screenshot

du -ch docs/images/gallery/*.png docs/images/tutorial/step*.png docs/images/studio.png | tail -1
