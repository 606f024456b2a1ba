#!/usr/bin/env bash
# The main job on its embedded default: the released RASR command calibration on the bundled
# sample candidates. Installs missing Debian packages and builds first.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/build.sh"
build=${RASR_BUILD_DIR:-$root/build}
data="$root/tests/data/calibration"
out="$build/demo"
"$build/bin/rasr-calibrate" \
  --heads "$data/distance_head_a.csv" "$data/distance_head_b.csv" "$data/distance_head_c.csv" "$data/distance_head_d.csv" \
  --heading "$data/heading_predictions.csv" --out "$out"
echo "result.txt written to $out/result.txt (submission archive: $out/result.zip)"
