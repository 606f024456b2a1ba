cmake_minimum_required(VERSION 3.20)
# One version, kept in include/rasr/version.hpp.
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/include/rasr/version.hpp rasr_version_lines
     REGEX "^#define RASR_VERSION_(MAJOR|MINOR|PATCH) [0-9]+$")
foreach(line IN LISTS rasr_version_lines)
  string(REGEX REPLACE "^#define RASR_VERSION_([A-Z]+) ([0-9]+)$" "\\1;\\2" pair "${line}")
  list(GET pair 0 part)
  list(GET pair 1 number)
  set(rasr_version_${part} ${number})
endforeach()
project(rasr VERSION ${rasr_version_MAJOR}.${rasr_version_MINOR}.${rasr_version_PATCH} DESCRIPTION "Range-Aware Scale Recovery for metric UAV navigation" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# As a subproject (add_subdirectory, FetchContent) rasr is a quiet guest: it forces nothing on
# the parent build and builds only its libraries unless asked (every option is RASR_-prefixed).
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(RASR_IS_TOP_LEVEL ON)
else()
  set(RASR_IS_TOP_LEVEL OFF)
endif()
if(RASR_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  # LibTorch and Eigen code is unusably slow unoptimised; Release is rasr's own default.
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(RASR_BUILD_TOOLS "Build the rasr-* tools" ${RASR_IS_TOP_LEVEL})
option(RASR_BUILD_TESTS "Build the Catch2 tests" ${RASR_IS_TOP_LEVEL})
option(RASR_BUILD_BENCH "Build the benchmarks" ${RASR_IS_TOP_LEVEL})
option(RASR_INSTALL_BENCH "Install the rasr-bench-* benchmarks with the tools" OFF)
option(RASR_BUILD_EXAMPLES "Build examples/ with the main build (into bin/)" ${RASR_IS_TOP_LEVEL})
# rasr::fit (calibration fitting) is the one component that needs NLopt and GLPK.
option(RASR_BUILD_FIT "Build rasr::fit (NLopt, GLPK) and rasr-fit" ${RASR_IS_TOP_LEVEL})
if(RASR_BUILD_TESTS AND NOT RASR_BUILD_FIT)
  message(FATAL_ERROR "RASR_BUILD_TESTS=ON needs RASR_BUILD_FIT=ON (the tests cover rasr::fit)")
endif()
option(RASR_WITH_TORCH "Build the LibTorch backbone, head training and navigator" ON)
if(RASR_IS_TOP_LEVEL)
  # CMake's own switch: ON adds librasr_navigator.so (src/navigator/CMakeLists.txt, docs/library.md).
  option(BUILD_SHARED_LIBS "Build and install rasr::navigator as a shared library" OFF)
endif()
option(RASR_FUZZ_ENGINE "Build the libFuzzer targets in fuzz/ (clang; see scripts/fuzz.sh)" OFF)
# The `rasr` Python module (python/). AUTO (the default) builds it whenever Python 3 with NumPy and
# pybind11 are found, checked again at every configure: the demo's first configure runs before
# test.sh installs them, and an option would keep that first answer cached.
if(RASR_IS_TOP_LEVEL)
  set(rasr_python_default AUTO)
else()
  set(rasr_python_default OFF)
endif()
set(RASR_BUILD_PYTHON ${rasr_python_default} CACHE STRING "Build the rasr Python module (pybind11, NumPy): AUTO, ON or OFF")
set_property(CACHE RASR_BUILD_PYTHON PROPERTY STRINGS AUTO ON OFF)
include(cmake/rasrPython.cmake)
if(RASR_BUILD_PYTHON STREQUAL "AUTO")
  set(RASR_WITH_PYTHON ${RASR_PYTHON_AVAILABLE})
elseif(RASR_BUILD_PYTHON)
  set(RASR_WITH_PYTHON ON)
else()
  set(RASR_WITH_PYTHON OFF)
endif()

find_program(RASR_CCACHE ccache)
if(RASR_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${RASR_CCACHE})
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)

include(GNUInstallDirs)
include(cmake/rasrDependencies.cmake)
include(cmake/rasrHelpers.cmake)

# Header-only core: stacker, calibrator, heading, descriptor, heads.
add_library(rasr INTERFACE)
add_library(rasr::rasr ALIAS rasr)
target_include_directories(rasr INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# Public headers use Eigen (heads, estimators), xtensor (arrays) and nlohmann-json (config
# values); consumers get them through rasr::rasr. BLAS/LAPACK (xtensor-blas) only come with
# rasr::heading, the compiled ridge heading fit.
target_link_libraries(rasr INTERFACE Eigen3::Eigen xtensor nlohmann_json::nlohmann_json)
target_compile_features(rasr INTERFACE cxx_std_17)

# Where the bundled released artifacts live, in the tree and once installed.
set(RASR_MODELS_SOURCE_DIR ${PROJECT_SOURCE_DIR}/models)
set(RASR_MODELS_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/rasr/models)

add_subdirectory(src)
if(RASR_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
if(RASR_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(RASR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(RASR_BUILD_TESTS OR RASR_FUZZ_ENGINE)
  add_subdirectory(fuzz)
endif()
if(RASR_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
# After enable_testing(): the module registers its pytest suite.
if(RASR_WITH_PYTHON)
  add_subdirectory(python)
endif()

include(cmake/rasrInstall.cmake)
