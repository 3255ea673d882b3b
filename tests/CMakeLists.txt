# HM_TSAN (scripts/configure.sh tsan): one small binary of the tests that run threads (the
# worker pool, the world's parallel stepping with 1/2 threads and an engine parallel_for, the
# batched modal pass and reconstruction), built and run by scripts/sanitize.sh under
# ThreadSanitizer. Nothing else is built in that folder: a TSan build of every test costs
# more CI time than it finds.
if(HM_TSAN)
  add_executable(hm_tsan_tests main.cpp test_worker_pool.cpp test_determinism.cpp test_modal_pass.cpp)
  target_include_directories(hm_tsan_tests PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(hm_tsan_tests PRIVATE ${HM_WARNINGS})
  # the components these tests use: no reference solvers to build
  target_link_libraries(hm_tsan_tests PRIVATE hybridmodal_bake hybridmodal_runtime doctest::doctest)
  add_test(NAME hm_tsan_tests COMMAND hm_tsan_tests)
  set_tests_properties(hm_tsan_tests PROPERTIES TIMEOUT 1500
    ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1 second_deadlock_stack=1")
  return()
endif()

file(GLOB HM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
if(HM_WITH_VULKAN)
  file(GLOB HM_VK_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vk/test_*.cpp)
  list(APPEND HM_TEST_SOURCES ${HM_VK_TEST_SOURCES})
endif()
add_executable(hm_tests main.cpp ${HM_TEST_SOURCES})
target_include_directories(hm_tests PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(hm_tests PRIVATE ${HM_WARNINGS})
target_compile_definitions(hm_tests PRIVATE HM_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
  HM_MESH_DATA="${CMAKE_SOURCE_DIR}/data/meshes" HM_SCENE_DIR="${CMAKE_SOURCE_DIR}/scenes"
  HM_TOOL_PATH="$<$<TARGET_EXISTS:hybridmodal_cli>:$<TARGET_FILE:hybridmodal_cli>>")
target_link_libraries(hm_tests PRIVATE hybridmodal doctest::doctest nlohmann_json::nlohmann_json)
if(HM_WITH_VULKAN)
  target_link_libraries(hm_tests PRIVATE Vulkan::Vulkan)
endif()
if(TARGET hybridmodal_render)
  target_link_libraries(hm_tests PRIVATE hybridmodal_render)
endif()
add_test(NAME hm_tests COMMAND hm_tests)
set_tests_properties(hm_tests PROPERTIES TIMEOUT 1500)
if(TARGET hybridmodal_cli)
  add_dependencies(hm_tests hybridmodal_cli)
endif()

# `hybridmodal view` end to end under Xvfb (tests/viewer/run_viewer_test.sh), when the
# viewer is built (GLFW found) and xvfb-run is installed.
if(HM_VIEWER_BUILT)
  find_program(XVFB_RUN xvfb-run)
  # The viewer's simulation layer headless (ViewerSim, CPU backend, no window): a dragged
  # free body thrown onto the ground (tests/viewer/test_viewer_throw.cpp, docs/VIEWER.md).
  # (ViewerSim bakes through the tool's model cache, compiled in here as in the tool.)
  add_executable(viewer_sim_tests main.cpp viewer/test_viewer_throw.cpp ${CMAKE_SOURCE_DIR}/src/cli/model_cache.cpp)
  target_include_directories(viewer_sim_tests PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(viewer_sim_tests PRIVATE ${HM_WARNINGS})
  target_compile_definitions(viewer_sim_tests PRIVATE HM_SCENE_DIR="${CMAKE_SOURCE_DIR}/scenes")
  target_link_libraries(viewer_sim_tests PRIVATE hybridmodal_viewer doctest::doctest)
  add_test(NAME viewer_sim COMMAND viewer_sim_tests)
  set_tests_properties(viewer_sim PROPERTIES TIMEOUT 300)
  add_executable(check_viewer_run viewer/check_viewer_run.cpp)
  target_compile_options(check_viewer_run PRIVATE ${HM_WARNINGS})
  target_link_libraries(check_viewer_run PRIVATE nlohmann_json::nlohmann_json)
  if(XVFB_RUN)
    add_test(NAME viewer_xvfb
      COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/viewer/run_viewer_test.sh $<TARGET_FILE:hybridmodal_cli>
              $<TARGET_FILE:check_viewer_run> ${CMAKE_SOURCE_DIR}/scenes/bar_hybrid.json ${CMAKE_CURRENT_BINARY_DIR}/viewer_run)
    set_tests_properties(viewer_xvfb PROPERTIES TIMEOUT 180)
    # The same with the CPU backend (host vertices uploaded every frame).
    add_test(NAME viewer_xvfb_cpu
      COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/viewer/run_viewer_test.sh $<TARGET_FILE:hybridmodal_cli>
              $<TARGET_FILE:check_viewer_run> ${CMAKE_SOURCE_DIR}/scenes/bar_hybrid.json ${CMAKE_CURRENT_BINARY_DIR}/viewer_run_cpu)
    set_tests_properties(viewer_xvfb_cpu PROPERTIES TIMEOUT 180 ENVIRONMENT "HM_VIEW_EXTRA=--backend cpu")
  else()
    message(STATUS "xvfb-run not found: the viewer test (viewer_xvfb) is not registered")
  endif()
endif()

# The README quick start's scripts, demo.sh then test.sh in one build folder: their
# configure steps leave a folder with tests in it (tests/scripts/check_script_configure.sh).
add_test(NAME scripts_configure
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check_script_configure.sh ${CMAKE_SOURCE_DIR}
          ${CMAKE_CURRENT_BINARY_DIR}/scripts_configure)
set_tests_properties(scripts_configure PROPERTIES TIMEOUT 300)

# Soak, bounded (bench/bench_soak.cpp; the full 100,000-step run is in docs/STABILITY.md, "Soak"):
# every shipped scene for 400 steps (4 s: past the end of every scene's drive, 2.4 s at most),
# finite throughout, undriven scenes never above their initial energy, force-driven ones never
# above it plus the work put in, constraint-driven ones never above their energy at the end of
# the drive. No scene is listed with --known-gain (bench_soak: a listed scene must gain, else
# the test fails); bunny_throw was until the frame turned with the inertia of its deformed shape.
if(HM_BUILD_BENCH)
  add_test(NAME soak_bounded
    COMMAND bench_soak --steps 400 --md ${CMAKE_CURRENT_BINARY_DIR}/soak_bounded.md)
  set_tests_properties(soak_bounded PROPERTIES TIMEOUT 300
    ENVIRONMENT "HM_CACHE_DIR=${CMAKE_CURRENT_BINARY_DIR}/soak_cache")
endif()
