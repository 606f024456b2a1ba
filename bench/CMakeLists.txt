# Benchmarks: timings live here, never in tests.
rasr_add_bench(rasr-bench-descriptor SOURCES descriptor.cpp LIBS Threads::Threads)
rasr_add_bench(rasr-bench-calibrate SOURCES calibrate.cpp LIBS rasr::io)
rasr_add_bench(rasr-bench-heads SOURCES heads.cpp LIBS rasr::io)
rasr_add_bench(rasr-bench-backbone SOURCES ${PROJECT_SOURCE_DIR}/tools/bench_backbone.cpp LIBS rasr::backbone)
if(TARGET rasr::fit)
  rasr_add_bench(rasr-bench-fit SOURCES fit.cpp LIBS rasr::fit)
endif()
