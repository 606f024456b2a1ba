# Every dependency is a Debian package (scripts/install-deps.sh installs them).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(xtensor REQUIRED)
find_package(xtensor-blas REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
# libzip's own CMake file needs the zip command-line tools; pkg-config does not.
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
# zlib writes result.zip exactly as Python's zipfile does (src/formats/zip_writer.cpp).
find_package(ZLIB REQUIRED)
if(RASR_BUILD_FIT)
  find_package(NLopt REQUIRED)
endif()
# src/cli (the tools' command-line plumbing) is built for the tools, the benchmarks and its test.
if(RASR_BUILD_TOOLS OR RASR_BUILD_BENCH OR RASR_BUILD_TESTS)
  set(RASR_WITH_CLI ON)
  find_package(CLI11 REQUIRED)
else()
  set(RASR_WITH_CLI OFF)
endif()
include(${CMAKE_CURRENT_LIST_DIR}/rasrFindOpenCV.cmake)
if(NOT rasr_OpenCV_FOUND)
  message(FATAL_ERROR "OpenCV core, imgproc and imgcodecs not found (Debian: libopencv-dev, or just "
    "libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev; scripts/install-deps.sh)")
endif()
if(RASR_WITH_TORCH)
  find_package(Torch REQUIRED)
  # The oneDNN that LibTorch links: the backbone calls its matmul and softmax directly.
  find_package(dnnl CONFIG REQUIRED)
  # The backbone's Winograd convolutions run their chunks on OpenMP threads, the runtime LibTorch
  # and oneDNN already use (GCC's libgomp).
  find_package(OpenMP REQUIRED COMPONENTS CXX)
endif()
