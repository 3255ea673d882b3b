#!/bin/sh
# Configures a build folder for one of the scripts, naming every option explicitly so
# that what one script leaves in a folder's CMakeCache.txt never changes what another
# builds (demo.sh and test.sh share build/: demo first, then test, or the other way
# round, on one checkout). Used by demo.sh, test.sh, sanitize.sh, and checked by
# tests/scripts/check_script_configure.sh (ctest: scripts_configure).
# usage: scripts/configure.sh demo|test|asan|tsan [EXTRA CMAKE ARGS...]
# The folder is $HM_BUILD_DIR (default: build for demo/test, build-asan for asan,
# build-tsan for tsan). HM_WERROR (warnings are errors, docs/CHECKS.md) is on in every
# profile: GCC 12 (demo, test) and clang 14 (asan, tsan) build the tree without a warning;
# demo and test name the same flags so that switching between them rebuilds nothing. A plain
# `cmake` configure (a user's own compiler) keeps the CMake default, OFF.
set -eu
cd "$(dirname "$0")/.."
profile="${1:?usage: scripts/configure.sh demo|test|asan|tsan}"
shift
case "$profile" in
  demo)
    # The tool only (demo.sh builds hybridmodal_cli): no test targets to configure.
    dir="${HM_BUILD_DIR:-build}"
    set -- -DCMAKE_BUILD_TYPE=Release -DHM_WITH_VULKAN=ON -DHM_BUILD_TOOLS=ON -DHM_BUILD_TESTS=OFF \
      -DHM_BUILD_BENCH=ON -DHM_BUILD_SAMPLES=ON -DHM_BUILD_FUZZERS=OFF -DHM_SANITIZE=OFF -DHM_TSAN=OFF \
      -DHM_RUNTIME_ONLY=OFF -DHM_WERROR=ON "$@" ;;
  test)
    # Everything the test suite covers (the tool and samples are driven by tests).
    dir="${HM_BUILD_DIR:-build}"
    set -- -DCMAKE_BUILD_TYPE=Release -DHM_WITH_VULKAN=ON -DHM_BUILD_TOOLS=ON -DHM_BUILD_TESTS=ON \
      -DHM_BUILD_BENCH=ON -DHM_BUILD_SAMPLES=ON -DHM_BUILD_FUZZERS=OFF -DHM_SANITIZE=OFF -DHM_TSAN=OFF \
      -DHM_RUNTIME_ONLY=OFF -DHM_WERROR=ON "$@" ;;
  asan)
    # clang with ASan/UBSan, libFuzzer targets, CPU only (sanitize.sh).
    dir="${HM_BUILD_DIR:-build-asan}"
    export CC=clang CXX=clang++
    set -- -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHM_WITH_VULKAN=OFF -DHM_BUILD_TOOLS=ON -DHM_BUILD_TESTS=ON \
      -DHM_BUILD_BENCH=OFF -DHM_BUILD_SAMPLES=ON -DHM_BUILD_FUZZERS=ON -DHM_SANITIZE=ON -DHM_TSAN=OFF \
      -DHM_RUNTIME_ONLY=OFF -DHM_WERROR=ON "$@" ;;
  tsan)
    # clang with ThreadSanitizer, CPU only: the library and tests/hm_tsan_tests, the
    # threading tests alone (HM_TSAN; sanitize.sh).
    dir="${HM_BUILD_DIR:-build-tsan}"
    export CC=clang CXX=clang++
    set -- -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHM_WITH_VULKAN=OFF -DHM_BUILD_TOOLS=OFF -DHM_BUILD_TESTS=ON \
      -DHM_BUILD_BENCH=OFF -DHM_BUILD_SAMPLES=OFF -DHM_BUILD_FUZZERS=OFF -DHM_SANITIZE=OFF -DHM_TSAN=ON \
      -DHM_RUNTIME_ONLY=OFF -DHM_WERROR=ON "$@" ;;
  *)
    echo "scripts/configure.sh: unknown profile '$profile' (demo|test|asan|tsan)" >&2
    exit 2 ;;
esac
cmake -S . -B "$dir" "$@" >/dev/null
