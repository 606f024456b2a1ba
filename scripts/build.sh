#!/usr/bin/env bash
# Configure and build rasr into ./build (Release). Installs missing Debian packages first.
# RASR_TARGETS="rasr-fit rasr-eval ..." builds only those targets and installs only the library's
# packages (scripts/demo.sh); unset, it builds everything and installs the tests' packages too.
# Extra arguments go to CMake's first configure.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
targets=()
if [ -n "${RASR_TARGETS:-}" ]; then
  read -r -a names <<<"$RASR_TARGETS"
  targets=(--target "${names[@]}")
  bash "$root/scripts/install-deps.sh"
else
  bash "$root/scripts/install-deps.sh" --tests
fi
build=${RASR_BUILD_DIR:-$root/build}
jobs=${RASR_JOBS:-$(nproc)}
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S "$root" -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release "$@"
else
  # Configure again: a package installed since (the tests' set after the demo's) is found now.
  cmake -S "$root" -B "$build" > /dev/null
fi
cmake --build "$build" --parallel "$jobs" "${targets[@]}"
