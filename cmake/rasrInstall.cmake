include(CMakePackageConfigHelpers)

get_property(rasr_libraries GLOBAL PROPERTY RASR_LIBRARIES)
get_property(rasr_tools GLOBAL PROPERTY RASR_TOOLS)
# The benchmarks are for developers: installed only with RASR_INSTALL_BENCH.
if(NOT RASR_INSTALL_BENCH)
  get_property(rasr_benches GLOBAL PROPERTY RASR_BENCHES)
  if(rasr_benches)
    list(REMOVE_ITEM rasr_tools ${rasr_benches})
  endif()
endif()
# Component names for rasrConfig.cmake (rasr_io -> io).
set(RASR_BUILT_COMPONENTS)
foreach(lib IN LISTS rasr_libraries)
  string(REGEX REPLACE "^rasr_" "" component ${lib})
  list(APPEND RASR_BUILT_COMPONENTS ${component})
endforeach()

install(TARGETS rasr ${rasr_libraries} EXPORT rasrTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(rasr_tools)
  install(TARGETS ${rasr_tools} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
install(DIRECTORY include/rasr DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY models/ DESTINATION ${RASR_MODELS_INSTALL_DIR})

install(EXPORT rasrTargets NAMESPACE rasr:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rasr)
configure_package_config_file(cmake/rasrConfig.cmake.in
  ${PROJECT_BINARY_DIR}/rasrConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rasr)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/rasrConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/rasrConfig.cmake ${PROJECT_BINARY_DIR}/rasrConfigVersion.cmake
  ${PROJECT_SOURCE_DIR}/cmake/rasrFindGLPK.cmake ${PROJECT_SOURCE_DIR}/cmake/rasrFindOpenCV.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rasr)
