# What the consumer ctest scripts share (install_and_build_examples.cmake, superbuild_test.cmake):
# run a command or fail with its output, match an output, and the generator the consumers use.

# run(COMMAND...): fails the test with the command's output unless it exits 0; its stdout is then
# in last_output.
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

# expect(TEXT REGEX WHAT): fails the test naming WHAT unless TEXT matches REGEX.
function(expect text regex what)
  if(NOT text MATCHES "${regex}")
    message(FATAL_ERROR "${what}: expected output matching '${regex}', got:\n${text}")
  endif()
endfunction()

# Ninja when there is one, as rasr's own build.
set(generator)
find_program(ninja ninja)
if(ninja)
  set(generator -G Ninja)
endif()
