#!/usr/bin/env bash
# Set up, build and run every test (ctest). This is what CI runs.
#
# Then the torch-free part (rasr::rasr, rasr::formats, rasr::io, rasr::image, rasr::heading, rasr::fit without head
# training, the torch-free tools and tests,
# and the fuzz corpus replay) is built again with clang and -fsanitize=address,undefined
# -fno-sanitize-recover=all in build-asan/ and its tests run there; any sanitizer report fails
# CI. RASR_SKIP_ASAN=1 skips that pass (e.g. on a machine without clang).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
jobs=${RASR_JOBS:-$(nproc)}
start=$(date +%s)
bash "$root/scripts/build.sh"
build=${RASR_BUILD_DIR:-$root/build}
(cd "$build" && ctest --output-on-failure --parallel "$jobs")
echo "rasr: main build and tests took $(( $(date +%s) - start )) s" >&2

[ "${RASR_SKIP_ASAN:-0}" = 1 ] && exit 0
asan_start=$(date +%s)
asan=${RASR_ASAN_BUILD_DIR:-$root/build-asan}
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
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
