# Calibration fitting (torch-free) and head training (LibTorch: train_heads.cpp only). The
# solvers (NLopt, GLPK) stay private: no public header includes them.
include(${PROJECT_SOURCE_DIR}/cmake/rasrFindGLPK.cmake)
if(NOT rasr_GLPK_FOUND)
  message(FATAL_ERROR "rasr::fit needs GLPK (Debian: libglpk-dev, see scripts/install-deps.sh)")
endif()
# Head training is the only LibTorch code: without LibTorch the component is built without it
# (as the sanitizer pass of scripts/test.sh does), and rasr-fit lacks --train-heads.
set(rasr_fit_sources pipeline.cpp protocol.cpp ablation.cpp driver.cpp conformal.cpp report.cpp table_io.cpp plots.cpp convex_weights.cpp)
if(RASR_WITH_TORCH)
  list(APPEND rasr_fit_sources train_heads.cpp)
endif()
rasr_add_library(fit
  SOURCES ${rasr_fit_sources}
  PUBLIC rasr::formats rasr::io fmt::fmt nlohmann_json::nlohmann_json
  PRIVATE NLopt::nlopt rasr::glpk opencv_core opencv_imgproc opencv_imgcodecs)
if(RASR_WITH_TORCH)
  target_link_libraries(rasr_fit PRIVATE ${TORCH_LIBRARIES})
  # rasr-fit offers --train-heads only when this component has the trainer.
  target_compile_definitions(rasr_fit PUBLIC RASR_FIT_WITH_TRAINING)
endif()
