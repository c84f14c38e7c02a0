# ivm_convert_meshes(<target> MESHES <file>... [OUTPUT_DIR <dir>] [OPTIONS <ivm convert options>...])
#
# Converts meshes to .ivm at build time: one custom command per mesh, so Make or Ninja run them in
# parallel and redo only the ones whose input (or the ivm tool) changed. `ivm convert` is a pure
# function of its input and options, which is what makes this safe. <target> is a custom target that
# depends on every output; the list of outputs is in the target property IVM_OUTPUTS.
#
#   find_package(ivm CONFIG REQUIRED)
#   ivm_convert_meshes(game_meshes MESHES assets/bunny.ply assets/rock.obj OUTPUT_DIR ${CMAKE_BINARY_DIR}/ivm
#                      OPTIONS --origin local)
function(ivm_convert_meshes target)
  cmake_parse_arguments(PARSE_ARGV 1 arg "" "OUTPUT_DIR" "MESHES;OPTIONS")
  if(NOT arg_MESHES)
    message(FATAL_ERROR "ivm_convert_meshes(${target}): MESHES is empty")
  endif()
  if(NOT arg_OUTPUT_DIR)
    set(arg_OUTPUT_DIR ${CMAKE_CURRENT_BINARY_DIR}/ivm)
  endif()
  if(TARGET ivm::ivm)
    set(tool ivm::ivm)
  elseif(TARGET ivm)
    set(tool ivm)
  else()
    message(FATAL_ERROR "ivm_convert_meshes: no ivm executable target (find_package(ivm) or add_subdirectory first)")
  endif()
  set(outputs)
  foreach(mesh IN LISTS arg_MESHES)
    get_filename_component(mesh_abs ${mesh} ABSOLUTE)
    get_filename_component(name ${mesh} NAME_WE)
    set(out ${arg_OUTPUT_DIR}/${name}.ivm)
    if(out IN_LIST outputs)
      message(FATAL_ERROR "ivm_convert_meshes(${target}): two meshes would both write ${out}")
    endif()
    add_custom_command(OUTPUT ${out}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${arg_OUTPUT_DIR}
      COMMAND ${tool} convert ${mesh_abs} -o ${out} --force ${arg_OPTIONS}
      DEPENDS ${mesh_abs} ${tool}
      COMMENT "ivm convert ${mesh}"
      VERBATIM)
    list(APPEND outputs ${out})
  endforeach()
  add_custom_target(${target} ALL DEPENDS ${outputs})
  set_target_properties(${target} PROPERTIES IVM_OUTPUTS "${outputs}")
endfunction()
