# A consumer of an installed rasr that asks for its components by name and links every exported
# target (tests/install_and_build_examples.cmake builds and runs it). RASR_COMPONENTS lets the
# test also ask for a component that does not exist.
cmake_minimum_required(VERSION 3.20)
project(rasr_package_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

# Commas allowed (formats,io,...): a ';' does not survive the install test's run().
string(REPLACE "," ";" RASR_COMPONENTS "${RASR_COMPONENTS}")
if(NOT RASR_COMPONENTS)
  set(RASR_COMPONENTS formats io image heading backbone fit navigator)
endif()
find_package(rasr CONFIG REQUIRED COMPONENTS ${RASR_COMPONENTS})
foreach(component IN LISTS RASR_COMPONENTS)
  if(NOT rasr_${component}_FOUND)
    message(FATAL_ERROR "rasr_${component}_FOUND is not set")
  endif()
endforeach()

add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE rasr::rasr rasr::formats rasr::io rasr::image rasr::heading rasr::fit rasr::navigator)
# A BUILD_SHARED_LIBS install has no rasr::backbone: librasr_navigator.so holds and exports it.
if(NOT rasr_SHARED_NAVIGATOR)
  target_link_libraries(consumer PRIVATE rasr::backbone)
endif()

# rasr's headers hold to a strict consumer's flags: warnings are errors, and rasr's include
# folder is not a system one here (imported targets' folders are, by default, which hides them).
set_target_properties(consumer PROPERTIES NO_SYSTEM_FROM_IMPORTED ON)
target_compile_options(consumer PRIVATE -Wall -Wextra -Wpedantic -Werror)
