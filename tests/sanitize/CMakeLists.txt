# The sanitizer build of the tests: the loader's and the writer's GoogleTest suites compiled with
# AddressSanitizer and UndefinedBehaviorSanitizer in a small separate build (project/), then run.
# Only what the loader's tests need is built (no CGAL or OpenMesh; TBB for the writer), so it fits the default run;
# scripts/sanitize.sh --all builds the whole suite with the sanitizers.
find_program(IVM_NINJA ninja)
add_test(NAME sanitize_loader_tests
  COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/project
    -DPROJECT_ROOT=${PROJECT_SOURCE_DIR}
    -DBUILD_DIR=${CMAKE_CURRENT_BINARY_DIR}/build
    -DCXX=${CMAKE_CXX_COMPILER}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/run_sanitized.cmake)
set_tests_properties(sanitize_loader_tests PROPERTIES TIMEOUT 900 LABELS "sanitize;loader")
