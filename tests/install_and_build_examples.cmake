# ctest script: install the built project into a scratch prefix, move the prefix elsewhere (an
# installed rasr must be relocatable), then build examples/ and tests/package_consumer/ against it
# with find_package(rasr CONFIG REQUIRED COMPONENTS ...) and run every binary, checking what each
# prints. No RASR_MODELS_DIR: the consumers find the bundled models from the package alone.
# Both ways: a static build (the default) and a BUILD_SHARED_LIBS one, whose librasr_navigator.so
# is rasr::navigator; there a navigator-only consumer (tests/shared_consumer) is also configured
# with every private dependency made unfindable, and a Makefile one links rasr-navigator.pc.
set(installed ${BINARY_DIR}/test-install-staging)
set(prefix ${BINARY_DIR}/test-install)
set(examples_build ${BINARY_DIR}/test-examples)
set(consumer_build ${BINARY_DIR}/test-consumer)
set(data ${SOURCE_DIR}/tests/data)
file(REMOVE_RECURSE ${installed} ${prefix} ${examples_build} ${consumer_build} ${consumer_build}-missing
     ${consumer_build}-shared ${consumer_build}-pkgconfig)
unset(ENV{RASR_MODELS_DIR})

include(${CMAKE_CURRENT_LIST_DIR}/consumer_test_helpers.cmake)
# The build's own setting decides which way this runs.
file(STRINGS ${BINARY_DIR}/CMakeCache.txt shared REGEX "^BUILD_SHARED_LIBS:BOOL=(ON|TRUE|1)$")
file(STRINGS ${BINARY_DIR}/CMakeCache.txt torch REGEX "^RASR_WITH_TORCH:BOOL=(ON|TRUE|1)$")
set(heads ${data}/heads/hierarchical.pt ${data}/heads/specialist.pt ${data}/heads/bucket_hybrid.pt
    ${data}/heads/public_mlp.pt)
set(release ${SOURCE_DIR}/models/rasr-pairuav-2026)

run(${CMAKE_COMMAND} --install ${BINARY_DIR} --prefix ${installed})
file(RENAME ${installed} ${prefix})
foreach(required include/rasr/calibration.hpp lib/cmake/rasr/rasrConfig.cmake lib/cmake/rasr/rasrFindGLPK.cmake
        share/rasr/models/rasr-pairuav-2026/lastmeter_config.json bin/rasr-calibrate)
  if(NOT EXISTS ${prefix}/${required})
    message(FATAL_ERROR "install is missing ${required}")
  endif()
endforeach()
# Shared: the navigator is one .so and the archives it holds are not installed beside it.
if(shared)
  set(want_present lib/librasr_navigator.so lib/pkgconfig/rasr-navigator.pc)
  set(want_absent lib/librasr_navigator.a lib/librasr_backbone.a lib/librasr_pipeline.a)
else()
  set(want_present lib/librasr_navigator.a lib/librasr_backbone.a)
  set(want_absent lib/librasr_navigator.so lib/pkgconfig/rasr-navigator.pc)
endif()
foreach(file IN LISTS want_present)
  if(torch AND NOT EXISTS ${prefix}/${file})
    message(FATAL_ERROR "install is missing ${file}")
  endif()
endforeach()
foreach(file IN LISTS want_absent)
  if(EXISTS ${prefix}/${file})
    message(FATAL_ERROR "install has ${file} (BUILD_SHARED_LIBS: '${shared}')")
  endif()
endforeach()
# No public header pulls in a solver or BLAS.
file(GLOB_RECURSE headers ${prefix}/include/rasr/*.hpp)
foreach(header IN LISTS headers)
  file(STRINGS ${header} bad REGEX "#include *<(glpk\\.h|nlopt\\.hpp|xtensor-blas/)")
  if(bad)
    message(FATAL_ERROR "${header} includes a private dependency: ${bad}")
  endif()
  # OpenCV only in the opt-in adaptor: navigator.hpp and the rest build without it.
  file(RELATIVE_PATH header_name ${prefix}/include/rasr ${header})
  file(STRINGS ${header} opencv REGEX "#include *<opencv2/")
  if(opencv AND NOT header_name STREQUAL "navigator/opencv.hpp")
    message(FATAL_ERROR "${header} includes OpenCV (only rasr/navigator/opencv.hpp may): ${opencv}")
  endif()
endforeach()

# Every exported target, each component asked for by name (shared: backbone is inside navigator).
set(components)
if(shared)
  set(components -DRASR_COMPONENTS=formats,io,image,heading,fit,navigator)
endif()
run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/package_consumer -B ${consumer_build} ${generator}
    -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${prefix} ${components})
run(${CMAKE_COMMAND} --build ${consumer_build} --parallel 2)
run(${consumer_build}/consumer)
expect("${last_output}" "version: [0-9]+\\.[0-9]+\\.[0-9]+ \\(git ([0-9a-f]+|unknown)\\) \\(header [0-9]+\\.[0-9]+\\.[0-9]+\\)" "consumer (version)")
expect("${last_output}" "io: -180\\.000000 92\\.500000 from ${prefix}/share/rasr/models" "consumer (io, models)")
expect("${last_output}" "formats: [1-9][0-9]* arrays in distance_head_c\\.pt" "consumer (formats)")
expect("${last_output}" "image: 2x1, normalized \\(1, 3, 1, 2\\)" "consumer (image)")
expect("${last_output}" "descriptor: pts3d_a_c2_mean 2\n" "consumer (descriptor)")
expect("${last_output}" "heading: 1 features" "consumer (heading)")
expect("${last_output}" "backbone: [1-9][0-9]* GFLOP" "consumer (backbone)")
expect("${last_output}" "fit: exact w1 1\\.000 slsqp w1 1\\.000" "consumer (fit)")
expect("${last_output}" "navigator: refused \\(names the file\\)" "consumer (navigator)")
message(STATUS "package consumer: ${last_output}")

# A component the package does not have is reported missing, by name.
execute_process(COMMAND ${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/package_consumer -B ${consumer_build}-missing
    ${generator} -DCMAKE_PREFIX_PATH=${prefix} "-DRASR_COMPONENTS=io;nonexistent"
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc EQUAL 0)
  message(FATAL_ERROR "find_package(rasr COMPONENTS nonexistent) succeeded")
endif()
expect("${out}${err}" "rasr component 'nonexistent' is missing" "missing component")

# A consumer without CMake: pkg-config's rasr.pc and a Makefile (calibrate_pair, torch-free).
find_program(make_program make)
if(make_program)
  file(MAKE_DIRECTORY ${consumer_build}-pkgconfig)
  set(ENV{PKG_CONFIG_PATH} ${prefix}/lib/pkgconfig)
  run(${make_program} -f ${SOURCE_DIR}/tests/pkgconfig_consumer/Makefile SOURCE_DIR=${SOURCE_DIR}
      OUT=${consumer_build}-pkgconfig)
  run(${consumer_build}-pkgconfig/calibrate_pair)
  expect("${last_output}" "\"heading_deg\": -180\\.000000, \"distance_m\": 92\\.500000" "pkg-config consumer")
  message(STATUS "pkg-config consumer: ${last_output}")
endif()

# The examples.
run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/examples -B ${examples_build} ${generator}
    -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${prefix})
run(${CMAKE_COMMAND} --build ${examples_build} --parallel 2)

run(${examples_build}/calibrate_pair)
# Row 1 of tests/data/calibration/expected/result.txt.
expect("${last_output}" "\"heading_deg\": -180\\.000000, \"distance_m\": 92\\.500000" "calibrate_pair")
message(STATUS "calibrate_pair: ${last_output}")
# Bad input gives no command and a non-zero exit: a NaN candidate (1), a malformed number (2).
foreach(bad_input "nan;1" "x;2")
  list(GET bad_input 0 value)
  list(GET bad_input 1 want)
  execute_process(COMMAND ${examples_build}/calibrate_pair 1 2 ${value} 4 10 RESULT_VARIABLE rc OUTPUT_VARIABLE out
                  ERROR_VARIABLE err)
  if(NOT rc EQUAL want OR out MATCHES "nan")
    message(FATAL_ERROR "calibrate_pair with candidate '${value}': exit ${rc} (want ${want}), printed '${out}' '${err}'")
  endif()
endforeach()

if(EXISTS ${examples_build}/navigate_pair)
  run(${examples_build}/navigate_pair ${data}/mast3r/image_a.png ${data}/mast3r/image_b.png
      ${data}/mast3r/model.pth ${heads} 128)
  set(pair_output "${last_output}")
  # The installed rasr-run on the same pair is the reference: the same command, to the digit.
  run(${prefix}/bin/rasr-run --current ${data}/mast3r/image_a.png --goal ${data}/mast3r/image_b.png
      --backbone ${data}/mast3r/model.pth --heads ${heads} --image-size 128)
  string(REGEX MATCH "\"heading_deg\": -?[0-9]+\\.[0-9]+" run_heading "${last_output}")
  string(REGEX MATCH "\"distance_m\": -?[0-9]+\\.[0-9]+" run_distance "${last_output}")
  if(NOT run_heading OR NOT run_distance)
    message(FATAL_ERROR "rasr-run printed no command: ${last_output}")
  endif()
  expect("${pair_output}" "${run_heading}, ${run_distance}, \"seconds\": [0-9.]+" "navigate_pair vs rasr-run")
  message(STATUS "navigate_pair: ${pair_output}")
  # Every path given: no models folder is consulted, so the tree runs without its bundled models.
  file(RENAME ${prefix}/share/rasr/models ${prefix}/share/rasr/models-away)
  run(${examples_build}/navigate_pair ${data}/mast3r/image_a.png ${data}/mast3r/image_b.png
      ${data}/mast3r/model.pth ${heads} 128 ${SOURCE_DIR}/models/rasr-pairuav-2026/lastmeter_config.json
      ${SOURCE_DIR}/models/rasr-pairuav-2026/heading_transform.json)
  file(RENAME ${prefix}/share/rasr/models-away ${prefix}/share/rasr/models)
  expect("${last_output}" "${run_heading}, ${run_distance}, \"seconds\": [0-9.]+" "navigate_pair with explicit paths")

  run(${examples_build}/simulated_flight ${data}/mast3r/model.pth ${heads} 128 3)
  expect("${last_output}" "goal pose \\(40\\.0, 20\\.0, 90 deg\\); start \\(-40\\.0, -40\\.0, 0 deg\\); 100 synthetic views"
         "simulated_flight (set-up)")
  expect("${last_output}" "step 1: command heading [-+][0-9]+\\.[0-9] deg, distance [-+][0-9]+\\.[0-9] m \\((ok|degraded)\\) -> pose"
         "simulated_flight (first command)")
  expect("${last_output}" "(arrived at|says stay|no arrival within 3 steps)" "simulated_flight (end)")
  message(STATUS "simulated_flight: ${last_output}")

  run(${examples_build}/ros2_style_node ${data}/mast3r/model.pth ${heads} 128 3)
  expect("${last_output}" "published 1: {\"heading_deg\": 0\\.0, \"distance_m\": 0\\.0, \"status\": \"failed\", \"reasons\": \"bad_image\", \"action\": \"hold\""
         "ros2_style_node (the corrupt frame)")
  expect("${last_output}" "published 2: {\"heading_deg\": -?[0-9]+\\.[0-9], \"distance_m\": -?[0-9]+\\.[0-9], \"status\": \"(ok|degraded|same_view)\""
         "ros2_style_node (the next frame goes on)")
  expect("${last_output}" "published 3: .*\"dropped\": [0-9]+" "ros2_style_node (third command)")
  message(STATUS "ros2_style_node: ${last_output}")
endif()

if(shared AND torch)
  # The navigator-only consumer finds none of rasr's dependencies: each is disabled, the
  # header-only core's too (the navigator's headers include none of them).
  set(disabled)
  foreach(package Torch Caffe2 dnnl OpenMP OpenCV PkgConfig ZLIB fmt xtensor-blas NLopt GLPK CLI11 Eigen3 xtensor xtl
          nlohmann_json)
    list(APPEND disabled -DCMAKE_DISABLE_FIND_PACKAGE_${package}=ON)
  endforeach()
  run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/shared_consumer -B ${consumer_build}-shared ${generator}
      -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${prefix} ${disabled})
  run(${CMAKE_COMMAND} --build ${consumer_build}-shared --parallel 2)
  run(${consumer_build}-shared/host ${data}/mast3r/image_a.png ${data}/mast3r/image_b.png ${data}/mast3r/model.pth
      ${heads} 128 ${release}/lastmeter_config.json ${release}/heading_transform.json)
  expect("${last_output}" "${run_heading}, ${run_distance}" "shared navigator-only consumer vs rasr-run")
  message(STATUS "shared consumer: ${last_output}")

  # pkg-config: rasr-navigator.pc alone builds and links navigate_pair.
  if(make_program)
    run(${make_program} -f ${SOURCE_DIR}/tests/pkgconfig_consumer/Makefile SOURCE_DIR=${SOURCE_DIR}
        OUT=${consumer_build}-pkgconfig ${consumer_build}-pkgconfig/navigate_pair)
    run(${consumer_build}-pkgconfig/navigate_pair ${data}/mast3r/image_a.png ${data}/mast3r/image_b.png
        ${data}/mast3r/model.pth ${heads} 128)
    expect("${last_output}" "${run_heading}, ${run_distance}" "pkg-config navigate_pair (rasr-navigator.pc)")
    message(STATUS "pkg-config navigate_pair: ${last_output}")
  endif()
endif()
