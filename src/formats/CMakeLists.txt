# The binary model formats, without LibTorch: the pickle VM and the torch.save zip checkpoint
# reader and writer, safetensors, npy, the Python-literal and relaxed-JSON parsers of model
# configs, the zip writer, and the atomic file every writer goes through.
file(GLOB rasr_formats_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
rasr_add_library(formats SOURCES ${rasr_formats_sources}
  PUBLIC fmt::fmt nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::LIBZIP ZLIB::ZLIB)
