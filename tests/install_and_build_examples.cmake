# ctest script: install the built project into a scratch prefix, configure examples/ against it
# with find_package(rasr CONFIG REQUIRED), build them and run each one that runs standalone.
set(prefix ${BINARY_DIR}/test-install)
set(examples_build ${BINARY_DIR}/test-examples)
file(REMOVE_RECURSE ${prefix} ${examples_build})

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

run(${CMAKE_COMMAND} --install ${BINARY_DIR} --prefix ${prefix})
foreach(required include/rasr/calibration.hpp lib/cmake/rasr/rasrConfig.cmake
        share/rasr/models/rasr-pairuav-2026/lastmeter_config.json bin/rasr-calibrate)
  if(NOT EXISTS ${prefix}/${required})
    message(FATAL_ERROR "install is missing ${required}")
  endif()
endforeach()

set(generator)
find_program(ninja ninja)
if(ninja)
  set(generator -G Ninja)
endif()
run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/examples -B ${examples_build} ${generator}
    -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${prefix})
run(${CMAKE_COMMAND} --build ${examples_build} --parallel 2)

# The installed example finds the installed models next to its prefix only through the
# library's search path, so point it there explicitly as an embedding application would.
set(ENV{RASR_MODELS_DIR} ${prefix}/share/rasr/models)
run(${examples_build}/calibrate_pair)
# Row 1 of tests/data/calibration/expected/result.txt.
if(NOT last_output MATCHES "\"heading_deg\": -180.000000, \"distance_m\": 92.500000")
  message(FATAL_ERROR "calibrate_pair printed an unexpected command: ${last_output}")
endif()
message(STATUS "installed package works: ${last_output}")
