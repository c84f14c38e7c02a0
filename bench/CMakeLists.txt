# Benchmarks print JSON and a table; they are not tests and never run in the default test suite.
find_package(benchmark REQUIRED)
add_executable(bench_loader bench_loader.cpp)
target_link_libraries(bench_loader PRIVATE ivm_core benchmark::benchmark)
add_executable(bench_tracer bench_tracer.cpp)
target_link_libraries(bench_tracer PRIVATE ivm_tracer ivm_core benchmark::benchmark)
target_compile_definitions(bench_tracer PRIVATE IVM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
