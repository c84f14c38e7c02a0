# Benchmarks print JSON and a table; they are not tests and never run in the default test suite.
find_package(benchmark REQUIRED)
add_executable(bench_loader bench_loader.cpp)
target_link_libraries(bench_loader PRIVATE ivm_core benchmark::benchmark)
