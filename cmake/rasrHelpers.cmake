# Small helpers so that each component declares its library, tools, tests and benchmarks in one
# line each, and installation/export picks them up without a central list.

# rasr_add_library(io SOURCES a.cpp b.cpp PUBLIC deps... PRIVATE deps...)
#   -> target rasr_io, alias rasr::io, exported as rasr::io. Always a static archive, whatever
#   BUILD_SHARED_LIBS says: the shared library is librasr_navigator.so (src/navigator).
function(rasr_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  add_library(rasr_${name} STATIC ${ARG_SOURCES})
  add_library(rasr::${name} ALIAS rasr_${name})
  set_target_properties(rasr_${name} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME rasr_${name})
  target_link_libraries(rasr_${name} PUBLIC rasr::rasr ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE})
  target_compile_options(rasr_${name} PRIVATE -Wall -Wextra)
  # Hidden symbols in every build, static or shared (rasr/export.hpp): the objects are then the
  # same in both, so librasr_navigator.so (BUILD_SHARED_LIBS) links the archives' objects and a
  # second, shared build hits the first one's ccache entries.
  set_target_properties(rasr_${name} PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  set_property(GLOBAL APPEND PROPERTY RASR_LIBRARIES rasr_${name})
endfunction()

# rasr_add_tool(rasr-calibrate SOURCES tools/calibrate.cpp LIBS rasr::io)
function(rasr_add_tool name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE rasr::rasr ${ARG_LIBS} rasr_cli CLI11::CLI11)
  target_compile_options(${name} PRIVATE -Wall -Wextra)
  set_property(GLOBAL APPEND PROPERTY RASR_TOOLS ${name})
endfunction()

# rasr_add_test(stacker LIBS ...) builds tests/test_stacker.cpp as test_stacker, registered
# with ctest; tests/build_paths.hpp's RASR_TEST_DATA points at tests/data, RASR_BIN_DIR at the
# tools and RASR_SOURCE_DIR at the source tree.
function(rasr_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS" ${ARGN})
  if(NOT ARG_SOURCES)
    set(ARG_SOURCES test_${name}.cpp)
  endif()
  add_executable(test_${name} ${ARG_SOURCES})
  target_link_libraries(test_${name} PRIVATE rasr_catch_main rasr::rasr ${ARG_LIBS})
  target_compile_options(test_${name} PRIVATE -Wall -Wextra)
  add_test(NAME ${name} COMMAND test_${name})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  set_tests_properties(${name} PROPERTIES TIMEOUT ${ARG_TIMEOUT})
endfunction()

# rasr_add_bench(rasr-bench-calibrate SOURCES bench/calibrate.cpp LIBS rasr::io)
function(rasr_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  # rasr_cli: the tools' --version, exit codes and usage errors (the CLI rule covers these too).
  target_link_libraries(${name} PRIVATE rasr::rasr ${ARG_LIBS} rasr_cli CLI11::CLI11)
  set_property(GLOBAL APPEND PROPERTY RASR_TOOLS ${name})
  set_property(GLOBAL APPEND PROPERTY RASR_BENCHES ${name})
endfunction()
