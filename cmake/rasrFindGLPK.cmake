# GLPK has no CMake package of its own (Debian: libglpk-dev); this defines the imported target
# rasr::glpk for the build and, installed beside rasrConfig.cmake, for consumers of the static
# rasr::fit, which links it privately. Sets rasr_GLPK_FOUND.
if(NOT TARGET rasr::glpk)
  find_path(RASR_GLPK_INCLUDE_DIR glpk.h)
  find_library(RASR_GLPK_LIBRARY glpk)
  if(RASR_GLPK_INCLUDE_DIR AND RASR_GLPK_LIBRARY)
    add_library(rasr::glpk UNKNOWN IMPORTED)
    set_target_properties(rasr::glpk PROPERTIES IMPORTED_LOCATION "${RASR_GLPK_LIBRARY}"
      INTERFACE_INCLUDE_DIRECTORIES "${RASR_GLPK_INCLUDE_DIR}")
  endif()
endif()
if(TARGET rasr::glpk)
  set(rasr_GLPK_FOUND TRUE)
else()
  set(rasr_GLPK_FOUND FALSE)
endif()
