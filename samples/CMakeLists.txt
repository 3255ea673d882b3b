add_executable(ecs_sample ecs_sample.cpp)
target_compile_options(ecs_sample PRIVATE ${HM_WARNINGS})
target_link_libraries(ecs_sample PRIVATE hybridmodal)

# The engine owns the Vulkan device and binds hybridmodal's output buffer as a vertex
# buffer; the tools' renderer plays the engine's renderer.
if(TARGET hybridmodal_render)
  add_executable(ecs_vulkan_sample ecs_vulkan_sample.cpp)
  target_compile_options(ecs_vulkan_sample PRIVATE ${HM_WARNINGS})
  target_link_libraries(ecs_vulkan_sample PRIVATE hybridmodal hybridmodal_render)
endif()

if(HM_BUILD_TESTS)
  # The samples run as tests: they must keep working as the API moves.
  add_test(NAME ecs_sample COMMAND ecs_sample ${CMAKE_SOURCE_DIR}/data/meshes/bar1.node)
  if(TARGET ecs_vulkan_sample)
    add_test(NAME ecs_vulkan_sample COMMAND ecs_vulkan_sample ${CMAKE_SOURCE_DIR}/data/meshes/bar1.node
             ${CMAKE_CURRENT_BINARY_DIR}/ecs_vulkan_sample.png)
    set_tests_properties(ecs_vulkan_sample PROPERTIES TIMEOUT 120)
  endif()
endif()
