find_package(Catch2 2 REQUIRED)
add_library(rasr_catch_main STATIC catch_main.cpp build_paths.cpp)
target_link_libraries(rasr_catch_main PUBLIC Catch2::Catch2)
# The one file that holds this build's absolute paths (build_paths.hpp says why).
set_source_files_properties(build_paths.cpp PROPERTIES COMPILE_DEFINITIONS
  "RASR_PATH_TEST_DATA=\"${PROJECT_SOURCE_DIR}/tests/data\";RASR_PATH_BIN_DIR=\"${CMAKE_RUNTIME_OUTPUT_DIRECTORY}\";RASR_PATH_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\"")

rasr_add_test(error LIBS rasr::io)
rasr_add_test(formats_checkpoint LIBS rasr::formats)
rasr_add_test(heads LIBS rasr::io Threads::Threads)
rasr_add_test(heads_kernel)
rasr_add_test(parallel LIBS Threads::Threads)
rasr_add_test(cpu_features)
rasr_add_test(io_head_files LIBS rasr::batch)
add_dependencies(test_io_head_files rasr-heads)
rasr_add_test(io_frame_watch LIBS rasr::io)
rasr_add_test(descriptor LIBS rasr::io Threads::Threads)
rasr_add_test(stacker)
rasr_add_test(calibrator)
rasr_add_test(heading)
rasr_add_test(geometric_types)
rasr_add_test(heading_estimators LIBS rasr::io rasr::heading nlohmann_json::nlohmann_json)
add_dependencies(test_heading_estimators rasr-heading)
rasr_add_test(pair_features LIBS Threads::Threads)
rasr_add_test(decoder LIBS rasr::io nlohmann_json::nlohmann_json)
if(TARGET rasr::navigator)
  rasr_add_test(navigator LIBS rasr::navigator PkgConfig::LIBZIP)
  rasr_add_test(navigator_e2e LIBS rasr::navigator rasr::batch)
  rasr_add_test(navigator_frames LIBS rasr::navigator nlohmann_json::nlohmann_json)
  rasr_add_test(navigator_guest LIBS rasr::navigator ${CMAKE_DL_LIBS})
  # Its own pthread_create and mallopt count every caller's: libstdc++, libgomp and LibTorch
  # must resolve them to the executable's definitions.
  target_link_options(test_navigator_guest PRIVATE -Wl,--export-dynamic-symbol=pthread_create
                      -Wl,--export-dynamic-symbol=mallopt)
  set_tests_properties(navigator_guest PROPERTIES LABELS threads)
  rasr_add_test(navigator_overlay LIBS rasr::navigator opencv_imgcodecs)
  add_dependencies(test_navigator_e2e rasr-extract rasr-backbone rasr-heads rasr-heading rasr-calibrate rasr-run)
  # ThreadSanitizer build of the navigator and its tests, for scripts/test.sh (not a ctest, not
  # in `all`): only the navigator's own sources and the test are instrumented, linked against
  # this build's uninstrumented components, so it costs five compiles and checks what the goal
  # handle and the scratch pool share between threads (LibTorch's OpenMP pool, which TSan cannot
  # see into, stays uninstrumented; the race test runs with one intra-op thread).
  file(GLOB rasr_tsan_navigator_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/navigator/*.cpp)
  add_executable(test_navigator_tsan EXCLUDE_FROM_ALL test_navigator.cpp catch_main.cpp build_paths.cpp
                 ${rasr_tsan_navigator_sources})
  target_include_directories(test_navigator_tsan PRIVATE ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(test_navigator_tsan PRIVATE Catch2::Catch2 rasr::rasr rasr::backbone rasr::image rasr::io
                        rasr::heading opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json
                        PkgConfig::LIBZIP)
  target_compile_options(test_navigator_tsan PRIVATE -fsanitize=thread -O1 -g)
  target_link_options(test_navigator_tsan PRIVATE -fsanitize=thread)
  rasr_add_test(tools_run_soak LIBS nlohmann_json::nlohmann_json)
  add_dependencies(test_tools_run_soak rasr-run)
endif()
rasr_add_test(io_config LIBS rasr::io)
rasr_add_test(version LIBS rasr::io)
target_compile_definitions(test_version PRIVATE RASR_PROJECT_VERSION="${PROJECT_VERSION}")
rasr_add_test(intervals LIBS rasr::io)
rasr_add_test(stop_token LIBS Threads::Threads)
rasr_add_test(clock)
rasr_add_test(cli_tool LIBS rasr_cli)
# The CLI rule is checked over every tool and benchmark this build makes (the installed set).
get_property(rasr_all_tools GLOBAL PROPERTY RASR_TOOLS)
if(rasr_all_tools)
  add_dependencies(test_cli_tool ${rasr_all_tools})
endif()
string(JOIN "," rasr_all_tools_text ${rasr_all_tools})
target_compile_definitions(test_cli_tool PRIVATE RASR_ALL_TOOLS="${rasr_all_tools_text}")
rasr_add_test(batch_calibrate_files LIBS rasr::batch PkgConfig::LIBZIP)
rasr_add_test(io_frozen_manifest LIBS rasr::batch)
add_dependencies(test_io_frozen_manifest rasr-calibrate)
rasr_add_test(tools_kill)
add_dependencies(test_tools_kill rasr-heads rasr-calibrate)
rasr_add_test(tools_bad_inputs LIBS rasr::batch rasr::image opencv_core opencv_imgcodecs)
rasr_add_test(io_format LIBS rasr::io)
# Python's zipfile is the oracle for result.zip: Debian's python3 (3.11.2) writes zip64 local
# headers as the reference's Python 3.10 does (3.11.4+ changed them, see src/formats/zip_writer.cpp).
find_program(RASR_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT RASR_PYTHON3)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  set(RASR_PYTHON3 ${Python3_EXECUTABLE})
endif()
rasr_add_test(formats_zip_writer LIBS rasr::formats)
target_compile_definitions(test_formats_zip_writer PRIVATE RASR_PYTHON3="${RASR_PYTHON3}")
rasr_add_test(formats_value LIBS rasr::formats)
rasr_add_test(formats_literal LIBS rasr::formats)
rasr_add_test(formats_atomic_file LIBS rasr::formats)
rasr_add_test(formats_sha256 LIBS rasr::formats)
# Python's unpickler is the oracle for the classes the writer names.
rasr_add_test(formats_checkpoint_writer LIBS rasr::formats)
target_compile_definitions(test_formats_checkpoint_writer PRIVATE RASR_PYTHON3="${RASR_PYTHON3}")
rasr_add_test(io_csv LIBS rasr::io)
rasr_add_test(io_csv_writer LIBS rasr::io)
rasr_add_test(io_result_txt LIBS rasr::io fmt::fmt)
rasr_add_test(io_output_file LIBS rasr::io)
rasr_add_test(io_descriptor_csv LIBS rasr::io)
rasr_add_test(io_feature_table LIBS rasr::io)
rasr_add_test(io_named_columns LIBS rasr::io)
rasr_add_test(batch_merge LIBS rasr::batch)
add_dependencies(test_batch_merge rasr-merge)
rasr_add_test(batch_evaluation LIBS rasr::batch)
add_dependencies(test_batch_evaluation rasr-eval)
rasr_add_test(formats_npy LIBS rasr::formats)
rasr_add_test(formats_safetensors LIBS rasr::formats)
if(TARGET rasr_backbone)
  rasr_add_test(backbone LIBS rasr::backbone)
  rasr_add_test(backbone_winograd LIBS rasr::backbone OpenMP::OpenMP_CXX)
  rasr_add_test(backbone_attention LIBS rasr::backbone OpenMP::OpenMP_CXX)
  rasr_add_test(backbone_weight_memory LIBS rasr::backbone)
  add_dependencies(test_backbone rasr-backbone rasr-descriptor)
endif()

# The package really works: install into a prefix and build examples/ against it.
add_test(NAME install_and_build_examples
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBINARY_DIR=${PROJECT_BINARY_DIR}
    -P ${PROJECT_SOURCE_DIR}/tests/install_and_build_examples.cmake)
set_tests_properties(install_and_build_examples PROPERTIES TIMEOUT 1500)
# BUILD_SHARED_LIBS: librasr_navigator.so exports rasr's API alone (rasr/export.hpp).
if(TARGET rasr_navigator_shared)
  add_test(NAME navigator_shared_exports
    COMMAND ${CMAKE_COMMAND} -DLIBRARY=$<TARGET_FILE:rasr_navigator_shared> -DNM=${CMAKE_NM} -DCXXFILT=c++filt
      -P ${PROJECT_SOURCE_DIR}/tests/check_exports.cmake)
endif()
# The navigator's public headers need no nlohmann-json, xtensor or Eigen (a shared consumer has none).
add_test(NAME navigator_public_headers
  COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER} -DINCLUDE_DIR=${PROJECT_SOURCE_DIR}/include
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/public_headers -P ${PROJECT_SOURCE_DIR}/tests/check_public_headers.cmake)
# rasr as a quiet subproject: a host adds it with add_subdirectory and builds against rasr::navigator.
if(TARGET rasr::navigator)
  add_test(NAME superbuild
    COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBINARY_DIR=${PROJECT_BINARY_DIR}
      -P ${PROJECT_SOURCE_DIR}/tests/superbuild_test.cmake)
  set_tests_properties(superbuild PROPERTIES TIMEOUT 1500 LABELS spawns)
endif()
add_dependencies(test_batch_calibrate_files rasr-calibrate)
if(TARGET rasr::fit)
  set(fit_tests table synthetic split cut_points convex_weights bias_sweep regime_fit heading_fit baseline pipeline driver table_io
      conformal)
  if(RASR_WITH_TORCH)
    list(APPEND fit_tests train_heads)  # head training needs LibTorch
  endif()
  foreach(fit_test ${fit_tests})
    rasr_add_test(fit_${fit_test} LIBS rasr::fit)
  endforeach()
  rasr_add_test(tools_fit LIBS rasr::fit)
  add_dependencies(test_tools_fit rasr-fit rasr-synth rasr-calibrate)
  if(RASR_WITH_TORCH)
    add_dependencies(test_fit_train_heads rasr-fit rasr-synth rasr-heads)
    target_link_libraries(test_fit_train_heads PRIVATE PkgConfig::LIBZIP)
  endif()
endif()
rasr_add_test(image_preprocess LIBS rasr::image rasr::io)
rasr_add_test(io_dataset LIBS rasr::io)
if(TARGET rasr-extract)
  rasr_add_test(pipeline_extract_e2e LIBS rasr::io opencv_core opencv_imgcodecs)
  add_dependencies(test_pipeline_extract_e2e rasr-extract rasr-heads rasr-heading rasr-calibrate rasr-descriptor)
endif()
rasr_add_test(io_manifest LIBS rasr::io)
rasr_add_test(io_pair_table LIBS rasr::batch)
if(TARGET rasr::pipeline)
  rasr_add_test(pipeline_extract_reuse LIBS rasr::pipeline opencv_core opencv_imgcodecs)
  add_dependencies(test_pipeline_extract_reuse rasr-extract rasr-backbone rasr-heading)
endif()
if(TARGET rasr-pairuav)
  rasr_add_test(pipeline_split_job_e2e LIBS rasr::io opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
  add_dependencies(test_pipeline_split_job_e2e rasr-pairuav rasr-extract rasr-heads rasr-heading rasr-calibrate rasr-synth rasr-fit)
  rasr_add_test(pipeline_split_job_slurm LIBS opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
  add_dependencies(test_pipeline_split_job_slurm rasr-pairuav rasr-merge rasr-extract)
endif()

# The one test-naming rule (DEVELOPERS.md): every tests/test_*.cpp is named for the header it tests.
add_test(NAME test_names COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/tests/check_test_names.cmake)

# scripts/fetch-models.sh against a local server on 127.0.0.1 (no network); needs curl and git.
# Without LibTorch (no rasr-backbone) only its head cases run.
if(TARGET rasr-backbone)
  add_test(NAME fetch_models
    COMMAND bash ${PROJECT_SOURCE_DIR}/tests/fetch_models_test.sh ${PROJECT_SOURCE_DIR} $<TARGET_FILE:rasr-backbone>
      ${RASR_PYTHON3})
else()
  add_test(NAME fetch_models
    COMMAND bash ${PROJECT_SOURCE_DIR}/tests/fetch_models_test.sh ${PROJECT_SOURCE_DIR} "" ${RASR_PYTHON3})
endif()
set_tests_properties(fetch_models PROPERTIES TIMEOUT 300)

# Labels for emulated runs (scripts/check-aarch64.sh): `threads` start threads (parallel_for, the
# heads' row blocks, the descriptor's series, rasr-calibrate's stages), `spawns` run rasr-*
# programs as child processes.
set(rasr_threaded_tests parallel heads descriptor pair_features batch_calibrate_files tools_bad_inputs io_head_files formats_checkpoint)
set(rasr_spawning_tests cli_tool batch_evaluation io_frozen_manifest heading_estimators batch_calibrate_files io_head_files tools_kill batch_merge)
if(TARGET rasr::fit)
  list(APPEND rasr_spawning_tests tools_fit)
endif()
set_property(TEST ${rasr_threaded_tests} APPEND PROPERTY LABELS threads)
# `golden`: the tests that hold results to the reference fixtures' values or bits; scripts/test.sh
# runs them again in builds with other flags and compilers (-O3 -march=native, clang).
set(rasr_golden_tests descriptor io_descriptor_csv heads heads_kernel io_head_files stacker calibrator heading heading_estimators
   decoder pair_features batch_calibrate_files io_frozen_manifest image_preprocess batch_evaluation)
if(TARGET rasr::fit)
  list(APPEND rasr_golden_tests fit_driver tools_fit)
endif()
set_property(TEST ${rasr_golden_tests} APPEND PROPERTY LABELS golden)
# One target that builds them and the tools they run.
list(TRANSFORM rasr_golden_tests PREPEND test_ OUTPUT_VARIABLE rasr_golden_targets)
add_custom_target(golden_tests DEPENDS ${rasr_golden_targets})
set_property(TEST ${rasr_spawning_tests} APPEND PROPERTY LABELS spawns)
