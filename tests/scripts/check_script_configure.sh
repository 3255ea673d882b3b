#!/bin/sh
# ctest scripts_configure: the README quick start runs ./scripts/demo.sh, then
# ./scripts/test.sh, in one checkout and one build folder. Runs both scripts' configure
# steps (the real scripts, stopped right after configuring: HM_CONFIGURE_ONLY=1, no
# dependency install: HM_SKIP_DEPS=1) in that order in a scratch folder, then checks
# that the folder test.sh would build and test has tests enabled and that ctest lists
# tests in it (demo.sh turns tests off; a configure that does not name the option keeps
# that in CMakeCache.txt and ctest then finds no tests). Also runs the reverse order
# (test, demo, test) to check that the state demo.sh leaves never leaks into test.sh.
# usage: check_script_configure.sh SOURCE_DIR SCRATCH_DIR
set -eu
src="${1:?usage: check_script_configure.sh SOURCE_DIR SCRATCH_DIR}"
scratch="${2:?usage: check_script_configure.sh SOURCE_DIR SCRATCH_DIR}"
fail() { echo "check_script_configure: FAIL: $*" >&2; exit 1; }

# Every configure of build/ goes through scripts/configure.sh (so this test, which runs
# the scripts, sees the options they use): no script configures the folder itself.
for s in demo.sh test.sh; do
  if grep -Eq '^[^#]*cmake[[:space:]]+-S[[:space:]]+\.[[:space:]]' "$src/scripts/$s"; then
    fail "scripts/$s configures the project itself instead of through scripts/configure.sh"
  fi
  grep -q 'scripts/configure.sh' "$src/scripts/$s" || fail "scripts/$s does not call scripts/configure.sh"
done

run_script() {  # run_script NAME FOLDER: the real script, up to and including its configure step
  HM_SKIP_DEPS=1 HM_CONFIGURE_ONLY=1 HM_BUILD_DIR="$2" sh "$src/scripts/$1" \
    || fail "scripts/$1 (configure step) failed in $2"
}
cache_value() {  # cache_value FOLDER VAR
  sed -n "s/^$2:[A-Z]*=//p" "$1/CMakeCache.txt"
}
check_tests_listed() {  # check_tests_listed FOLDER WHAT
  [ "$(cache_value "$1" HM_BUILD_TESTS)" = "ON" ] || fail "$2: HM_BUILD_TESTS is '$(cache_value "$1" HM_BUILD_TESTS)' in $1/CMakeCache.txt"
  [ "$(cache_value "$1" HM_BUILD_TOOLS)" = "ON" ] || fail "$2: HM_BUILD_TOOLS is not ON in $1/CMakeCache.txt"
  out=$(ctest --test-dir "$1" --show-only --no-tests=error 2>&1) || { echo "$out" >&2; fail "$2: ctest --show-only found no tests in $1"; }
  n=$(echo "$out" | sed -n 's/^Total Tests: *\([0-9]*\).*/\1/p')
  [ -n "$n" ] && [ "$n" -gt 0 ] || { echo "$out" >&2; fail "$2: ctest lists no tests in $1"; }
  echo "$out" | grep -q 'hm_tests' || { echo "$out" >&2; fail "$2: hm_tests is not among the tests in $1"; }
  echo "check_script_configure: $2: $n tests listed"
}

# README order: demo, then test.
b="$scratch/readme_order"
rm -rf "$b"
run_script demo.sh "$b"
[ "$(cache_value "$b" HM_BUILD_TESTS)" = "OFF" ] || fail "demo.sh: expected tests off in its configure"
run_script test.sh "$b"
check_tests_listed "$b" "demo.sh then test.sh"

# Reverse order, then test again: test, demo, test.
b="$scratch/reverse_order"
rm -rf "$b"
run_script test.sh "$b"
check_tests_listed "$b" "test.sh"
run_script demo.sh "$b"
[ "$(cache_value "$b" HM_BUILD_TESTS)" = "OFF" ] || fail "demo.sh after test.sh: tests still on (the option is not named)"
run_script test.sh "$b"
check_tests_listed "$b" "test.sh, demo.sh, test.sh"
rm -rf "$scratch"
echo "check_script_configure: ok"
