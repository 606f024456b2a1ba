# The per-pair API (rasr::Navigator). No LibTorch here: the backbone hides it behind its own API.
file(GLOB rasr_navigator_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
rasr_add_library(navigator SOURCES ${rasr_navigator_sources}
  PUBLIC rasr::backbone rasr::image rasr::io rasr::heading opencv_core opencv_imgproc nlohmann_json::nlohmann_json
  PRIVATE opencv_imgcodecs)

# BUILD_SHARED_LIBS=ON: librasr_navigator.so, the front door as one shared library, installed as
# rasr::navigator (rasr::navigator_shared in this build). It holds the navigator's objects and,
# linked privately, the archives below it (backbone, image, heading, io, formats) with every
# private dependency (LibTorch, oneDNN, OpenMP, OpenCV, libzip, zlib, fmt, BLAS): a consumer
# links it alone and finds none of them. Hidden visibility leaves only RASR_API exported
# (tests/check_exports.cmake). The tools, tests, benchmarks and the Python module keep linking
# the archives: they use more than the exported API, and one copy of each component's state.
if(BUILD_SHARED_LIBS)
  add_library(rasr_navigator_shared SHARED $<TARGET_OBJECTS:rasr_navigator>)
  add_library(rasr::navigator_shared ALIAS rasr_navigator_shared)
  # rasr_navigator's own objects are already in; the archive brings its link interface. Its public
  # headers include no Eigen, xtensor or nlohmann-json (ctest navigator_public_headers), so it
  # passes on rasr's include dir and C++17 only, not rasr::rasr and those packages.
  target_link_libraries(rasr_navigator_shared PRIVATE rasr::rasr rasr_navigator)
  target_include_directories(rasr_navigator_shared INTERFACE $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>)
  target_compile_features(rasr_navigator_shared INTERFACE cxx_std_17)
  # Every symbol resolved at link time (a missing library shows here, not in a consumer), and only
  # rasr's own exported (exports.map).
  target_link_options(rasr_navigator_shared PRIVATE -Wl,--no-undefined
    -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/exports.map
    # rasr::version() and git_commit() (rasr/version.hpp, in rasr::io): nothing in the navigator
    # calls them, so the archive would not bring them in.
    -Wl,--undefined=_ZN4rasr7versionEv -Wl,--undefined=_ZN4rasr10git_commitEv)
  set_property(TARGET rasr_navigator_shared APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/exports.map)
  # Empty DEFINE_SYMBOL: no rasr_navigator_shared_EXPORTS define (rasr/export.hpp needs none).
  set_target_properties(rasr_navigator_shared PROPERTIES OUTPUT_NAME rasr_navigator EXPORT_NAME navigator
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR} DEFINE_SYMBOL "")
  # As rasr::io's: an installed package's consumers learn where its models are (rasr/io/paths.hpp).
  target_compile_definitions(rasr_navigator_shared INTERFACE
    $<INSTALL_INTERFACE:RASR_PACKAGE_MODELS_DIR="$<INSTALL_PREFIX>/${RASR_MODELS_INSTALL_DIR}">)
  set_property(GLOBAL PROPERTY RASR_SHARED_LIBRARY rasr_navigator_shared)
endif()
