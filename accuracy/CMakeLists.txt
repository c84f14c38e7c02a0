# ivm_accuracy: the accuracy study (variants, exact reference, ray sets, report). Used by
# `ivm bench accuracy` and by the tests. The AVX2 kernels select their ISA per function (simd_kernels.cpp).
find_package(PkgConfig REQUIRED)
pkg_check_modules(GMPXX REQUIRED IMPORTED_TARGET gmpxx)
file(GLOB IVM_ACCURACY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(ivm_accuracy STATIC ${IVM_ACCURACY_SOURCES})
target_include_directories(ivm_accuracy PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ivm_accuracy PUBLIC ivm_core ivm_tracer PRIVATE PkgConfig::GMPXX)
target_compile_options(ivm_accuracy PRIVATE -Wall -Wextra)
find_package(embree 3 QUIET)
if(embree_FOUND)
  target_link_libraries(ivm_accuracy PRIVATE embree)
  target_compile_definitions(ivm_accuracy PRIVATE IVM_HAVE_EMBREE=1)
endif()
