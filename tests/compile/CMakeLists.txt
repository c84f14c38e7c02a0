# The single header in every language and mode it promises (loader/ivm.h: "compiles as strict C99 and
# as C++17"): each check is a CTest test that runs a compiler on it with warnings as errors, once with
# gcc and once with clang where installed, with and without IVM_LOADER_IMPLEMENTATION; GLSL through
# glslc when present. Plus a strict C99 program that reads tests/data/example.ivm, and the proof that
# the loader never allocates (zero_alloc.c, undefined_symbols.cmake).
set(IVM_LOADER_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../loader)
set(IVM_EXAMPLE_FILE ${CMAKE_CURRENT_SOURCE_DIR}/../data/example.ivm)

find_program(IVM_GCC NAMES gcc)
find_program(IVM_GXX NAMES g++)
find_program(IVM_CLANG NAMES clang clang-14)
find_program(IVM_CLANGXX NAMES clang++ clang++-14)

set(c_compilers ${CMAKE_C_COMPILER})
set(cxx_compilers ${CMAKE_CXX_COMPILER})
foreach(cc IN ITEMS ${IVM_GCC} ${IVM_CLANG})
  list(APPEND c_compilers ${cc})
endforeach()
foreach(cxx IN ITEMS ${IVM_GXX} ${IVM_CLANGXX})
  list(APPEND cxx_compilers ${cxx})
endforeach()

# One test per (language, compiler, mode); compilers found twice (the build's own is gcc) run once.
set(seen "")
function(ivm_header_check language std flags compiler)
  get_filename_component(real ${compiler} REALPATH)
  get_filename_component(id ${real} NAME)
  if(id MATCHES "clang")
    set(id clang)
  elseif(id MATCHES "gcc|g\\+\\+")
    set(id gcc)
  else()
    string(MAKE_C_IDENTIFIER "${id}" id)
  endif()
  if("${language}:${real}" IN_LIST seen)
    return()
  endif()
  set(seen ${seen} "${language}:${real}" PARENT_SCOPE)
  set(ext c)
  if(language STREQUAL "cxx17")
    set(ext cpp)
  endif()
  foreach(mode plain impl)
    set(name compile_${language}_${id}_${mode})
    add_test(NAME ${name}
      COMMAND ${compiler} -std=${std} ${flags} -O2 -I${IVM_LOADER_DIR}
              -c ${CMAKE_CURRENT_SOURCE_DIR}/header_${mode}.${ext} -o ${CMAKE_CURRENT_BINARY_DIR}/${name}.o)
    set_tests_properties(${name} PROPERTIES LABELS "compile;loader")
  endforeach()
endfunction()

foreach(cc IN LISTS c_compilers)
  ivm_header_check(c99 c99 "-pedantic;-Wall;-Wextra;-Werror" ${cc})
endforeach()
foreach(cxx IN LISTS cxx_compilers)
  ivm_header_check(cxx17 c++17 "-pedantic;-Wall;-Wextra;-Werror" ${cxx})
endforeach()

# A C99 consumer program, built like any user's (strict C99, no extensions, warnings as errors).
add_executable(ivm_read_example_c99 read_example.c)
target_include_directories(ivm_read_example_c99 PRIVATE ${IVM_LOADER_DIR})
set_target_properties(ivm_read_example_c99 PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(ivm_read_example_c99 PRIVATE -pedantic -Wall -Wextra -Werror)
add_test(NAME c99_reads_example COMMAND ivm_read_example_c99 ${IVM_EXAMPLE_FILE})
set_tests_properties(c99_reads_example PROPERTIES LABELS "compile;loader")

# Zero allocations: dynamically (every allocation of the process counted around each call) and
# statically (the implementation's object file references no allocator).
add_executable(ivm_zero_alloc zero_alloc.c)
target_include_directories(ivm_zero_alloc PRIVATE ${IVM_LOADER_DIR})
add_test(NAME loader_allocates_nothing COMMAND ivm_zero_alloc ${IVM_EXAMPLE_FILE})
set_tests_properties(loader_allocates_nothing PROPERTIES LABELS "loader")

find_program(IVM_NM NAMES nm)
if(IVM_NM)
  add_test(NAME loader_undefined_symbols
    COMMAND ${CMAKE_COMMAND} -DCC=${CMAKE_C_COMPILER} -DNM=${IVM_NM} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/header_impl.c
            -DINC=${IVM_LOADER_DIR} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/loader_symbols.o
            -P ${CMAKE_CURRENT_SOURCE_DIR}/undefined_symbols.cmake)
  set_tests_properties(loader_undefined_symbols PROPERTIES LABELS "compile;loader")
endif()

# The GPU side: a compute shader that includes the header with IVM_GLSL defined.
find_program(IVM_GLSLC NAMES glslc)
if(IVM_GLSLC)
  add_test(NAME compile_glsl_glslc
    COMMAND ${IVM_GLSLC} -I${IVM_LOADER_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/ivm_layout.comp
            -o ${CMAKE_CURRENT_BINARY_DIR}/ivm_layout.spv)
  set_tests_properties(compile_glsl_glslc PROPERTIES LABELS "compile;loader")
endif()

# The GPU triangle test's float arithmetic is pinned (NoContraction, GLSL `precise`) in its SPIR-V:
# lavapipe never fuses, so only this check sees a lost `precise` (cmake/CheckNoContraction.cmake).
if(IVM_GLSLC)
  add_test(NAME gpu_triangle_test_is_precise
    COMMAND ${CMAKE_COMMAND} -DGLSLC=${IVM_GLSLC} -DSHADER=${PROJECT_SOURCE_DIR}/gpu/shaders/record_pairs.comp
            "-DINCLUDES=${IVM_LOADER_DIR}|${PROJECT_SOURCE_DIR}/gpu/shaders" -DOUT=${CMAKE_CURRENT_BINARY_DIR}/record_pairs_check.spvasm
            -P ${PROJECT_SOURCE_DIR}/cmake/CheckNoContraction.cmake)
  set_tests_properties(gpu_triangle_test_is_precise PROPERTIES LABELS "compile;gpu")
  # The same for the watertight test (gpu/shaders/watertight.glsl, through its pair kernel).
  add_test(NAME gpu_watertight_test_is_precise
    COMMAND ${CMAKE_COMMAND} -DGLSLC=${IVM_GLSLC} -DSHADER=${PROJECT_SOURCE_DIR}/gpu/shaders/watertight_pairs.comp
            "-DINCLUDES=${IVM_LOADER_DIR}|${PROJECT_SOURCE_DIR}/gpu/shaders" -DOUT=${CMAKE_CURRENT_BINARY_DIR}/watertight_pairs_check.spvasm
            -P ${PROJECT_SOURCE_DIR}/cmake/CheckNoContraction.cmake)
  set_tests_properties(gpu_watertight_test_is_precise PROPERTIES LABELS "compile;gpu")
endif()
