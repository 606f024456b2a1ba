#!/usr/bin/env bash
# Set up, build and run every test (ctest). This is what CI runs.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/build.sh"
build=${RASR_BUILD_DIR:-$root/build}
cd "$build"
ctest --output-on-failure --parallel "${RASR_JOBS:-$(nproc)}"
