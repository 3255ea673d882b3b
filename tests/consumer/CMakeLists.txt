# A tiny engine-side project that consumes the installed package: it bakes a scene at build
# time with hybridmodal_bake() (the installed tool) and links hybridmodal::runtime alone to
# load the baked model and step it (scripts/test.sh builds and runs it).
cmake_minimum_required(VERSION 3.20)
project(hm_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(hybridmodal REQUIRED COMPONENTS runtime)
if(TARGET assimp::assimp OR TARGET Spectra::Spectra)
  message(FATAL_ERROR "find_package(hybridmodal COMPONENTS runtime) looked up assimp or Spectra")
endif()

hybridmodal_bake(consumer_assets SCENES bar_small.json OUTPUT_DIR assets)
get_target_property(HM_CONSUMER_MODELS consumer_assets HYBRIDMODAL_MODELS)

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE hybridmodal::runtime)
target_compile_definitions(consumer PRIVATE HM_CONSUMER_MODEL="${HM_CONSUMER_MODELS}")
add_dependencies(consumer consumer_assets)
