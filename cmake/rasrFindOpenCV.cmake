# OpenCV's core, imgproc and imgcodecs as the targets opencv_core, opencv_imgproc and
# opencv_imgcodecs, for the build and, installed beside rasrConfig.cmake, for consumers. Debian puts
# OpenCV's CMake package in libopencv-dev, which pulls every OpenCV module (some 200 packages more);
# the three modules' own -dev packages (libopencv-{core,imgproc,imgcodecs}-dev, what
# scripts/install-deps.sh installs for the demo) have the headers and libraries but no CMake file,
# so without the package the targets are made here from those files. Sets rasr_OpenCV_FOUND.
if(NOT TARGET opencv_core)
  find_package(OpenCV QUIET COMPONENTS core imgproc imgcodecs)
endif()
if(NOT TARGET opencv_core)
  find_path(RASR_OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4)
  set(_rasr_cv_all TRUE)
  foreach(_rasr_cv IN ITEMS core imgproc imgcodecs)
    find_library(RASR_OPENCV_${_rasr_cv}_LIBRARY opencv_${_rasr_cv})
    if(NOT RASR_OPENCV_${_rasr_cv}_LIBRARY)
      set(_rasr_cv_all FALSE)
    endif()
  endforeach()
  if(RASR_OPENCV_INCLUDE_DIR AND _rasr_cv_all)
    foreach(_rasr_cv IN ITEMS core imgproc imgcodecs)
      add_library(opencv_${_rasr_cv} SHARED IMPORTED)
      set_target_properties(opencv_${_rasr_cv} PROPERTIES
        IMPORTED_LOCATION "${RASR_OPENCV_${_rasr_cv}_LIBRARY}"
        INTERFACE_INCLUDE_DIRECTORIES "${RASR_OPENCV_INCLUDE_DIR}")
    endforeach()
    set_property(TARGET opencv_imgproc PROPERTY INTERFACE_LINK_LIBRARIES opencv_core)
    set_property(TARGET opencv_imgcodecs PROPERTY INTERFACE_LINK_LIBRARIES opencv_imgproc opencv_core)
  endif()
  unset(_rasr_cv_all)
endif()
if(TARGET opencv_core AND TARGET opencv_imgproc AND TARGET opencv_imgcodecs)
  set(rasr_OpenCV_FOUND TRUE)
else()
  set(rasr_OpenCV_FOUND FALSE)
endif()
