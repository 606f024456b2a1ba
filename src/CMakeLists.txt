# One folder per compiled component; each declares itself with rasr_add_library().
# fit builds without LibTorch too (then without head training).
# The commit rasr::version() reports (rasr::io) and the tools print, rewritten at build time only
# when it changed.
set(RASR_GIT_HEADER_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_target(rasr_git_commit
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${RASR_GIT_HEADER_DIR}/rasr_git_commit.h
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/git_commit.cmake
  BYPRODUCTS ${RASR_GIT_HEADER_DIR}/rasr_git_commit.h
  COMMENT "rasr::version(): git commit")
foreach(component formats io batch image heading fit)
  if(component STREQUAL "fit" AND NOT RASR_BUILD_FIT)
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${component}/CMakeLists.txt)
    add_subdirectory(${component})
  endif()
endforeach()
if(RASR_WITH_CLI)
  add_subdirectory(cli)
endif()
if(RASR_WITH_TORCH)
  foreach(component backbone navigator pipeline)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${component}/CMakeLists.txt)
      add_subdirectory(${component})
    endif()
  endforeach()
endif()
