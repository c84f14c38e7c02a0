# One GoogleTest binary; test files mirror the sources they test (writer_test.cpp tests writer.cpp).
find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB IVM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cpp)
# The Vulkan tests are a binary of their own (below), small enough to carry to a GPU machine.
list(FILTER IVM_TEST_SOURCES EXCLUDE REGEX "/gpu_test\\.cpp$")
add_executable(ivm_tests ${IVM_TEST_SOURCES})
target_include_directories(ivm_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ivm_tests PRIVATE ivm_core ivm_tracer ivm_accuracy GTest::gtest GTest::gtest_main)
target_compile_definitions(ivm_tests PRIVATE
  IVM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  IVM_SHARED_MESHES_DIR="${PROJECT_SOURCE_DIR}/../shared/meshes"
  IVM_BINARY="$<TARGET_FILE:ivm>")
add_dependencies(ivm_tests ivm)

# ivm_gpu_tests: the Vulkan tracer against the CPU one (tests/gpu_test.cpp), on lavapipe in CI and on
# a real GPU through scripts/gpu_bench.sh. Without the Vulkan backend it is built with one test that
# says so (skipped).
file(GLOB IVM_TEST_SUPPORT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cpp)
add_executable(ivm_gpu_tests gpu_test.cpp ${IVM_TEST_SUPPORT_SOURCES})
target_include_directories(ivm_gpu_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ivm_gpu_tests PRIVATE ivm_core ivm_tracer GTest::gtest GTest::gtest_main)
if(TARGET ivm_gpu)
  target_link_libraries(ivm_gpu_tests PRIVATE ivm_gpu)
endif()
target_compile_definitions(ivm_gpu_tests PRIVATE
  IVM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  IVM_SHARED_MESHES_DIR="${PROJECT_SOURCE_DIR}/../shared/meshes"
  IVM_BINARY="$<TARGET_FILE:ivm>")
add_dependencies(ivm_gpu_tests ivm)
gtest_discover_tests(ivm_gpu_tests DISCOVERY_TIMEOUT 60)
# tests/scene_test.cpp writes OpenVDB volumes of its own.
find_package(Imath CONFIG REQUIRED)
target_link_libraries(ivm_tests PRIVATE ivm_scene ${IVM_OPENVDB_LIBRARY} Imath::Imath)
gtest_discover_tests(ivm_tests DISCOVERY_TIMEOUT 60)

# Further test groups (each directory owns its CMakeLists.txt).
foreach(dir compile fuzz consumer sanitize)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# The peer tracer for tests/embree_test.cpp (skipped without it).
find_package(embree 3 QUIET)
if(embree_FOUND)
  target_link_libraries(ivm_tests PRIVATE embree)
  target_compile_definitions(ivm_tests PRIVATE IVM_HAVE_EMBREE=1)
endif()
