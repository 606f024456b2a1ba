# The split job: extraction of a split (rasr-extract, the extraction stage of rasr-pairuav) and
# the staged job behind rasr-pairuav (split_job.cpp: orchestration; _freshness: which stages may
# be skipped; _summary: its values as text). LibTorch through rasr::backbone; the
# pipeline's own sources include no torch header.
rasr_add_library(pipeline
  SOURCES extract.cpp split_job.cpp split_job_freshness.cpp split_job_summary.cpp
  PUBLIC rasr::batch rasr::heading rasr::backbone rasr::image rasr::io nlohmann_json::nlohmann_json)
