find_package(Catch2 2 REQUIRED)
add_library(rasr_catch_main STATIC catch_main.cpp)
target_link_libraries(rasr_catch_main PUBLIC Catch2::Catch2)

rasr_add_test(stacker LIBS rasr::io)
rasr_add_test(calibrator LIBS rasr::io)
rasr_add_test(heading LIBS rasr::io)
rasr_add_test(config LIBS rasr::io)
rasr_add_test(calibrate_tool LIBS rasr::io)

# The package really works: install into a prefix and build examples/ against it.
add_test(NAME install_and_build_examples
  COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBINARY_DIR=${PROJECT_BINARY_DIR}
    -P ${PROJECT_SOURCE_DIR}/tests/install_and_build_examples.cmake)
set_tests_properties(install_and_build_examples PROPERTIES TIMEOUT 1200)
