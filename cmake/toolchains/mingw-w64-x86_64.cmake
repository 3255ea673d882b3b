# Cross build for 64-bit Windows with Debian's mingw-w64 toolchain
# (g++-mingw-w64-x86-64-posix: the posix threading model, so std::thread and std::mutex
# exist). Used by scripts/cross.sh with HM_RUNTIME_ONLY=ON: the runtime and the Vulkan
# backend need only Eigen, the Vulkan headers and threads, all header-only or in the
# toolchain itself.
#
# Libraries, headers and CMake packages are looked up only under the mingw sysroot; the
# two header-only dependencies come from the host's Debian packages through explicit
# folders (cache variables, nothing searched on the host):
#   HM_CROSS_EIGEN3_INCLUDE_DIR  the folder holding Eigen/ (libeigen3-dev: /usr/include/eigen3)
#   HM_VULKAN_INCLUDE_DIR        (cmake/HmDependencies.cmake) a folder holding vulkan/ and
#                                vk_video/ ALONE (libvulkan-dev's headers). Not /usr/include
#                                itself: that would put the host's C library headers before
#                                mingw's. scripts/cross.sh makes one of symlinks in the build
#                                folder.
# Eigen's package is tests/cross_consumer/eigen_shim (a target of that folder alone).
set(CMAKE_SYSTEM_NAME Windows)
set(CMAKE_SYSTEM_PROCESSOR x86_64)
set(HM_MINGW_TRIPLE x86_64-w64-mingw32)
set(CMAKE_C_COMPILER ${HM_MINGW_TRIPLE}-gcc-posix)
set(CMAKE_CXX_COMPILER ${HM_MINGW_TRIPLE}-g++-posix)
set(CMAKE_RC_COMPILER ${HM_MINGW_TRIPLE}-windres)
set(CMAKE_AR ${HM_MINGW_TRIPLE}-gcc-ar-posix CACHE FILEPATH "archiver")
set(CMAKE_RANLIB ${HM_MINGW_TRIPLE}-gcc-ranlib-posix CACHE FILEPATH "ranlib")

set(CMAKE_FIND_ROOT_PATH /usr/${HM_MINGW_TRIPLE})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)   # build tools run on the host
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

set(HM_CROSS_EIGEN3_INCLUDE_DIR /usr/include/eigen3 CACHE PATH
    "Eigen headers for the cross build (the folder holding Eigen/)")

# GCC bug 54412: mingw's GCC spills AVX registers with aligned moves to a stack that Windows
# aligns to 16 bytes only (a crash in modal_pass.cpp's AVX2/AVX-512 paths); the assembler
# encodes every aligned vector move as an unaligned one (binutils >= 2.38; same speed on
# aligned data).
set(CMAKE_C_FLAGS_INIT "-Wa,-muse-unaligned-vector-move")
set(CMAKE_CXX_FLAGS_INIT "-Wa,-muse-unaligned-vector-move")

# Static runtime libraries: the .exe runs on a Windows machine without mingw's DLLs
# (libstdc++-6.dll, libgcc_s_seh-1.dll, libwinpthread-1.dll).
set(CMAKE_EXE_LINKER_FLAGS_INIT "-static")
