# ctest script: configure and build tests/superbuild (rasr added with add_subdirectory, one
# program against rasr::navigator), run its program on the fixture pair and compare with
# rasr-run's command, to the digit. The host picks Release (its own choice: rasr forces none).
# A sibling of the build folder, not inside it: ccache (CCACHE_BASEDIR) hashes source paths
# relative to the compile's folder, so rasr's objects hit the main build's cache only from the
# same depth. Both ways: static (rasr::navigator) and BUILD_SHARED_LIBS=ON, where the host links
# rasr::navigator_shared, the librasr_navigator.so the subproject then builds from the same objects.
set(data ${SOURCE_DIR}/tests/data)
include(${CMAKE_CURRENT_LIST_DIR}/consumer_test_helpers.cmake)
set(heads ${data}/heads/hierarchical.pt ${data}/heads/specialist.pt ${data}/heads/bucket_hybrid.pt
    ${data}/heads/public_mlp.pt)
set(release ${SOURCE_DIR}/models/rasr-pairuav-2026)
run(${BINARY_DIR}/bin/rasr-run --current ${data}/mast3r/image_a.png --goal ${data}/mast3r/image_b.png
    --backbone ${data}/mast3r/model.pth --heads ${heads} --image-size 128)
set(run_output "${last_output}")
string(REGEX MATCH "\"heading_deg\": -?[0-9]+\\.[0-9]+, \"distance_m\": -?[0-9]+\\.[0-9]+" command "${run_output}")
if(NOT command)
  message(FATAL_ERROR "rasr-run printed no command: ${run_output}")
endif()
foreach(shared OFF ON)
  if(shared)
    set(build ${BINARY_DIR}-superbuild-shared)
  else()
    set(build ${BINARY_DIR}-superbuild)
  endif()
  file(REMOVE_RECURSE ${build})
  run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/superbuild -B ${build} ${generator} -DRASR_SOURCE_DIR=${SOURCE_DIR}
      -DCMAKE_BUILD_TYPE=Release -DHOST_BUILD_TYPE=Release -DRASR_WITH_TORCH=ON -DBUILD_SHARED_LIBS=${shared})
  run(${CMAKE_COMMAND} --build ${build} --target host --parallel 2)
  run(${build}/host ${data}/mast3r/image_a.png ${data}/mast3r/image_b.png ${data}/mast3r/model.pth ${heads} 128
      ${release}/lastmeter_config.json ${release}/heading_transform.json)
  if(NOT last_output MATCHES "${command}")
    message(FATAL_ERROR "superbuild host (BUILD_SHARED_LIBS=${shared}) printed '${last_output}', rasr-run '${run_output}'")
  endif()
  message(STATUS "BUILD_SHARED_LIBS=${shared}: ${last_output}")
  # The shared host loads librasr_navigator.so; the static one has rasr inside.
  execute_process(COMMAND readelf -d ${build}/host OUTPUT_VARIABLE dynamic)
  if(shared AND NOT dynamic MATCHES "librasr_navigator\\.so")
    message(FATAL_ERROR "the BUILD_SHARED_LIBS host does not load librasr_navigator.so:\n${dynamic}")
  elseif(NOT shared AND dynamic MATCHES "librasr_navigator")
    message(FATAL_ERROR "the static host loads a rasr library:\n${dynamic}")
  endif()
endforeach()
