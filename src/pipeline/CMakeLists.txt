# Extraction of a split (rasr-extract, the extraction stage of rasr-pairuav): LibTorch through
# rasr::backbone; the pipeline's own sources include no torch header.
rasr_add_library(pipeline
  SOURCES extract.cpp ordered_table.cpp
  PUBLIC rasr::backbone rasr::image rasr::io)
