# A navigator-only consumer of a BUILD_SHARED_LIBS install (tests/install_and_build_examples.cmake
# configures it with every private dependency of rasr disabled, CMAKE_DISABLE_FIND_PACKAGE_<name>,
# and runs it, the header-only core's Eigen, xtensor and nlohmann-json included):
# find_package(rasr COMPONENTS navigator) must look none of them up, and rasr::navigator must pass
# on no library at all. The program is the superbuild's host (tests/superbuild/host.cpp): one
# pair, every path explicit.
cmake_minimum_required(VERSION 3.20)
project(rasr_shared_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(rasr CONFIG REQUIRED COMPONENTS navigator)
if(NOT rasr_SHARED_NAVIGATOR)
  message(FATAL_ERROR "this rasr install has no shared navigator (build it with -DBUILD_SHARED_LIBS=ON)")
endif()
get_target_property(type rasr::navigator TYPE)
get_target_property(interface rasr::navigator INTERFACE_LINK_LIBRARIES)
if(NOT type STREQUAL "SHARED_LIBRARY" OR interface)
  message(FATAL_ERROR "rasr::navigator is a ${type} passing on '${interface}' (want a SHARED_LIBRARY passing on nothing)")
endif()
# Nothing private was looked up for it (the package's other imported targets, rasr::io and the
# rest, are defined all the same; linked, they would need their own dependencies).
foreach(target torch c10 DNNL::dnnl OpenMP::OpenMP_CXX opencv_core PkgConfig::LIBZIP ZLIB::ZLIB fmt::fmt xtensor-blas
        rasr::backbone Eigen3::Eigen xtensor xtl nlohmann_json::nlohmann_json)
  if(TARGET ${target})
    message(FATAL_ERROR "find_package(rasr COMPONENTS navigator) defined ${target}")
  endif()
endforeach()

add_executable(host ${CMAKE_CURRENT_SOURCE_DIR}/../superbuild/host.cpp)
target_link_libraries(host PRIVATE rasr::navigator)
set_target_properties(host PROPERTIES NO_SYSTEM_FROM_IMPORTED ON)
target_compile_options(host PRIVATE -Wall -Wextra -Wpedantic -Werror)
