#!/bin/sh
# hybridmodal_bake() as a build step (docs/INTEGRATION.md): a project with two scenes, each on
# its own copy of the bar1 mesh in a folder with a space in its name (depfile escaping), is
# built with Ninja and with Makefiles against the installed package. Checks:
#   1. the first build bakes both models;
#   2. a build with nothing changed bakes nothing;
#   3. touching scene A's .ele (read by the bake, named by no CMake rule: the depfile's) rebakes
#      A alone; touching B's render surface rebakes B alone; editing A's scene rebakes A alone.
# usage: check_bake_rebuild.sh <install prefix> <work dir> <repo root>
set -eu
prefix="${1:?usage: check_bake_rebuild.sh <install prefix> <work dir> <repo root>}"
work="${2:?usage: check_bake_rebuild.sh <install prefix> <work dir> <repo root>}"
repo="${3:?usage: check_bake_rebuild.sh <install prefix> <work dir> <repo root>}"
fail() { echo "check_bake_rebuild: FAIL ($gen): $*" >&2; exit 1; }

rm -rf "$work"
mkdir -p "$work/src/mesh A" "$work/src/mesh B"
for s in A B; do
  cp "$repo/data/meshes/bar1.node" "$repo/data/meshes/bar1.ele" "$repo/data/meshes/bar1.obj" "$work/src/mesh $s/"
  cat > "$work/src/scene_$s.json" <<JSON
{
  "mesh": "mesh $s/bar1.node",
  "surface": "mesh $s/bar1.obj",
  "materials": {"rubber": {"E": 1e6, "nu": 0.45, "rho": 1100}},
  "regions": [{"name": "bar", "kind": "deformable", "material": "rubber", "modes": 6, "select": "rest"}],
  "anchors": [{"box": [[-0.51, -0.11, -0.11], [-0.49, 0.11, 0.11]]}]
}
JSON
done
cat > "$work/src/CMakeLists.txt" <<'CMAKE'
cmake_minimum_required(VERSION 3.20)
project(hm_bake_rebuild LANGUAGES CXX)
find_package(hybridmodal REQUIRED COMPONENTS runtime)
hybridmodal_bake(assets SCENES scene_A.json scene_B.json OUTPUT_DIR models)
CMAKE

# build <dir>: runs the build, prints which models it baked ("A B", "A", "")
build() {
  out=$(cmake --build "$1" 2>&1) || { printf '%s\n' "$out" >&2; fail "build failed"; }
  baked=""
  for s in A B; do
    if printf '%s\n' "$out" | grep -q "Baking scene_$s.hmodel"; then baked="$baked $s"; fi
  done
  echo "${baked# }"
}
expect() {  # expect <what> <wanted> <got>
  [ "$2" = "$3" ] || fail "$1: expected to bake '$2', baked '$3'"
  echo "  $1: baked '${3}'"
}

for gen in Ninja "Unix Makefiles"; do
  if [ "$gen" = Ninja ] && ! command -v ninja >/dev/null 2>&1; then
    echo "check_bake_rebuild: ninja not installed, Makefiles only"
    continue
  fi
  b="$work/build-$(echo "$gen" | tr ' ' _)"
  echo "check_bake_rebuild: $gen"
  cmake -S "$work/src" -B "$b" -G "$gen" -DCMAKE_PREFIX_PATH="$prefix" >/dev/null
  expect "first build" "A B" "$(build "$b")"
  for s in A B; do
    [ -s "$b/models/scene_$s.hmodel" ] || fail "no models/scene_$s.hmodel"
    grep -q 'mesh\\ '"$s"'/bar1.ele' "$b/models/scene_$s.hmodel.d" || fail "the depfile of $s does not name the .ele (escaped)"
  done
  expect "nothing changed" "" "$(build "$b")"
  sleep 1  # coarse file-time resolution
  touch "$work/src/mesh A/bar1.ele"
  expect "touched A's .ele" "A" "$(build "$b")"
  sleep 1
  touch "$work/src/mesh B/bar1.obj"
  expect "touched B's surface" "B" "$(build "$b")"
  sleep 1
  sed -i 's/"modes": 6/"modes": 7/' "$work/src/scene_A.json"
  expect "edited scene A" "A" "$(build "$b")"
  expect "nothing changed" "" "$(build "$b")"
  sed -i 's/"modes": 7/"modes": 6/' "$work/src/scene_A.json"
done
echo "check_bake_rebuild: every edit rebaked its scene alone"
