# Tables and the dataset pipeline without LibTorch: configs, CSV, feature tables, head files,
# the dataset walk, calibrate_files, progress (model formats: rasr::formats).
file(GLOB rasr_io_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
rasr_add_library(io SOURCES ${rasr_io_sources}
  PUBLIC rasr::formats fmt::fmt nlohmann_json::nlohmann_json Threads::Threads)
add_dependencies(rasr_io rasr_git_commit)
# Only version.cpp sees the generated folder: the other sources' command lines stay the same in
# every build folder (ccache hits across builds and superbuilds).
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/version.cpp PROPERTIES INCLUDE_DIRECTORIES ${RASR_GIT_HEADER_DIR})
target_compile_definitions(rasr_io PRIVATE
  RASR_INSTALLED_MODELS_DIR="${CMAKE_INSTALL_PREFIX}/${RASR_MODELS_INSTALL_DIR}")
# Relocatable install: consumers of the exported target learn where the package they found keeps
# its models ($<INSTALL_PREFIX> becomes the prefix computed from rasrTargets.cmake's location);
# see rasr/io/paths.hpp.
target_compile_definitions(rasr_io INTERFACE
  $<INSTALL_INTERFACE:RASR_PACKAGE_MODELS_DIR="$<INSTALL_PREFIX>/${RASR_MODELS_INSTALL_DIR}">)

# The build tree mirrors the install layout so tools find bundled models next to bin/.
file(COPY ${RASR_MODELS_SOURCE_DIR}/ DESTINATION ${PROJECT_BINARY_DIR}/share/rasr/models)
