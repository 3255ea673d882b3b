# libFuzzer targets. Built when HM_BUILD_FUZZERS=ON; needs clang, e.g.
#   CC=clang CXX=clang++ cmake -B build-fuzz -DHM_BUILD_FUZZERS=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo
#   cmake --build build-fuzz --target fuzz_mesh
#   build-fuzz/fuzz/fuzz_mesh -max_total_time=60 -timeout=5 fuzz/corpus/mesh
# Add a target with hm_add_fuzzer(<name> <source>) and a seed folder fuzz/corpus/<name>/.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "HM_BUILD_FUZZERS needs clang (libFuzzer): configure with CC=clang CXX=clang++")
endif()

set(HM_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)

# The libraries under test (every component) get coverage instrumentation (so libFuzzer can steer
# into it) and ASan/UBSan. Everything that links it then needs the sanitizer
# runtimes, hence the interface link option.
foreach(_lib IN LISTS HM_COMPONENT_TARGETS)
  target_compile_options(${_lib} PRIVATE -fsanitize=fuzzer-no-link)
endforeach()
if(NOT HM_SANITIZE)
  foreach(_lib IN LISTS HM_COMPONENT_TARGETS)
    target_compile_options(${_lib} PRIVATE
      -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  endforeach()
  target_link_options(hybridmodal INTERFACE $<BUILD_INTERFACE:-fsanitize=address,undefined>)
endif()

# hm_add_fuzzer(<name> <source>): a libFuzzer executable linked with hybridmodal.
function(hm_add_fuzzer name source)
  add_executable(${name} ${source})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_compile_options(${name} PRIVATE ${HM_WARNINGS} ${HM_FUZZ_FLAGS})
  target_link_options(${name} PRIVATE ${HM_FUZZ_FLAGS})
  target_link_libraries(${name} PRIVATE hybridmodal)
endfunction()

hm_add_fuzzer(fuzz_mesh fuzz_mesh.cpp)
hm_add_fuzzer(fuzz_scene fuzz_scene.cpp)
target_link_libraries(fuzz_scene PRIVATE nlohmann_json::nlohmann_json)
hm_add_fuzzer(fuzz_model fuzz_model.cpp)
