# The Windows cross build of scripts/cross.sh: hybridmodal's runtime and Vulkan backend from
# this source tree (HM_RUNTIME_ONLY: nothing else is configured or looked up) and a small
# consumer .exe that links them, compiled with mingw-w64
# (cmake/toolchains/mingw-w64-x86_64.cmake). Eigen comes from HM_CROSS_EIGEN3_INCLUDE_DIR
# through the package shim in eigen_shim/ (the host's Eigen3Config.cmake is not searched).
cmake_minimum_required(VERSION 3.20)
project(hm_cross_consumer LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

set(HM_RUNTIME_ONLY ON CACHE BOOL "runtime + vulkan only" FORCE)
set(HM_WITH_VULKAN ON CACHE BOOL "the Vulkan backend" FORCE)
if(NOT Eigen3_DIR)
  set(Eigen3_DIR ${CMAKE_CURRENT_SOURCE_DIR}/eigen_shim CACHE PATH "Eigen3 package shim" FORCE)
endif()
add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../.. hybridmodal EXCLUDE_FROM_ALL)

add_executable(cross_consumer main.cpp)
target_compile_options(cross_consumer PRIVATE -Wall -Wextra -Wpedantic -Wshadow $<$<BOOL:${HM_WERROR}>:-Werror>)
target_link_libraries(cross_consumer PRIVATE hybridmodal::runtime hybridmodal::vulkan)
