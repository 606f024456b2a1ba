#!/usr/bin/env bash
# Configure and build rasr into ./build (Release). Installs missing Debian packages first.
# RASR_TARGETS="rasr-fit rasr-eval ..." builds only those targets and installs only the torch-free
# library's packages (scripts/demo.sh): a first configure is then without LibTorch, unless
# RASR_WITH_TORCH=ON. Unset, it builds everything with LibTorch and installs the tests' packages
# too, configuring an existing build folder (the demo's) again with LibTorch on.
# Extra arguments go to CMake's first configure.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
targets=()
if [ -n "${RASR_TARGETS:-}" ]; then
  read -r -a names <<<"$RASR_TARGETS"
  targets=(--target "${names[@]}")
  torch=${RASR_WITH_TORCH:-OFF}
  if [ "$torch" = ON ]; then bash "$root/scripts/install-deps.sh" --torch; else bash "$root/scripts/install-deps.sh"; fi
  first=(-DRASR_WITH_TORCH="$torch")
  again=()
  [ "$torch" = ON ] && again=("${first[@]}")
else
  bash "$root/scripts/install-deps.sh" --tests
  first=(-DRASR_WITH_TORCH="${RASR_WITH_TORCH:-ON}")
  again=("${first[@]}")
fi
build=${RASR_BUILD_DIR:-$root/build}
jobs=${RASR_JOBS:-$(nproc)}
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S "$root" -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release "${first[@]}" "$@"
else
  # Configure again: a package installed since (the tests' set after the demo's) is found now.
  cmake -S "$root" -B "$build" "${again[@]}" > /dev/null
fi
cmake --build "$build" --parallel "$jobs" "${targets[@]}"
