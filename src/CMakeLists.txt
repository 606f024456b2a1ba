# One folder per compiled component; each declares itself with rasr_add_library().
# fit builds without LibTorch too (then without head training).
foreach(component formats io image heading fit cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${component}/CMakeLists.txt)
    add_subdirectory(${component})
  endif()
endforeach()
if(RASR_WITH_TORCH)
  foreach(component backbone navigator pipeline)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${component}/CMakeLists.txt)
      add_subdirectory(${component})
    endif()
  endforeach()
endif()
