# ivm_gpu: the Vulkan compute tracer. Kernels are GLSL (gpu/shaders), compiled to SPIR-V by glslc at
# build time and embedded in the binary as generated headers (cmake/EmbedSpirv.cmake). The Vulkan
# loader is opened at run time (dlopen), so nothing links libvulkan and `ivm` runs without it.
set(IVM_GPU_SHADERS record_pairs watertight_pairs trace_clusters trace_bvh trace_flat)
set(shader_dir ${CMAKE_CURRENT_SOURCE_DIR}/shaders)
set(gen_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${gen_dir})
set(headers "")
foreach(name IN LISTS IVM_GPU_SHADERS)
  set(spv ${gen_dir}/${name}.spv)
  add_custom_command(OUTPUT ${spv}
    COMMAND ${IVM_GLSLC} --target-env=vulkan1.1 -O -Werror -I${PROJECT_SOURCE_DIR}/loader -I${shader_dir}
            -MD -MF ${spv}.d ${shader_dir}/${name}.comp -o ${spv}
    DEPENDS ${shader_dir}/${name}.comp
    DEPFILE ${spv}.d
    COMMENT "glslc ${name}.comp"
    VERBATIM)
  # kRecordPairsSpirv, kTraceClustersSpirv, ...
  string(REPLACE "_" ";" parts ${name})
  set(symbol k)
  foreach(part IN LISTS parts)
    string(SUBSTRING ${part} 0 1 first)
    string(TOUPPER ${first} first)
    string(SUBSTRING ${part} 1 -1 rest)
    string(APPEND symbol ${first}${rest})
  endforeach()
  add_custom_command(OUTPUT ${gen_dir}/${name}_spv.h
    COMMAND ${CMAKE_COMMAND} -DIN=${spv} -DOUT=${gen_dir}/${name}_spv.h -DNAME=${symbol}Spirv
            -P ${PROJECT_SOURCE_DIR}/cmake/EmbedSpirv.cmake
    DEPENDS ${spv} ${PROJECT_SOURCE_DIR}/cmake/EmbedSpirv.cmake
    VERBATIM)
  list(APPEND headers ${gen_dir}/${name}_spv.h)
endforeach()
add_custom_target(ivm_gpu_kernels DEPENDS ${headers})

file(GLOB IVM_GPU_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(ivm_gpu STATIC ${IVM_GPU_SOURCES} ${headers})
add_dependencies(ivm_gpu ivm_gpu_kernels)
target_include_directories(ivm_gpu PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${gen_dir} ${Vulkan_INCLUDE_DIRS})
target_link_libraries(ivm_gpu PUBLIC ivm_tracer ${CMAKE_DL_LIBS})
target_compile_definitions(ivm_gpu PUBLIC IVM_HAVE_VULKAN=1)
# Vulkan structs are initialised as {sType} with the rest zero, the idiom its headers are made for.
target_compile_options(ivm_gpu PRIVATE -Wall -Wextra -Wno-missing-field-initializers)
