# Eigen3 package for the cross build (tests/cross_consumer): Eigen is header-only, so the
# target is its include folder, HM_CROSS_EIGEN3_INCLUDE_DIR (the toolchain file's cache
# variable; Debian's libeigen3-dev: /usr/include/eigen3), and nothing else of the host.
if(NOT HM_CROSS_EIGEN3_INCLUDE_DIR OR NOT EXISTS "${HM_CROSS_EIGEN3_INCLUDE_DIR}/Eigen/Core")
  set(Eigen3_FOUND FALSE)
  set(Eigen3_NOT_FOUND_MESSAGE "HM_CROSS_EIGEN3_INCLUDE_DIR ('${HM_CROSS_EIGEN3_INCLUDE_DIR}') holds no Eigen/Core")
  return()
endif()
if(NOT TARGET Eigen3::Eigen)
  add_library(Eigen3::Eigen INTERFACE IMPORTED)
  set_target_properties(Eigen3::Eigen PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${HM_CROSS_EIGEN3_INCLUDE_DIR}")
endif()
set(EIGEN3_INCLUDE_DIR "${HM_CROSS_EIGEN3_INCLUDE_DIR}")
