#!/bin/sh
# Quick start, command 1: install dependencies, build, and run the main job on a
# shipped example (bake the shipped bar cantilever scene and print its modes).
set -eu
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DHM_BUILD_TESTS=OFF >/dev/null
cmake --build build -j"$(nproc)" --target hybridmodal_cli
mkdir -p out
./build/hybridmodal bake scenes/bar_cantilever.json -o out/bar_cantilever.hmodel
./build/hybridmodal info out/bar_cantilever.hmodel
./build/hybridmodal simulate scenes/bar_cantilever.json --model out/bar_cantilever.hmodel --frames 200
