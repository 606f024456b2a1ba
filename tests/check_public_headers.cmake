# ctest script: the navigator's public headers include only what their API needs, so a consumer of
# the shared librasr_navigator.so needs no nlohmann-json, xtensor, xtl or Eigen (docs/library.md,
# "Static or shared"). Each header is compiled alone (-fsyntax-only -H, the C++ standard library
# and rasr's include dir only; those packages sit in /usr/include, so "not found" cannot be the
# test) and every file it opens is checked. A control header that does include them
# (rasr/backbone.hpp: nlohmann-json, xtensor) must be caught, so the scan cannot pass by seeing
# nothing.
#   cmake -DCXX=g++ -DINCLUDE_DIR=include -DWORK_DIR=/tmp/x -P tests/check_public_headers.cmake
set(headers rasr/navigator/navigator.hpp rasr/navigator/frames.hpp rasr/navigator/overlay.hpp)
set(control rasr/backbone.hpp)
set(forbidden "(^|/)(nlohmann|xtensor|xtensor-blas|xtl|eigen3|Eigen|unsupported/Eigen)/")
file(MAKE_DIRECTORY ${WORK_DIR})

# The files `header` opens, one per list item (the -H lines without their depth dots); `mode`
# -fsyntax-only (it must compile alone) or -E (preprocessing is enough: the control).
function(included_files header mode out)
  string(MAKE_C_IDENTIFIER ${header} name)
  set(tu ${WORK_DIR}/${name}.cpp)
  file(WRITE ${tu} "#include \"${header}\"\n")
  execute_process(COMMAND ${CXX} -std=c++17 ${mode} -H -I${INCLUDE_DIR} ${tu}
    RESULT_VARIABLE rc OUTPUT_VARIABLE stdout ERROR_VARIABLE trace)
  string(REPLACE "\n" ";" lines "${trace}")
  if(NOT rc EQUAL 0)
    list(FILTER lines EXCLUDE REGEX "^\\.+ ")
    list(JOIN lines "\n" errors)
    message(FATAL_ERROR "${header} does not compile on its own with only rasr's include dir:\n${errors}")
  endif()
  set(files)
  foreach(line IN LISTS lines)
    if(line MATCHES "^\\.+ (.+)$")
      list(APPEND files "${CMAKE_MATCH_1}")
    endif()
  endforeach()
  set(${out} ${files} PARENT_SCOPE)
endfunction()

included_files(${control} -E files)
list(FILTER files INCLUDE REGEX "${forbidden}")
if(NOT files)
  message(FATAL_ERROR "the scan found no xtensor or nlohmann header in ${control}, which includes them: "
                      "the check itself is broken (${CXX} -H)")
endif()

set(failures)
foreach(header IN LISTS headers)
  included_files(${header} -fsyntax-only files)
  if(NOT files MATCHES "rasr/export\\.hpp")
    message(FATAL_ERROR "${header}: the -H trace lists no rasr header; cannot check it")
  endif()
  set(bad ${files})
  list(FILTER bad INCLUDE REGEX "${forbidden}")
  if(bad)
    list(GET bad 0 first)
    list(LENGTH bad n)
    string(APPEND failures "\n  ${header} includes ${n} file(s) of nlohmann-json/xtensor/xtl/Eigen, first ${first}")
  endif()
endforeach()
if(failures)
  message(FATAL_ERROR "public navigator headers must not need nlohmann-json, xtensor, xtl or Eigen:${failures}")
endif()
list(LENGTH headers n)
message(STATUS "${n} navigator headers include no nlohmann-json, xtensor, xtl or Eigen")
