# Checks of the build itself, included by CMakeLists.txt after HM_WARNINGS is set;
# scripts/configure.sh names both options in every profile (CI: test, asan, tsan with
# HM_WERROR=ON; the users' demo build with it OFF).
#   HM_WERROR  -Werror on the project's own targets (those compiled with HM_WARNINGS; not
#              third-party code, whose headers are system includes anyway).
#   HM_TSAN    ThreadSanitizer (clang): every target instrumented; tests/CMakeLists.txt then
#              builds the threading tests alone (hm_tsan_tests, scripts/sanitize.sh).
option(HM_WERROR "Treat warnings as errors in the project's own targets (on in CI)" OFF)
option(HM_TSAN "Build with ThreadSanitizer: the library and tests/hm_tsan_tests only" OFF)
if(HM_WERROR)
  list(APPEND HM_WARNINGS -Werror)
endif()
if(HM_TSAN)
  if(HM_SANITIZE)
    message(FATAL_ERROR "HM_TSAN and HM_SANITIZE (AddressSanitizer) cannot be combined")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
