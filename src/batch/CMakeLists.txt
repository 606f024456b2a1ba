# The batch engines over files, without LibTorch: the heads over feature tables (rasr-heads),
# the file calibration and its --verify run (rasr-calibrate), shard merging (rasr-merge) and
# scoring (rasr-eval). They read and write every file through rasr::io.
file(GLOB rasr_batch_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
rasr_add_library(batch SOURCES ${rasr_batch_sources} PUBLIC rasr::io)
