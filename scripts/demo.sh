#!/bin/sh
# Quick start, command 1: install dependencies, build the tool, and run the main job
# on a shipped example: bake the hybrid bar (a rubber bar with a rigid handle), run
# its scene headless and draw a short PNG sequence with the Vulkan renderer (lavapipe
# when there is no GPU), then print the timing table (the paper's models, FPS per
# backend, docs/PERF.md).
set -eu
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DHM_BUILD_TESTS=OFF >/dev/null
cmake --build build -j"$(nproc)" --target hybridmodal_cli
mkdir -p out
./build/hybridmodal bake scenes/bar_hybrid.json -o out/bar_hybrid.hmodel
./build/hybridmodal render scenes/bar_hybrid.json --model out/bar_hybrid.hmodel --frames 200 --every 20 \
  --png-dir out/bar_hybrid > out/bar_hybrid_render.json
echo "wrote out/bar_hybrid/frame_0000.png ... frame_0200.png (per-stage timings: out/bar_hybrid_render.json)"
./build/hybridmodal bench --frames 100
