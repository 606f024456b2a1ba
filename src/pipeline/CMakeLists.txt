# The split job: extraction of a split (rasr-extract, the extraction stage of rasr-pairuav) and
# the staged job behind rasr-pairuav (split_job.cpp). LibTorch through rasr::backbone; the
# pipeline's own sources include no torch header.
rasr_add_library(pipeline
  SOURCES extract.cpp ordered_table.cpp split_job.cpp
  PUBLIC rasr::navigator rasr::backbone rasr::image rasr::io nlohmann_json::nlohmann_json)
