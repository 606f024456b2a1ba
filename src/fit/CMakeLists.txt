# Calibration fitting (torch-free) and head training (LibTorch: train_heads.cpp only).
find_path(GLPK_INCLUDE_DIR glpk.h REQUIRED)
find_library(GLPK_LIBRARY glpk REQUIRED)
rasr_add_library(fit
  SOURCES pipeline.cpp report.cpp table_io.cpp plots.cpp train_heads.cpp
  PUBLIC rasr::io NLopt::nlopt ${GLPK_LIBRARY} fmt::fmt nlohmann_json::nlohmann_json
  PRIVATE opencv_core opencv_imgproc opencv_imgcodecs ${TORCH_LIBRARIES})
target_include_directories(rasr_fit PUBLIC $<BUILD_INTERFACE:${GLPK_INCLUDE_DIR}>)
# rasr-fit offers --train-heads only when this component has the trainer.
target_compile_definitions(rasr_fit PUBLIC RASR_FIT_WITH_TRAINING)
