#!/bin/sh
# Proves that hybridmodal::runtime does not pull in the bake's dependencies (assimp, Spectra,
# nlohmann_json): run by scripts/test.sh on the installed package and the consumer built
# against hybridmodal::runtime alone (tests/consumer). Fails loudly on any of:
#   1. the exported INTERFACE_LINK_LIBRARIES of hybridmodal::<component> name assimp/Spectra/nlohmann;
#   2. `nm -C` of the installed libhybridmodal_<component>.a has a symbol of Assimp, Spectra or
#      nlohmann (undefined: it needs them; defined: it compiled them in);
#   3. `ldd` of the program lists libassimp.
# usage: check_runtime_deps.sh <install prefix> <program> [component, default runtime]
set -eu
prefix="${1:?usage: check_runtime_deps.sh <install prefix> <program> [component]}"
program="${2:?usage: check_runtime_deps.sh <install prefix> <program> [component]}"
comp="${3:-runtime}"
pattern='assimp|Assimp|Spectra|nlohmann'
fail=0

targets=$(ls "$prefix"/lib*/cmake/hybridmodal/hybridmodalTargets.cmake 2>/dev/null | head -n 1)
lib=$(ls "$prefix"/lib*/libhybridmodal_"$comp".a 2>/dev/null | head -n 1)
if [ -z "$targets" ] || [ -z "$lib" ]; then
  echo "check_runtime_deps: no hybridmodalTargets.cmake or libhybridmodal_$comp.a under $prefix" >&2
  exit 1
fi

# 1. the imported target's link interface, as the export file sets it
links=$(awk -v t="set_target_properties(hybridmodal::$comp PROPERTIES" '
  index($0, t) == 1 { on = 1; next }
  on && /^\)/ { exit }
  on && /INTERFACE_LINK_LIBRARIES/ { print }' "$targets")
echo "hybridmodal::$comp $links"
if printf '%s\n' "$links" | grep -Eq "$pattern"; then
  echo "check_runtime_deps: FAIL: hybridmodal::$comp links $(printf '%s\n' "$links" | grep -Eo "$pattern" | sort -u | tr '\n' ' ')" >&2
  fail=1
fi

# 2. the archive's symbols
syms=$(nm -C "$lib" 2>/dev/null | grep -E "$pattern" || true)
n_undef=$(printf '%s\n' "$syms" | grep -cE '^ +U ' || true)
n_all=$(printf '%s\n' "$syms" | grep -c . || true)
echo "$(basename "$lib"): $n_all symbols of assimp/Spectra/nlohmann ($n_undef undefined)"
if [ "$n_all" -ne 0 ]; then
  printf '%s\n' "$syms" | head -n 5 >&2
  echo "check_runtime_deps: FAIL: $(basename "$lib") holds or needs assimp/Spectra/nlohmann symbols" >&2
  fail=1
fi

# 3. the program's shared libraries
shared=$(ldd "$program" | grep -i assimp || true)
echo "ldd $(basename "$program"): $(ldd "$program" | grep -c '=>') shared libraries, $(printf '%s' "$shared" | grep -c . || true) of assimp"
if [ -n "$shared" ]; then
  echo "check_runtime_deps: FAIL: $program loads $shared" >&2
  fail=1
fi

[ "$fail" -eq 0 ] || exit 1
echo "check_runtime_deps: hybridmodal::$comp pulls in no assimp, Spectra or nlohmann_json"
