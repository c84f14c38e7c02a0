cmake_minimum_required(VERSION 3.25)
project(ivm VERSION 0.1.0 DESCRIPTION "Inverse-vertex-matrix mesh preprocessing and ray tracing" LANGUAGES C CXX)

# The tool's version (above) and the file format's version (loader/ivm.h) are kept apart on purpose.
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_C_STANDARD 99)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(IVM_BUILD_TOOL "Build the ivm command and its libraries" ${PROJECT_IS_TOP_LEVEL})
option(IVM_BUILD_TESTS "Build the test suite" ${PROJECT_IS_TOP_LEVEL})
option(IVM_BUILD_BENCH "Build the benchmarks" ${PROJECT_IS_TOP_LEVEL})
option(IVM_BUILD_FUZZ "Build the libFuzzer target (needs clang)" OFF)
option(IVM_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)

if(IVM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# Contraction of a*b+c into one FMA changes results between two evaluations of "the same" expression;
# nothing in this project may depend on the compiler's choice, so it is off everywhere and any fused
# operation is written out explicitly (std::fma) where it is wanted.
add_compile_options($<$<COMPILE_LANGUAGE:C,CXX>:-ffp-contract=off>)

include(GNUInstallDirs)
add_subdirectory(loader)
if(IVM_BUILD_TOOL)
  add_subdirectory(tool)
  add_subdirectory(accuracy)
endif()
if(IVM_BUILD_TESTS AND IVM_BUILD_TOOL)
  enable_testing()
  add_subdirectory(tests)
endif()
if(IVM_BUILD_BENCH AND IVM_BUILD_TOOL)
  add_subdirectory(bench)
endif()

include(cmake/Packaging.cmake)
include(cmake/IvmConvert.cmake)
