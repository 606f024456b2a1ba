#!/usr/bin/env bash
# Set up, build and run every test (ctest). This is what CI runs.
#
# Then the shared-library pass: the same tree configured with BUILD_SHARED_LIBS=ON in
# build-shared/ (libraries, tools, examples; no tests, benchmarks or Python module), the export
# check of librasr_navigator.so (tests/check_exports.cmake) and the install test against that
# shared install tree (tests/install_and_build_examples.cmake: the examples, the package
# consumer, a navigator-only consumer with rasr's private dependencies unfindable, pkg-config's
# rasr-navigator.pc). Its compiles are the main build's (same flags), so it costs links and the
# consumers' builds. RASR_SKIP_SHARED=1 skips it.
#
# Then the torch-free part (rasr::rasr, rasr::formats, rasr::io, rasr::image, rasr::heading, rasr::fit without head
# training, the torch-free tools and tests,
# and the fuzz corpus replay) is built again with clang and -fsanitize=address,undefined
# -fno-sanitize-recover=all in build-asan/ and its tests run there; any sanitizer report fails
# CI. RASR_SKIP_ASAN=1 skips that pass (e.g. on a machine without clang).
#
# Then the ThreadSanitizer pass: test_navigator_tsan (the navigator's sources and tests built
# with -fsanitize=thread -O1 in the main build, linked against its uninstrumented components;
# tests/CMakeLists.txt says why) runs the [race] case, set_goal() racing navigate() on the
# random-weight fixture model with one intra-op thread; any report fails CI (tests/tsan.supp
# holds the one suppression, in libgdal, with its reason). RASR_SKIP_TSAN=1 skips it.
#
# Last, the exactness pass: the golden tests (ctest label `golden`, the target golden_tests) are
# built torch-free twice more, with GCC at -O3 -march=native (build-native/) and with clang at
# -O3 -march=native (build-clang/), and run there: the exact paths must give the reference's bits
# whatever the consumer compiles with (rasr/detail/exact.hpp). RASR_SKIP_EXACT=1 skips it.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
jobs=${RASR_JOBS:-$(nproc)}
start=$(date +%s)
bash "$root/scripts/build.sh"
build=${RASR_BUILD_DIR:-$root/build}
(cd "$build" && ctest --output-on-failure --parallel "$jobs")
echo "rasr: main build and tests took $(( $(date +%s) - start )) s" >&2
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)

if [ "${RASR_SKIP_SHARED:-0}" != 1 ] && grep -q '^RASR_WITH_TORCH:BOOL=ON' "$build/CMakeCache.txt"; then
  shared_start=$(date +%s)
  shared=${RASR_SHARED_BUILD_DIR:-$root/build-shared}
  if [ ! -f "$shared/CMakeCache.txt" ]; then
    cmake -S "$root" -B "$shared" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release -DRASR_WITH_TORCH=ON \
      -DBUILD_SHARED_LIBS=ON -DRASR_BUILD_TESTS=OFF -DRASR_BUILD_BENCH=OFF -DRASR_BUILD_PYTHON=OFF > /dev/null
  fi
  cmake --build "$shared" --parallel "$jobs"
  cmake -DLIBRARY="$shared/lib/librasr_navigator.so" -DNM=nm -DCXXFILT=c++filt -P "$root/tests/check_exports.cmake"
  cmake -DSOURCE_DIR="$root" -DBINARY_DIR="$shared" -P "$root/tests/install_and_build_examples.cmake"
  echo "rasr: shared-library build and install test took $(( $(date +%s) - shared_start )) s" >&2
fi

# Builds the golden tests in $1 with the given CMake arguments and runs them.
exact_pass() {
  local dir=$1 pass_start
  shift
  pass_start=$(date +%s)
  if [ ! -f "$dir/CMakeCache.txt" ]; then
    cmake -S "$root" -B "$dir" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="-O3 -DNDEBUG" \
      -DRASR_WITH_TORCH=OFF -DRASR_BUILD_BENCH=OFF -DRASR_BUILD_PYTHON=OFF "$@" > /dev/null
  fi
  cmake --build "$dir" --parallel "$jobs" --target golden_tests
  (cd "$dir" && ctest --output-on-failure --parallel "$jobs" -L golden)
  echo "rasr: golden tests in $(basename "$dir") ($*) took $(( $(date +%s) - pass_start )) s" >&2
}
if [ "${RASR_SKIP_ASAN:-0}" != 1 ]; then
asan_start=$(date +%s)
asan=${RASR_ASAN_BUILD_DIR:-$root/build-asan}
if [ ! -f "$asan/CMakeCache.txt" ]; then
  # Only what needs no LibTorch; no benchmarks. -O1 keeps sanitized compiles quick.
  cmake -S "$root" -B "$asan" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
    -DCMAKE_CXX_FLAGS_RELEASE="-O1 -DNDEBUG" \
    -DCMAKE_CXX_FLAGS="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DRASR_WITH_TORCH=OFF -DRASR_BUILD_BENCH=OFF -DRASR_BUILD_PYTHON=OFF
fi
cmake --build "$asan" --parallel "$jobs"
# The install test builds the examples against an installed tree: covered by the main pass.
(cd "$asan" && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
   ctest --output-on-failure --parallel "$jobs" -E '^install_and_build_examples$')
echo "rasr: sanitizer build and tests took $(( $(date +%s) - asan_start )) s" >&2
fi

if [ "${RASR_SKIP_TSAN:-0}" != 1 ] && [ -f "$build/CMakeCache.txt" ] && grep -q '^RASR_WITH_TORCH:BOOL=ON' "$build/CMakeCache.txt"; then
  tsan_start=$(date +%s)
  cmake --build "$build" --parallel "$jobs" --target test_navigator_tsan
  # tests/tsan.supp: one lock-order report inside libgdal (OpenCV's codec), with its reason.
  (cd "$build" && TSAN_OPTIONS="halt_on_error=1 exitcode=66 second_deadlock_stack=1 suppressions=$root/tests/tsan.supp" \
     OMP_NUM_THREADS=1 bin/test_navigator_tsan "[race]")
  echo "rasr: ThreadSanitizer build and race test took $(( $(date +%s) - tsan_start )) s" >&2
fi

[ "${RASR_SKIP_EXACT:-0}" = 1 ] && exit 0
exact_pass "${RASR_NATIVE_BUILD_DIR:-$root/build-native}" -DCMAKE_CXX_FLAGS=-march=native
exact_pass "${RASR_CLANG_BUILD_DIR:-$root/build-clang}" -DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_CXX_FLAGS=-march=native
