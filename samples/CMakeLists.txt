add_executable(ecs_sample ecs_sample.cpp)
target_compile_options(ecs_sample PRIVATE ${HM_WARNINGS})
target_link_libraries(ecs_sample PRIVATE hybridmodal)
