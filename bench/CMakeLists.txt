# Benchmarks print JSON and a table; they are not tests and never run in the default test suite.
find_package(benchmark REQUIRED)
add_executable(bench_loader bench_loader.cpp)
target_link_libraries(bench_loader PRIVATE ivm_core benchmark::benchmark)
add_executable(bench_tracer bench_tracer.cpp)
target_link_libraries(bench_tracer PRIVATE ivm_tracer ivm_core benchmark::benchmark)
target_compile_definitions(bench_tracer PRIVATE IVM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Conversion speed (importMesh + prepareMesh + serializeIvm by phase) against OpenMesh's reader.
# ivm_core links OpenMesh privately, so the peer's library is linked here. The commit is recorded at
# configure time; the binary also asks git at run time and prints both.
find_package(OpenMesh REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json REQUIRED)
execute_process(COMMAND git rev-parse --short HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
  OUTPUT_VARIABLE IVM_BENCH_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT IVM_BENCH_GIT_COMMIT)
  set(IVM_BENCH_GIT_COMMIT unknown)
endif()
add_executable(bench_convert bench_convert.cpp)
target_link_libraries(bench_convert PRIVATE ivm_core OpenMeshCore TBB::tbb nlohmann_json::nlohmann_json)
target_compile_definitions(bench_convert PRIVATE
  IVM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  IVM_BENCH_DEFAULT_MESH="${PROJECT_SOURCE_DIR}/../shared/meshes/scan/dragon_vrip.ply"
  IVM_BENCH_GIT_COMMIT="${IVM_BENCH_GIT_COMMIT}")
# -Wno-maybe-uninitialized: OpenMesh 9's Property.hh trips GCC 12's false positive when inlined here.
target_compile_options(bench_convert PRIVATE -Wall -Wextra -Wno-maybe-uninitialized)
