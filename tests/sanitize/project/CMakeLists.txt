cmake_minimum_required(VERSION 3.16)
project(ivm_sanitized_tests CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(GTest REQUIRED)
find_package(TBB REQUIRED)  # the writer copies and checksums sections in parallel
set(t ${IVM_ROOT}/tests)
add_executable(ivm_loader_tests_sanitized
  ${t}/loader_parse_test.cpp ${t}/loader_rules_test.cpp ${t}/loader_validate_test.cpp ${t}/loader_mutation_test.cpp
  ${t}/loader_parallel_test.cpp ${t}/support/tracer_meshes.cpp
  ${t}/spec_test.cpp ${t}/writer_test.cpp ${t}/support/example_file.cpp ${t}/support/loader_checks.cpp
  ${t}/support/simple_bvh.cpp
  ${IVM_ROOT}/tool/writer.cpp ${IVM_ROOT}/tool/validate_parallel.cpp ${IVM_ROOT}/tool/dump.cpp ${IVM_ROOT}/tool/loader_impl.cpp
  # fullExampleBytes() carries a BVHN: the BVH stage and its builders, sanitized too
  ${IVM_ROOT}/tool/stages/build_bvh.cpp ${IVM_ROOT}/tool/wide_bvh.cpp ${IVM_ROOT}/tool/bvh.cpp)
target_include_directories(ivm_loader_tests_sanitized PRIVATE ${IVM_ROOT}/loader ${IVM_ROOT}/tool ${t})
target_compile_definitions(ivm_loader_tests_sanitized PRIVATE IVM_SOURCE_DIR="${IVM_ROOT}")
target_compile_options(ivm_loader_tests_sanitized PRIVATE -fsanitize=address,undefined -fno-sanitize-recover=all
  -fno-omit-frame-pointer -ffp-contract=off)
target_link_options(ivm_loader_tests_sanitized PRIVATE -fsanitize=address,undefined)
target_link_libraries(ivm_loader_tests_sanitized PRIVATE GTest::gtest GTest::gtest_main TBB::tbb)
