#!/usr/bin/env bash
# Regenerate the pictures of the README and docs/ with one command:
#   docs/images/gallery/ID.png    the gallery's strips (softex gallery --no-video --size 240x180)
#   docs/images/tutorial/stepN.png the six tutorial steps, examples/tutorial/0N-*.toml, 320x240
#                                  (steps 5 and 6 are animations: shown at t = 2 s)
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

du -ch docs/images/gallery/*.png docs/images/tutorial/step*.png | tail -1
