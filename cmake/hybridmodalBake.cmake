# hybridmodal_bake(): bake scenes to .hmodel files at build time with the installed tool,
# the way shaders are compiled (docs/INTEGRATION.md, "Baking as a build step").
#
#   hybridmodal_bake(<target> SCENES <scene.json>... OUTPUT_DIR <dir> [BAKE_ARGS <arg>...])
#
# One build step per scene: <dir>/<scene name>.hmodel from `hybridmodal bake <scene> -o ...
# --depfile <dir>/<scene name>.hmodel.d <BAKE_ARGS>`. The step depends on the scene file and
# the tool, and through the depfile on every mesh, surface and collider file the scene reads,
# so an edit to any of them rebakes that scene alone; independent scenes bake in parallel
# (ninja -jN, make -jN). <target> is a custom target (added to ALL) that builds every
# scene's model; its property HYBRIDMODAL_MODELS lists the .hmodel paths. A relative
# OUTPUT_DIR is under the current binary dir, relative scenes under the current source dir.
# Two scenes with the same file name in one call are an error (their outputs would clash).
# Needs CMake >= 3.20 (DEPFILE with the Ninja and Makefile generators).
if(COMMAND hybridmodal_bake)
  return()
endif()
cmake_minimum_required(VERSION 3.20)

function(hybridmodal_bake target)
  cmake_parse_arguments(PARSE_ARGV 1 _hb "" "OUTPUT_DIR" "SCENES;BAKE_ARGS")
  if(_hb_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "hybridmodal_bake(${target}): unknown arguments: ${_hb_UNPARSED_ARGUMENTS}")
  endif()
  if(NOT _hb_SCENES)
    message(FATAL_ERROR "hybridmodal_bake(${target}): no SCENES given")
  endif()
  if(NOT _hb_OUTPUT_DIR)
    message(FATAL_ERROR "hybridmodal_bake(${target}): no OUTPUT_DIR given")
  endif()
  if(NOT TARGET hybridmodal::tool)
    message(FATAL_ERROR "hybridmodal_bake(${target}): the package has no hybridmodal::tool (installed without the tool)")
  endif()
  cmake_path(ABSOLUTE_PATH _hb_OUTPUT_DIR BASE_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}" NORMALIZE OUTPUT_VARIABLE _out_dir)
  file(MAKE_DIRECTORY "${_out_dir}")
  set(_models "")
  set(_names "")
  foreach(_scene IN LISTS _hb_SCENES)
    cmake_path(ABSOLUTE_PATH _scene BASE_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}" NORMALIZE OUTPUT_VARIABLE _abs)
    if(NOT EXISTS "${_abs}")
      message(FATAL_ERROR "hybridmodal_bake(${target}): scene ${_abs} does not exist")
    endif()
    cmake_path(GET _abs STEM _name)
    if(_name IN_LIST _names)
      message(FATAL_ERROR "hybridmodal_bake(${target}): two scenes named '${_name}' would both write ${_out_dir}/${_name}.hmodel")
    endif()
    list(APPEND _names "${_name}")
    set(_model "${_out_dir}/${_name}.hmodel")
    set(_dep "${_out_dir}/${_name}.hmodel.d")
    add_custom_command(
      OUTPUT "${_model}"
      COMMAND hybridmodal::tool bake "${_abs}" -o "${_model}" --depfile "${_dep}" --quiet ${_hb_BAKE_ARGS}
      DEPENDS "${_abs}" "$<TARGET_FILE:hybridmodal::tool>"
      DEPFILE "${_dep}"
      COMMENT "Baking ${_name}.hmodel (hybridmodal bake ${_abs})"
      VERBATIM)
    list(APPEND _models "${_model}")
  endforeach()
  add_custom_target(${target} ALL DEPENDS ${_models})
  set_target_properties(${target} PROPERTIES HYBRIDMODAL_MODELS "${_models}")
endfunction()
