#!/bin/sh
# Quick start, command 2: install dependencies, build everything, run every test
# (unit/integration tests incl. Vulkan on lavapipe with validation layers, the
# installed-package consumer check, bounded fuzzing, sanitizer build of the tests, a
# ThreadSanitizer build of the threading tests: sanitize.sh, HM_SKIP_TSAN=1 skips that one).
# Build folder: $HM_BUILD_DIR (default build/, shared with demo.sh: every option is named
# in scripts/configure.sh, so the order the two run in does not matter).
# HM_SKIP_DEPS=1 skips install-deps.sh; HM_CONFIGURE_ONLY=1 stops after configuring
# (tests/scripts/check_script_configure.sh); HM_SKIP_SLOW=1 skips sanitize.sh;
# HM_SKIP_CROSS=1 skips cross.sh (the Windows cross build).
set -eu
cd "$(dirname "$0")/.."
B="${HM_BUILD_DIR:-build}"
export HM_BUILD_DIR="$B"
[ "${HM_SKIP_DEPS:-0}" = "1" ] || ./scripts/install-deps.sh
JOBS="$(nproc)"
./scripts/configure.sh test
[ "${HM_CONFIGURE_ONLY:-0}" = "1" ] && exit 0
cmake --build "$B" -j"$JOBS"
# --no-tests=error: a folder configured without tests fails here instead of passing.
ctest --test-dir "$B" --output-on-failure --no-tests=error
# Installed package: a consumer project bakes a scene with hybridmodal_bake() and links
# hybridmodal::runtime alone; the runtime pulls in no assimp/Spectra; edits rebake.
rm -rf "$B/install" "$B/consumer" "$B/bake_rebuild"
cmake --install "$B" --prefix "$B/install" >/dev/null
case "$B" in /*) prefix="$B/install" ;; *) prefix="$PWD/$B/install" ;; esac
cmake -S tests/consumer -B "$B/consumer" -DCMAKE_PREFIX_PATH="$prefix" >/dev/null
cmake --build "$B/consumer" -j"$JOBS"
"$B/consumer/consumer"
./tests/scripts/check_runtime_deps.sh "$prefix" "$B/consumer/consumer"
./tests/scripts/check_bake_rebuild.sh "$prefix" "${prefix%/install}/bake_rebuild" "$PWD"
# Windows cross build of the runtime + Vulkan backend and a consumer .exe (docs/CHECKS.md).
if [ "${HM_SKIP_CROSS:-0}" != "1" ]; then
  ./scripts/cross.sh
fi
if [ "${HM_SKIP_SLOW:-0}" != "1" ]; then
  ./scripts/sanitize.sh 30
fi
echo "all tests passed"
