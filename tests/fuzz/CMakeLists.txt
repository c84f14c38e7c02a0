# The loader's libFuzzer target. The main build may use gcc, so the target is built by clang inside
# the test (run_fuzzer.sh), which then fuzzes for IVM_FUZZ_SECONDS from corpus/ and fails on any
# crash or sanitizer report. Skipped (exit 77) where clang cannot link libFuzzer.
#   ctest -L fuzz                                   the default, short run
#   cmake -DIVM_FUZZ_SECONDS=600 . && ctest -L fuzz  a longer one
set(IVM_FUZZ_SECONDS 20 CACHE STRING "Seconds the fuzz_loader test fuzzes for")
find_program(IVM_FUZZ_CLANG NAMES clang clang-14)

if(IVM_FUZZ_CLANG)
  add_test(NAME fuzz_loader
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh ${IVM_FUZZ_CLANG} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_loader.c
            ${CMAKE_CURRENT_SOURCE_DIR}/../../loader ${CMAKE_CURRENT_SOURCE_DIR}/corpus
            ${CMAKE_CURRENT_BINARY_DIR}/fuzz_loader ${IVM_FUZZ_SECONDS})
  math(EXPR fuzz_timeout "${IVM_FUZZ_SECONDS} + 120")
  set_tests_properties(fuzz_loader PROPERTIES LABELS "fuzz;loader" SKIP_RETURN_CODE 77 TIMEOUT ${fuzz_timeout})
endif()

# With IVM_BUILD_FUZZ=ON and clang as the build's compiler, also a plain build target for long runs.
if(IVM_BUILD_FUZZ AND CMAKE_C_COMPILER_ID MATCHES "Clang")
  add_executable(ivm_fuzz_loader fuzz_loader.c)
  target_include_directories(ivm_fuzz_loader PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../loader)
  target_compile_options(ivm_fuzz_loader PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
  target_link_options(ivm_fuzz_loader PRIVATE -fsanitize=fuzzer,address,undefined)
endif()
