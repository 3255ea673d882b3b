#!/bin/sh
# Renders every shipped scene (scenes/*.json) to a strip of 4 frames in docs/img/
# (320x180 each, lavapipe or a GPU). Needs a built tool: ./build/hybridmodal.
# usage: scripts/gallery.sh [FRAMES (default 120)]
set -eu
cd "$(dirname "$0")/.."
frames=${1:-120}
every=$((frames / 3))
tmp=$(mktemp -d)
mkdir -p docs/img
for s in scenes/*.json; do
  name=$(basename "$s" .json)
  ./build/hybridmodal render "$s" --frames "$frames" --every "$every" --width 320 --height 180 \
    --png-dir "$tmp/$name" > "$tmp/$name.json"
  /usr/bin/python3 scripts/png_strip.py "docs/img/$name.png" "$tmp/$name"/frame_*.png
  echo "docs/img/$name.png"
done
rm -rf "$tmp"
