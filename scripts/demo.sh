#!/bin/sh
# Quick start, command 1: install dependencies, build the tool, and run the main job
# on a shipped example: bake the hybrid bar (a rubber bar with a rigid handle), run
# its scene headless and draw a short PNG sequence with the Vulkan renderer (lavapipe
# when there is no GPU), then print the timing table (the paper's models, FPS per
# backend, docs/PERF.md).
# Build folder: $HM_BUILD_DIR (default build/, shared with test.sh: every option is named
# in scripts/configure.sh, so the order the two run in does not matter).
# HM_SKIP_DEPS=1 skips install-deps.sh; HM_CONFIGURE_ONLY=1 stops after configuring
# (tests/scripts/check_script_configure.sh).
set -eu
cd "$(dirname "$0")/.."
B="${HM_BUILD_DIR:-build}"
export HM_BUILD_DIR="$B"
[ "${HM_SKIP_DEPS:-0}" = "1" ] || ./scripts/install-deps.sh
./scripts/configure.sh demo
[ "${HM_CONFIGURE_ONLY:-0}" = "1" ] && exit 0
cmake --build "$B" -j"$(nproc)" --target hybridmodal_cli
mkdir -p out
"$B"/hybridmodal bake scenes/bar_hybrid.json -o out/bar_hybrid.hmodel
"$B"/hybridmodal render scenes/bar_hybrid.json --model out/bar_hybrid.hmodel --frames 200 --every 20 \
  --png-dir out/bar_hybrid > out/bar_hybrid_render.json
echo "wrote out/bar_hybrid/frame_0000.png ... frame_0200.png (per-stage timings: out/bar_hybrid_render.json)"
"$B"/hybridmodal bench --frames 100
