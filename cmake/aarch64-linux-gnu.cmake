# Cross-compiling for aarch64 (arm64) Linux with Debian's g++-aarch64-linux-gnu on a root that
# has the arm64 multiarch -dev packages (scripts/check-aarch64.sh makes one). ctest runs the test
# programs through qemu-user.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)
# Multiarch: the arm64 libraries and their CMake packages are under /usr/lib/aarch64-linux-gnu of
# the same root, the headers under /usr/include; only programs come from the build machine.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
# pkg-config must read the arm64 .pc files, never the build machine's.
set(ENV{PKG_CONFIG_LIBDIR} "/usr/lib/aarch64-linux-gnu/pkgconfig:/usr/share/pkgconfig")
find_program(RASR_QEMU_AARCH64 NAMES qemu-aarch64-static qemu-aarch64 REQUIRED)
set(CMAKE_CROSSCOMPILING_EMULATOR "${RASR_QEMU_AARCH64}")
# Debian's xtensor and xtensor-blas are Architecture: all (headers) but install their CMake
# packages under the build machine's triplet, where an arm64 search does not look.
foreach(rasr_pkg xtensor xtensor-blas)
  file(GLOB rasr_pkg_dir LIST_DIRECTORIES true "/usr/lib/*-linux-gnu/cmake/${rasr_pkg}")
  if(rasr_pkg_dir AND NOT ${rasr_pkg}_DIR)
    list(GET rasr_pkg_dir 0 rasr_pkg_dir)
    set(${rasr_pkg}_DIR "${rasr_pkg_dir}" CACHE PATH "")
  endif()
endforeach()
