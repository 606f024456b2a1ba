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
# BUILD_SHARED_LIBS: librasr_navigator.so is installed as rasr::navigator in place of the archives
# it holds that have LibTorch in them (backbone, navigator) and of pipeline, which links them; the
# torch-free components stay installed as archives, each with its own dependencies.
get_property(rasr_shared_library GLOBAL PROPERTY RASR_SHARED_LIBRARY)
if(rasr_shared_library)
  list(REMOVE_ITEM rasr_libraries rasr_backbone rasr_navigator rasr_pipeline)
  list(APPEND rasr_libraries ${rasr_shared_library})
  set(RASR_SHARED_NAVIGATOR ON)
else()
  set(RASR_SHARED_NAVIGATOR OFF)
endif()
# Component names for rasrConfig.cmake (rasr_io -> io).
set(RASR_BUILT_COMPONENTS)
foreach(lib IN LISTS rasr_libraries)
  get_target_property(component ${lib} EXPORT_NAME)
  list(APPEND RASR_BUILT_COMPONENTS ${component})
endforeach()

# Two install components, the two Debian packages of `cpack -G DEB`: runtime (rasr: the tools,
# the bundled models, shared libraries when BUILD_SHARED_LIBS) and dev (rasr-dev: headers,
# static libraries, the CMake package and rasr.pc).
install(TARGETS rasr ${rasr_libraries} EXPORT rasrTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT runtime NAMELINK_COMPONENT dev
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(rasr_tools)
  install(TARGETS ${rasr_tools} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
endif()
install(DIRECTORY include/rasr DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
install(DIRECTORY models/ DESTINATION ${RASR_MODELS_INSTALL_DIR} COMPONENT runtime)

install(EXPORT rasrTargets NAMESPACE rasr:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rasr COMPONENT dev)
# rasr.pc (pkg-config), relocatable: its prefix is found from its own folder.
file(RELATIVE_PATH RASR_PC_PREFIX_FROM_PCDIR ${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig ${CMAKE_INSTALL_PREFIX})
string(REGEX REPLACE "/$" "" RASR_PC_PREFIX_FROM_PCDIR "${RASR_PC_PREFIX_FROM_PCDIR}")
configure_file(cmake/rasr.pc.in ${PROJECT_BINARY_DIR}/rasr.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/rasr.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT dev)
if(RASR_SHARED_NAVIGATOR)
  # The shared navigator for pkg-config: -lrasr_navigator and the core's header packages only.
  configure_file(cmake/rasr-navigator.pc.in ${PROJECT_BINARY_DIR}/rasr-navigator.pc @ONLY)
  install(FILES ${PROJECT_BINARY_DIR}/rasr-navigator.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT dev)
endif()
configure_package_config_file(cmake/rasrConfig.cmake.in
  ${PROJECT_BINARY_DIR}/rasrConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rasr)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/rasrConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/rasrConfig.cmake ${PROJECT_BINARY_DIR}/rasrConfigVersion.cmake
  ${PROJECT_SOURCE_DIR}/cmake/rasrFindGLPK.cmake ${PROJECT_SOURCE_DIR}/cmake/rasrFindOpenCV.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rasr COMPONENT dev)

# Debian packages: `cpack -G DEB` in the build folder writes rasr_<version>_<arch>.deb (tools and
# models; its library dependencies from dpkg-shlibdeps) and rasr-dev_<version>_<arch>.deb
# (headers, static libraries, CMake package, rasr.pc; the -dev packages a consumer's build needs,
# from scripts/install-deps.sh's sets). `apt-get install ./rasr_*.deb ./rasr-dev_*.deb`.
set(CPACK_PACKAGE_NAME rasr)
set(CPACK_PACKAGE_VENDOR rasr)
set(CPACK_PACKAGE_CONTACT "rasr maintainers <rasr@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL runtime dev)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME rasr)
set(CPACK_DEBIAN_DEV_PACKAGE_NAME rasr-dev)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SECTION science)
set(CPACK_DEBIAN_DEV_PACKAGE_SECTION libdevel)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SHLIBDEPS ON)
set(rasr_dev_depends "rasr (= ${PROJECT_VERSION}), libeigen3-dev, libxtensor-dev, libxtensor-blas-dev, nlohmann-json3-dev, "
    "libfmt-dev, libzip-dev, zlib1g-dev, libopenblas-dev, liblapack-dev, libopencv-core-dev, libopencv-imgproc-dev, "
    "libopencv-imgcodecs-dev, libopenblas0-pthread, pkg-config")
if(RASR_BUILD_FIT)
  string(APPEND rasr_dev_depends ", libnlopt-cxx-dev, libglpk-dev")
endif()
if(RASR_WITH_TORCH)
  string(APPEND rasr_dev_depends ", libtorch-dev, libdnnl-dev, ocl-icd-opencl-dev")
endif()
string(REPLACE ";" "" rasr_dev_depends "${rasr_dev_depends}")
set(CPACK_DEBIAN_DEV_PACKAGE_DEPENDS "${rasr_dev_depends}")
set(CPACK_COMPONENT_RUNTIME_DESCRIPTION "rasr tools (rasr-run, rasr-calibrate, ...) and the bundled release models")
set(CPACK_COMPONENT_DEV_DESCRIPTION "rasr headers, libraries, CMake package and pkg-config file")
include(CPack)
