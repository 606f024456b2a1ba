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
find_package(NLopt REQUIRED)
if(RASR_BUILD_TOOLS OR RASR_BUILD_BENCH)
  find_package(CLI11 REQUIRED)
endif()
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
if(RASR_WITH_TORCH)
  find_package(Torch REQUIRED)
  # The oneDNN that LibTorch links: the backbone calls its matmul and softmax directly.
  find_package(dnnl CONFIG REQUIRED)
endif()
