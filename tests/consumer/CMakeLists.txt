# A tiny engine-side project that consumes the installed package.
cmake_minimum_required(VERSION 3.20)
project(hm_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(hybridmodal REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE hybridmodal::hybridmodal)
