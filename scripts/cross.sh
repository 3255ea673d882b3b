#!/bin/sh
# Windows cross build (CI): hybridmodal::runtime, hybridmodal::vulkan and a small consumer
# .exe (tests/cross_consumer) compiled for x86_64 Windows with Debian's mingw-w64 toolchain
# (g++-mingw-w64-x86-64-posix, cmake/toolchains/mingw-w64-x86_64.cmake), warnings as
# errors; then checks that the result is a PE32+ executable. Builds nothing else (no bake,
# tools or tests: HM_RUNTIME_ONLY). Nothing runs it: no Windows here.
# Folder: $HM_CROSS_BUILD_DIR, default build-mingw.
set -eu
cd "$(dirname "$0")/.."
B="${HM_CROSS_BUILD_DIR:-build-mingw}"
command -v x86_64-w64-mingw32-g++-posix >/dev/null || {
  echo "cross.sh: x86_64-w64-mingw32-g++-posix not found (scripts/install-deps.sh installs g++-mingw-w64-x86-64-posix)" >&2
  exit 1
}
mkdir -p "$B"
# The Vulkan headers (libvulkan-dev) through a folder that holds them alone: -I/usr/include
# would put the host's C library headers in front of mingw's.
vk="$B/vulkan-headers"
mkdir -p "$vk"
for d in vulkan vk_video; do
  [ -d "/usr/include/$d" ] && ln -sfn "/usr/include/$d" "$vk/$d"
done
case "$B" in /*) vkabs="$vk" ;; *) vkabs="$PWD/$vk" ;; esac
cmake -S tests/cross_consumer -B "$B" -DCMAKE_TOOLCHAIN_FILE="$PWD/cmake/toolchains/mingw-w64-x86_64.cmake" \
  -DCMAKE_BUILD_TYPE=Release -DHM_WERROR=ON -DHM_VULKAN_INCLUDE_DIR="$vkabs" >/dev/null
cmake --build "$B" -j"$(nproc)" --target cross_consumer
exe="$B/cross_consumer.exe"
[ -f "$exe" ] || { echo "cross.sh: $exe was not built" >&2; exit 1; }
fmt=$(x86_64-w64-mingw32-objdump -f "$exe" | sed -n 's/.*file format \([^ ]*\).*/\1/p')
[ "$fmt" = "pei-x86-64" ] || { echo "cross.sh: $exe is '$fmt', not a PE32+ x86-64 executable" >&2; exit 1; }
# Statically linked: it needs no mingw DLL on the Windows side (only system DLLs).
dlls=$(x86_64-w64-mingw32-objdump -p "$exe" | sed -n 's/^[[:space:]]*DLL Name: //p' | tr '\n' ' ')
case "$dlls" in
  *libstdc++*|*libgcc*|*libwinpthread*) echo "cross.sh: $exe needs mingw DLLs: $dlls" >&2; exit 1 ;;
esac
echo "cross.sh: $exe is a PE32+ x86-64 executable (imports: $dlls)"
