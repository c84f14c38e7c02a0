# Installs the project into a scratch prefix and builds a small consumer against it twice: once with
# find_package(ivm CONFIG), once with pkg-config. Then the consumer parses the checked-in example.
add_test(NAME consumer_installed_package
  COMMAND ${CMAKE_COMMAND}
    -DIVM_BINARY_DIR=${PROJECT_BINARY_DIR}
    -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/project
    -DSCRATCH_DIR=${CMAKE_CURRENT_BINARY_DIR}/scratch
    -DEXAMPLE_FILE=${PROJECT_SOURCE_DIR}/tests/data/example.ivm
    -DSAMPLE_MESH=${PROJECT_SOURCE_DIR}/samples/knot.obj
    -P ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.cmake)
set_tests_properties(consumer_installed_package PROPERTIES TIMEOUT 300)
