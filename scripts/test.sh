#!/bin/sh
# Quick start, command 2: install dependencies, build everything, run every test
# (unit/integration tests incl. Vulkan on lavapipe with validation layers, the
# installed-package consumer check, bounded fuzzing, sanitizer build of the tests).
set -eu
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
JOBS="$(nproc)"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$JOBS"
ctest --test-dir build --output-on-failure
# Installed package: find_package(hybridmodal) from a consumer project.
rm -rf build/install build/consumer
cmake --install build --prefix build/install >/dev/null
cmake -S tests/consumer -B build/consumer -DCMAKE_PREFIX_PATH="$PWD/build/install" >/dev/null
cmake --build build/consumer -j"$JOBS"
./build/consumer/consumer
if [ "${HM_SKIP_SLOW:-0}" != "1" ]; then
  ./scripts/sanitize.sh 30
fi
echo "all tests passed"
