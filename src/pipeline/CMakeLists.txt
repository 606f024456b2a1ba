# The split job: extraction of a PairUAV split (rasr::pipeline::extract) and the staged job
# (rasr::pipeline::run_split_job) behind rasr-extract and rasr-pairuav. No LibTorch here: the
# backbone hides it behind its own API.
file(GLOB rasr_pipeline_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
rasr_add_library(pipeline SOURCES ${rasr_pipeline_sources}
  PUBLIC rasr::navigator rasr::backbone rasr::image rasr::io nlohmann_json::nlohmann_json)
