# ctest script: configure and build tests/superbuild (rasr added with add_subdirectory, one
# program against rasr::navigator), run its program on the fixture pair and compare with
# rasr-run's command, to the digit. The host picks Release (its own choice: rasr forces none).
# A sibling of the build folder, not inside it: ccache (CCACHE_BASEDIR) hashes source paths
# relative to the compile's folder, so rasr's objects hit the main build's cache only from the
# same depth.
set(build ${BINARY_DIR}-superbuild)
set(data ${SOURCE_DIR}/tests/data)
file(REMOVE_RECURSE ${build})
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()
set(generator)
find_program(ninja ninja)
if(ninja)
  set(generator -G Ninja)
endif()
run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/superbuild -B ${build} ${generator} -DRASR_SOURCE_DIR=${SOURCE_DIR}
    -DCMAKE_BUILD_TYPE=Release -DHOST_BUILD_TYPE=Release -DRASR_WITH_TORCH=ON)
run(${CMAKE_COMMAND} --build ${build} --target host --parallel 2)
set(heads ${data}/heads/hierarchical.pt ${data}/heads/specialist.pt ${data}/heads/bucket_hybrid.pt
    ${data}/heads/public_mlp.pt)
set(release ${SOURCE_DIR}/models/rasr-pairuav-2026)
run(${build}/host ${data}/mast3r/image_a.png ${data}/mast3r/image_b.png ${data}/mast3r/model.pth ${heads} 128
    ${release}/lastmeter_config.json ${release}/heading_transform.json)
set(host_output "${last_output}")
run(${BINARY_DIR}/bin/rasr-run --current ${data}/mast3r/image_a.png --goal ${data}/mast3r/image_b.png
    --backbone ${data}/mast3r/model.pth --heads ${heads} --image-size 128)
string(REGEX MATCH "\"heading_deg\": -?[0-9]+\\.[0-9]+, \"distance_m\": -?[0-9]+\\.[0-9]+" command "${last_output}")
if(NOT command OR NOT host_output MATCHES "${command}")
  message(FATAL_ERROR "superbuild host printed '${host_output}', rasr-run '${last_output}'")
endif()
message(STATUS "${host_output}")
