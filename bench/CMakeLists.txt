# Benchmark programs (docs/PERF.md, docs/BEAM.md, docs/ACCURACY.md). Not installed, not run by ctest
# (except bench_soak's bounded form).
foreach(hm_bench bench_bake bench_runtime bench_beam bench_accuracy bench_contact bench_nonlinear_route bench_tiers)
  add_executable(${hm_bench} ${hm_bench}.cpp)
  target_compile_options(${hm_bench} PRIVATE ${HM_WARNINGS})
  target_link_libraries(${hm_bench} PRIVATE hybridmodal)
  target_compile_definitions(${hm_bench} PRIVATE HM_MESH_DATA="${CMAKE_SOURCE_DIR}/data/meshes"
    HM_SCRIPTS_DIR="${CMAKE_SOURCE_DIR}/scripts")
endforeach()
target_link_libraries(bench_bake PRIVATE nlohmann_json::nlohmann_json)
# bench_tiers draws its error-vs-time plot with the tool's plot rasteriser (when the tools,
# and so the one PNG writer, are built).
if(TARGET hybridmodal_png)
  target_sources(bench_tiers PRIVATE ${CMAKE_SOURCE_DIR}/src/cli/plot_png.cpp)
  target_include_directories(bench_tiers PRIVATE ${CMAKE_SOURCE_DIR}/src)
  target_link_libraries(bench_tiers PRIVATE hybridmodal_png)
  target_compile_definitions(bench_tiers PRIVATE HM_BENCH_PNG=1)
endif()

# Soak (docs/STABILITY.md, "Soak"): every shipped scene for 100,000 steps; ctest runs a bounded
# form (tests/CMakeLists.txt, soak_bounded). Drives the scenes as the tool does: the tool's
# scene actions and bake cache are compiled in.
add_executable(bench_soak bench_soak.cpp ${CMAKE_SOURCE_DIR}/src/cli/scene_actions.cpp
  ${CMAKE_SOURCE_DIR}/src/cli/model_cache.cpp)
target_include_directories(bench_soak PRIVATE ${CMAKE_SOURCE_DIR}/src)
target_compile_options(bench_soak PRIVATE ${HM_WARNINGS})
target_compile_definitions(bench_soak PRIVATE HM_SCENE_DIR="${CMAKE_SOURCE_DIR}/scenes")
target_link_libraries(bench_soak PRIVATE hybridmodal nlohmann_json::nlohmann_json)

# Vulkan reconstruction throughput (needs the Vulkan backend).
if(HM_WITH_VULKAN)
  add_executable(bench_vulkan bench_vulkan.cpp)
  target_compile_options(bench_vulkan PRIVATE ${HM_WARNINGS})
  target_link_libraries(bench_vulkan PRIVATE hybridmodal Vulkan::Vulkan)
endif()
