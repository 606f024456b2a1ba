# A host project that adds rasr with add_subdirectory, as a navigation stack's superbuild would,
# and builds one program against rasr::navigator (tests/superbuild_test.cmake runs it). It checks
# that rasr, not being the top-level project, forced nothing on it and built only its libraries.
cmake_minimum_required(VERSION 3.20)
project(rasr_superbuild LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

add_subdirectory(${RASR_SOURCE_DIR} rasr)

# Nothing forced or cached for the host.
if(NOT "${CMAKE_BUILD_TYPE}" STREQUAL "${HOST_BUILD_TYPE}")
  message(FATAL_ERROR "rasr changed the host's CMAKE_BUILD_TYPE to '${CMAKE_BUILD_TYPE}'")
endif()
if(DEFINED CACHE{Python3_EXECUTABLE})
  message(FATAL_ERROR "rasr cached Python3_EXECUTABLE for the host build")
endif()
# Only the libraries: no tools, tests, benchmarks, examples, Python module or fit, hence none of
# CLI11, NLopt, GLPK.
foreach(target rasr-calibrate rasr-bench-heads test_cli_tool calibrate_pair _rasr rasr_fit rasr_cli CLI11::CLI11 NLopt::nlopt
        rasr::glpk)
  if(TARGET ${target})
    message(FATAL_ERROR "rasr as a subproject defined ${target}")
  endif()
endforeach()
foreach(option RASR_BUILD_TOOLS RASR_BUILD_TESTS RASR_BUILD_BENCH RASR_BUILD_EXAMPLES RASR_BUILD_FIT)
  if(${option})
    message(FATAL_ERROR "${option} defaults ON in a subproject")
  endif()
endforeach()

add_executable(host host.cpp)
# BUILD_SHARED_LIBS=ON (the host's choice, which rasr follows): the shared librasr_navigator.so.
if(BUILD_SHARED_LIBS)
  target_link_libraries(host PRIVATE rasr::navigator_shared)
else()
  target_link_libraries(host PRIVATE rasr::navigator)
endif()
