# Calibration fitting (torch-free) and head training (LibTorch, one translation unit).
find_path(GLPK_INCLUDE_DIR glpk.h REQUIRED)
find_library(GLPK_LIBRARY glpk REQUIRED)
rasr_add_library(fit
  SOURCES pipeline.cpp report.cpp table_io.cpp plots.cpp
  PUBLIC rasr::io NLopt::nlopt ${GLPK_LIBRARY} fmt::fmt nlohmann_json::nlohmann_json
  PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(rasr_fit PUBLIC $<BUILD_INTERFACE:${GLPK_INCLUDE_DIR}>)
