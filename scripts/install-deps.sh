#!/bin/sh
# Installs hybridmodal's build and test dependencies from Debian 12 packages.
# Idempotent; run as root (or with sudo available).
set -eu
PKGS="build-essential cmake ninja-build pkg-config ccache git
  libeigen3-dev libspectra-dev libassimp-dev doctest-dev nlohmann-json3-dev libcli11-dev libstb-dev
  libvulkan-dev glslang-tools spirv-tools vulkan-validationlayers mesa-vulkan-drivers libvulkan-volk-dev vulkan-tools
  libglfw3-dev xvfb xauth
  clang libclang-rt-14-dev
  g++-mingw-w64-x86-64-posix"
missing=""
for p in $PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  # shellcheck disable=SC2086
  $SUDO apt-get install -y -qq --no-install-recommends $missing
fi
