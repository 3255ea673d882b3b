#!/bin/sh
# Sanitizer + fuzzing pass: one clang build with ASan/UBSan (library also
# instrumented for libFuzzer), runs the whole CPU test suite under the
# sanitizers, then every fuzzer for a bounded time (seconds, default 30).
set -eu
cd "$(dirname "$0")/.."
SECS="${1:-30}"
CC=clang CXX=clang++ cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHM_SANITIZE=ON \
  -DHM_BUILD_FUZZERS=ON -DHM_WITH_VULKAN=OFF -DHM_BUILD_BENCH=OFF >/dev/null
cmake --build build-asan -j"$(nproc)"
ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 ./build-asan/tests/hm_tests
for f in mesh scene model; do
  mkdir -p build-asan/corpus/$f
  TMPDIR=/dev/shm ./build-asan/fuzz/fuzz_$f -max_total_time="$SECS" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=0 build-asan/corpus/$f fuzz/corpus/$f 2>&1 | tail -2
done
echo "sanitizers and fuzzers: clean"
