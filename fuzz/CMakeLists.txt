# One fuzz target per parser (fuzz_<name>.cpp defines LLVMFuzzerTestOneInput). With
# RASR_FUZZ_ENGINE (clang; scripts/fuzz.sh) each becomes a libFuzzer binary fuzz_<name>; with the
# tests, each is also linked to replay_main.cpp as replay_<name>, and ctest replays its corpus
# (fuzz/corpus/<name>, crashers included) through it on every run.
set(RASR_FUZZ_TARGETS pickle safetensors npy csv config literal pair_json config_depth shard_identity frozen_manifest)
# The model-format parsers need rasr::formats alone; the table parsers rasr::io.
set(RASR_FUZZ_FORMATS pickle safetensors npy literal)
foreach(target ${RASR_FUZZ_TARGETS})
  set(library rasr::io)
  if(target IN_LIST RASR_FUZZ_FORMATS)
    set(library rasr::formats)
  elseif(target STREQUAL "csv")
    set(library rasr::batch)  # it also runs the file calibration over the tables it parses
  endif()
  if(RASR_FUZZ_ENGINE)
    add_executable(fuzz_${target} fuzz_${target}.cpp)
    target_link_libraries(fuzz_${target} PRIVATE ${library})
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endif()
  if(RASR_BUILD_TESTS)
    add_executable(replay_${target} fuzz_${target}.cpp replay_main.cpp)
    target_link_libraries(replay_${target} PRIVATE ${library})
    target_compile_options(replay_${target} PRIVATE -Wall -Wextra)
    add_test(NAME fuzz_replay_${target} COMMAND replay_${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
    set_tests_properties(fuzz_replay_${target} PROPERTIES TIMEOUT 300)
  endif()
endforeach()
