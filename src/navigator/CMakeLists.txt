# The per-pair API (rasr::Navigator). No LibTorch here: the backbone hides it behind its own API.
file(GLOB rasr_navigator_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
rasr_add_library(navigator SOURCES ${rasr_navigator_sources}
  PUBLIC rasr::backbone rasr::image rasr::io rasr::heading opencv_core opencv_imgproc nlohmann_json::nlohmann_json
  PRIVATE opencv_imgcodecs)
