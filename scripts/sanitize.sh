#!/bin/sh
# Sanitizer + fuzzing pass: one clang build with ASan/UBSan (library also
# instrumented for libFuzzer), runs the whole CPU test suite under the
# sanitizers, then every fuzzer for a bounded time (seconds, default 30); then a
# second clang build with ThreadSanitizer of the library and the threading tests
# (tests/hm_tsan_tests: the worker pool; the world's parallel stepping with 1 and 2
# threads and with an engine parallel_for, several bodies and one large body; the
# batched modal pass and the batch reconstruction), run in full: any report fails.
# HM_SKIP_TSAN=1 skips the ThreadSanitizer stage (on by default since 2026-12-21;
# HM_RUN_TSAN is obsolete: =1 is the default, =0 reads as HM_SKIP_TSAN=1).
# Cost on a 2-core VM: docs/CHECKS.md, "ThreadSanitizer".
set -eu
cd "$(dirname "$0")/.."
SECS="${1:-30}"
# Folder: $HM_ASAN_BUILD_DIR, default build-asan (options: scripts/configure.sh asan).
A="${HM_ASAN_BUILD_DIR:-build-asan}"
HM_BUILD_DIR="$A" ./scripts/configure.sh asan
cmake --build "$A" -j"$(nproc)"
[ -x "$A/tests/hm_tests" ] || { echo "sanitize.sh: $A/tests/hm_tests was not built" >&2; exit 1; }
ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 "$A/tests/hm_tests"
for f in mesh scene model; do
  mkdir -p "$A"/corpus/$f
  # No pipe into tail: its status would hide a fuzzer's crash (sh has no pipefail).
  rc=0
  dict=""  # the fuzzer's keyword dictionary where it has one (fuzz/scene.dict)
  if [ -f fuzz/$f.dict ]; then dict="-dict=fuzz/$f.dict"; fi
  TMPDIR=/dev/shm "$A"/fuzz/fuzz_$f -max_total_time="$SECS" -timeout=10 -rss_limit_mb=2048 $dict \
    -print_final_stats=0 "$A"/corpus/$f fuzz/corpus/$f > "$A/fuzz_$f.log" 2>&1 || rc=$?
  tail -2 "$A/fuzz_$f.log"
  if [ "$rc" -ne 0 ]; then
    echo "sanitize.sh: fuzz_$f failed (status $rc), log: $A/fuzz_$f.log" >&2
    exit 1
  fi
done
# ThreadSanitizer (HM_SKIP_TSAN=1 skips it; docs/CHECKS.md): folder $HM_TSAN_BUILD_DIR,
# default build-tsan (scripts/configure.sh tsan builds the library and tests/hm_tsan_tests
# only). halt_on_error: the first report fails the run.
if [ "${HM_SKIP_TSAN:-0}" != "1" ] && [ "${HM_RUN_TSAN:-1}" != "0" ]; then
  T="${HM_TSAN_BUILD_DIR:-build-tsan}"
  HM_BUILD_DIR="$T" ./scripts/configure.sh tsan
  cmake --build "$T" -j"$(nproc)" --target hm_tsan_tests
  [ -x "$T/tests/hm_tsan_tests" ] || { echo "sanitize.sh: $T/tests/hm_tsan_tests was not built" >&2; exit 1; }
  TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1" "$T/tests/hm_tsan_tests"
  echo "ThreadSanitizer: clean"
else
  echo "sanitize.sh: ThreadSanitizer stage skipped (HM_SKIP_TSAN=1 or HM_RUN_TSAN=0)"
fi
echo "sanitizers and fuzzers: clean"
