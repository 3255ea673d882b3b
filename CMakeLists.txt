cmake_minimum_required(VERSION 3.20)
project(hybridmodal VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(HM_WITH_VULKAN "Build the Vulkan compute backend" ON)
option(HM_BUILD_TOOLS "Build the hybridmodal command-line tool" ON)
option(HM_BUILD_TESTS "Build the tests" ON)
option(HM_BUILD_BENCH "Build the benchmark programs" ON)
option(HM_BUILD_SAMPLES "Build the samples" ON)
option(HM_BUILD_FUZZERS "Build libFuzzer targets (needs clang)" OFF)
option(HM_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(HM_RUNTIME_ONLY "Only hybridmodal::runtime (+ vulkan): no bake/reference, tools, tests, bench, samples" OFF)
if(HM_RUNTIME_ONLY)
  foreach(_opt HM_BUILD_TOOLS HM_BUILD_TESTS HM_BUILD_BENCH HM_BUILD_SAMPLES HM_BUILD_FUZZERS)
    set(${_opt} OFF)
  endforeach()
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

if(HM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(HmDependencies)

# -Wno-maybe-uninitialized: GCC 12 false positives inside Eigen (LLT, products).
# -Wno-restrict -Wno-stringop-overflow: GCC 12 false positives inside std::string (GCC bug 105651).
set(HM_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wno-deprecated-copy)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  list(APPEND HM_WARNINGS -Wno-maybe-uninitialized -Wno-restrict -Wno-stringop-overflow)
endif()
include(HmChecks)  # HM_WERROR (-Werror on HM_WARNINGS), HM_TSAN (cmake/HmChecks.cmake)

# ---- libraries ---------------------------------------------------------------
# Four components (docs/INTEGRATION.md), each a static library:
#   hybridmodal::runtime    model file, world, contact, CPU backend (Eigen + Threads only)
#   hybridmodal::vulkan     the Vulkan compute backend (-> runtime; loader loaded at run time)
#   hybridmodal::bake       mesh readers, FEM, eigensolve, scene JSON (-> runtime; assimp, Spectra, json)
#   hybridmodal::reference  full-space solvers, metrics, the evaluation harness and the
#                           automatic setting choice (-> bake, runtime)
# hybridmodal::hybridmodal links every component built (in-tree targets and existing users).
# HM_RUNTIME_ONLY=ON configures runtime (+ vulkan) alone and looks up nothing else.
set(HM_COMPONENT_TARGETS "")
function(hm_component name)
  cmake_parse_arguments(_c "" "" "SOURCES" ${ARGN})
  add_library(hybridmodal_${name} STATIC ${_c_SOURCES})
  add_library(hybridmodal::${name} ALIAS hybridmodal_${name})
  set_target_properties(hybridmodal_${name} PROPERTIES EXPORT_NAME ${name})
  target_include_directories(hybridmodal_${name}
    PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
    PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_compile_options(hybridmodal_${name} PRIVATE ${HM_WARNINGS})
  set(HM_COMPONENT_TARGETS ${HM_COMPONENT_TARGETS} hybridmodal_${name} PARENT_SCOPE)
endfunction()

file(GLOB HM_RUNTIME_SOURCES CONFIGURE_DEPENDS
  src/model/*.cpp src/runtime/*.cpp src/backend/cpu/*.cpp src/contact/*.cpp)
hm_component(runtime SOURCES ${HM_RUNTIME_SOURCES})
target_link_libraries(hybridmodal_runtime PUBLIC Eigen3::Eigen Threads::Threads)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  # the fused basis pass (modal_pass.cpp): multiply-adds contract to FMA in its AVX2/AVX-512 paths
  set_source_files_properties(src/backend/cpu/modal_pass.cpp PROPERTIES COMPILE_OPTIONS
    "-ffp-contract=fast;-Wno-psabi")  # psabi: vector values only cross always-inlined helpers
endif()

if(HM_WITH_VULKAN)
  include(HmShaders)
  file(GLOB HM_VK_SOURCES CONFIGURE_DEPENDS src/backend/vulkan/*.cpp)
  hm_component(vulkan SOURCES ${HM_VK_SOURCES})
  file(GLOB HM_SHADERS CONFIGURE_DEPENDS shaders/*.comp)
  hm_embed_shaders(hybridmodal_vulkan "${HM_SHADERS}")
  # Headers only: the loader is dlopen'ed at run time, so users need no Vulkan SDK.
  target_link_libraries(hybridmodal_vulkan PUBLIC hybridmodal_runtime
    PRIVATE $<BUILD_INTERFACE:Vulkan::Headers> ${CMAKE_DL_LIBS})
  target_compile_definitions(hybridmodal_vulkan PUBLIC HM_HAS_VULKAN=1)
endif()

if(NOT HM_RUNTIME_ONLY)
  file(GLOB HM_BAKE_SOURCES CONFIGURE_DEPENDS src/mesh/*.cpp src/fem/*.cpp src/bake/*.cpp src/scene/*.cpp)
  hm_component(bake SOURCES ${HM_BAKE_SOURCES})
  # Spectra and nlohmann_json are header-only: build-tree only, not asked of users.
  target_link_libraries(hybridmodal_bake PUBLIC hybridmodal_runtime PRIVATE assimp::assimp
    $<BUILD_INTERFACE:Spectra::Spectra> $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)

  file(GLOB HM_REFERENCE_SOURCES CONFIGURE_DEPENDS src/reference/*.cpp src/evaluation/*.cpp)
  hm_component(reference SOURCES ${HM_REFERENCE_SOURCES})
  target_link_libraries(hybridmodal_reference PUBLIC hybridmodal_bake hybridmodal_runtime
    PRIVATE $<BUILD_INTERFACE:Spectra::Spectra> $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
endif()

add_library(hybridmodal INTERFACE)
add_library(hybridmodal::hybridmodal ALIAS hybridmodal)
target_link_libraries(hybridmodal INTERFACE ${HM_COMPONENT_TARGETS})

# ---- renderer of the tools (`hybridmodal render`, the viewer; not installed) ------
if(HM_WITH_VULKAN AND HM_BUILD_TOOLS)
  file(GLOB HM_RENDER_SOURCES CONFIGURE_DEPENDS src/render/*.cpp)
  add_library(hybridmodal_render STATIC ${HM_RENDER_SOURCES})
  file(GLOB HM_RENDER_SHADERS CONFIGURE_DEPENDS shaders/render/*.vert shaders/render/*.frag)
  hm_embed_shaders(hybridmodal_render "${HM_RENDER_SHADERS}" OUTPUT_DIR hm_render_shaders
                   HEADER hybridmodal_render_shaders.hpp)
  target_include_directories(hybridmodal_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_options(hybridmodal_render PRIVATE ${HM_WARNINGS})
  target_link_libraries(hybridmodal_render PUBLIC hybridmodal Vulkan::Headers PRIVATE ${CMAKE_DL_LIBS})
  target_compile_definitions(hybridmodal_render PUBLIC HM_HAS_RENDER=1)
endif()

# ---- tool --------------------------------------------------------------------
if(HM_BUILD_TOOLS)
  file(GLOB HM_CLI_SOURCES CONFIGURE_DEPENDS src/cli/*.cpp)
  add_executable(hybridmodal_cli ${HM_CLI_SOURCES})
  set_target_properties(hybridmodal_cli PROPERTIES OUTPUT_NAME hybridmodal)
  target_include_directories(hybridmodal_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_options(hybridmodal_cli PRIVATE ${HM_WARNINGS})
  target_link_libraries(hybridmodal_cli PRIVATE hybridmodal CLI11::CLI11 nlohmann_json::nlohmann_json)
  if(TARGET hybridmodal_render)
    target_link_libraries(hybridmodal_cli PRIVATE hybridmodal_render)
  endif()
endif()

# ---- PNG files of the tools: the one stb_image_write copy (src/util/png_write.cpp),
# shared by the renderer and the CLI's plots; not part of the library ----------------
if(HM_BUILD_TOOLS)
  add_library(hybridmodal_png STATIC src/util/png_write.cpp)
  target_include_directories(hybridmodal_png PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_options(hybridmodal_png PRIVATE ${HM_WARNINGS})
  target_link_libraries(hybridmodal_cli PRIVATE hybridmodal_png)
  if(TARGET hybridmodal_render)
    target_link_libraries(hybridmodal_render PRIVATE hybridmodal_png)
  endif()
endif()

# ---- viewer (`hybridmodal view`): Vulkan + the tool + the renderer + GLFW ---------
set(HM_VIEWER_BUILT OFF)
if(HM_WITH_VULKAN AND HM_BUILD_TOOLS AND TARGET hybridmodal_render)
  find_package(glfw3 3.3 CONFIG QUIET)
  if(glfw3_FOUND)
    file(GLOB HM_VIEWER_SOURCES CONFIGURE_DEPENDS src/viewer/*.cpp)
    add_library(hybridmodal_viewer STATIC ${HM_VIEWER_SOURCES})
    target_include_directories(hybridmodal_viewer PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
    target_compile_options(hybridmodal_viewer PRIVATE ${HM_WARNINGS})
    target_link_libraries(hybridmodal_viewer PUBLIC hybridmodal hybridmodal_render glfw PRIVATE nlohmann_json::nlohmann_json)
    target_link_libraries(hybridmodal_cli PRIVATE hybridmodal_viewer)
    target_compile_definitions(hybridmodal_cli PRIVATE HM_HAS_VIEWER=1)
    set(HM_VIEWER_BUILT ON)
  else()
    message(STATUS "GLFW 3 not found (libglfw3-dev): `hybridmodal view` is built as a stub")
  endif()
endif()

# ---- install + package config -----------------------------------------------
# find_package(hybridmodal REQUIRED COMPONENTS runtime [vulkan] [bake] [reference]); no
# COMPONENTS: every component installed. With the tool installed, the package also gives
# hybridmodal::tool and hybridmodal_bake() (cmake/hybridmodalBake.cmake).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(HM_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/hybridmodal)
string(REPLACE "hybridmodal_" "" HM_COMPONENTS "${HM_COMPONENT_TARGETS}")
install(TARGETS ${HM_COMPONENT_TARGETS} hybridmodal EXPORT hybridmodalTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
if(TARGET hybridmodal_cli)
  set_target_properties(hybridmodal_cli PROPERTIES EXPORT_NAME tool)
  install(TARGETS hybridmodal_cli EXPORT hybridmodalTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(FILES cmake/hybridmodalBake.cmake DESTINATION ${HM_INSTALL_CMAKEDIR})
endif()
install(DIRECTORY include/hybridmodal DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT hybridmodalTargets NAMESPACE hybridmodal:: DESTINATION ${HM_INSTALL_CMAKEDIR})
configure_package_config_file(cmake/hybridmodalConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/hybridmodalConfig.cmake INSTALL_DESTINATION ${HM_INSTALL_CMAKEDIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/hybridmodalConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/hybridmodalConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/hybridmodalConfigVersion.cmake
  DESTINATION ${HM_INSTALL_CMAKEDIR})

# ---- tests, benchmarks, fuzzers -----------------------------------------------
if(HM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(HM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(HM_BUILD_SAMPLES)
  add_subdirectory(samples)
endif()
if(HM_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
