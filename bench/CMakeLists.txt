# Benchmarks print JSON and a table; they are not tests and never run in the default test suite.
find_package(benchmark REQUIRED)
add_executable(bench_loader bench_loader.cpp)
target_link_libraries(bench_loader PRIVATE ivm_core benchmark::benchmark)
add_executable(bench_tracer bench_tracer.cpp)
target_link_libraries(bench_tracer PRIVATE ivm_tracer ivm_core benchmark::benchmark)
target_compile_definitions(bench_tracer PRIVATE IVM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Conversion speed (importMesh + prepareMesh + serializeIvm by phase) against OpenMesh's reader.
# ivm_core links OpenMesh privately, so the peer's library is linked here. The commit (and any
# uncommitted tracked files) is recorded at every build, not only at configure time; the binary also
# asks git at run time and says when HEAD has moved since it was built.
find_package(OpenMesh REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json REQUIRED)
add_custom_target(bench_convert_commit
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/bench_commit.h
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/bench_commit.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/bench_commit.h
  COMMENT "Recording the commit for bench_convert")
add_executable(bench_convert bench_convert.cpp)
add_dependencies(bench_convert bench_convert_commit)
target_include_directories(bench_convert PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(bench_convert PRIVATE ivm_core OpenMeshCore TBB::tbb nlohmann_json::nlohmann_json)
target_compile_definitions(bench_convert PRIVATE
  IVM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  IVM_BENCH_DEFAULT_MESH="${PROJECT_SOURCE_DIR}/../shared/meshes/scan/dragon_vrip.ply")
# -Wno-maybe-uninitialized: OpenMesh 9's Property.hh trips GCC 12's false positive when inlined here.
target_compile_options(bench_convert PRIVATE -Wall -Wextra -Wno-maybe-uninitialized)
# Per-stage CPU seconds on one thread, for before/after comparisons under load (docs/BENCHMARKS.md).
add_executable(bench_convert_stages bench_convert_stages.cpp)
target_link_libraries(bench_convert_stages PRIVATE ivm_core TBB::tbb)
target_compile_definitions(bench_convert_stages PRIVATE
  IVM_BENCH_DEFAULT_MESH="${PROJECT_SOURCE_DIR}/../shared/meshes/scan/dragon_vrip.ply")
target_compile_options(bench_convert_stages PRIVATE -Wall -Wextra)

# The reference tracer against Embree 3 in the same process (docs/BENCHMARKS.md, "Tracer vs Embree").
# Built only where Embree 3 is installed (libembree-dev). A smoke run on a tiny generated terrain is a
# CTest test, so that the program cannot rot; the real runs are never part of the test suite.
find_package(embree 3 QUIET)
if(embree_FOUND)
  add_executable(bench_embree bench_embree.cpp)
  add_dependencies(bench_embree bench_convert_commit)
  target_include_directories(bench_embree PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
  target_link_libraries(bench_embree PRIVATE ivm_tracer ivm_core embree TBB::tbb nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_embree PRIVATE IVM_SHARED_MESHES_DIR="${PROJECT_SOURCE_DIR}/../shared/meshes")
  target_compile_options(bench_embree PRIVATE -Wall -Wextra)
  if(IVM_BUILD_TESTS)
    add_test(NAME bench_embree_smoke COMMAND bench_embree --smoke)
    set_tests_properties(bench_embree_smoke PROPERTIES TIMEOUT 60 LABELS bench)
  endif()
endif()

# The Vulkan tracer against the CPU tracer on the same rays (scripts/gpu_bench.sh runs it on a GPU).
if(TARGET ivm_gpu)
  # The tests' simple BVHN builder, for files the converter wrote without BVHN (--simple-bvh).
  add_executable(bench_gpu bench_gpu.cpp ${PROJECT_SOURCE_DIR}/tests/support/simple_bvh.cpp)
  target_include_directories(bench_gpu PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(bench_gpu PRIVATE ivm_gpu ivm_tracer ivm_core TBB::tbb nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_gpu PRIVATE
    IVM_BENCH_DEFAULT_MESH="${PROJECT_SOURCE_DIR}/../shared/meshes/scan/dragon_vrip.ply")
  target_compile_options(bench_gpu PRIVATE -Wall -Wextra)
endif()
if(TARGET bench_gpu AND IVM_BUILD_TESTS)
  # A smoke run on the sample, so that the program cannot rot (exit 3, no Vulkan device: skipped).
  add_test(NAME bench_gpu_smoke
    COMMAND bench_gpu --mesh ${PROJECT_SOURCE_DIR}/samples/knot.obj --width 16 --height 12 --rays 256 --runs 1)
  set_tests_properties(bench_gpu_smoke PROPERTIES TIMEOUT 120 LABELS bench SKIP_RETURN_CODE 3)
endif()

# The scene renderer's estimators: RMSE against a high-sample reference (docs/RENDERING.md).
add_executable(bench_scenes bench_scenes.cpp ${PROJECT_SOURCE_DIR}/tests/support/scene_builder.cpp)
target_include_directories(bench_scenes PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(bench_scenes PRIVATE ivm_scene ivm_core nlohmann_json::nlohmann_json)
