# Benchmark programs (docs/PERF.md, docs/BEAM.md, docs/ACCURACY.md). Not installed, not run by ctest.
foreach(hm_bench bench_bake bench_runtime bench_beam bench_accuracy bench_contact)
  add_executable(${hm_bench} ${hm_bench}.cpp)
  target_compile_options(${hm_bench} PRIVATE ${HM_WARNINGS})
  target_link_libraries(${hm_bench} PRIVATE hybridmodal)
  target_compile_definitions(${hm_bench} PRIVATE HM_MESH_DATA="${CMAKE_SOURCE_DIR}/data/meshes"
    HM_SCRIPTS_DIR="${CMAKE_SOURCE_DIR}/scripts")
endforeach()
target_link_libraries(bench_bake PRIVATE nlohmann_json::nlohmann_json)

# Vulkan reconstruction throughput (needs the Vulkan backend).
if(HM_WITH_VULKAN)
  add_executable(bench_vulkan bench_vulkan.cpp)
  target_compile_options(bench_vulkan PRIVATE ${HM_WARNINGS})
  target_link_libraries(bench_vulkan PRIVATE hybridmodal Vulkan::Vulkan)
endif()
