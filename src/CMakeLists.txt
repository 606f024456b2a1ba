# One folder per compiled component; each declares itself with rasr_add_library().
add_subdirectory(io)
if(RASR_WITH_TORCH)
  foreach(component backbone fit navigator)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${component}/CMakeLists.txt)
      add_subdirectory(${component})
    endif()
  endforeach()
endif()
