#!/usr/bin/env bash
# The Debian packages work: from a complete build folder (scripts/test.sh's), `cpack -G DEB`
# writes rasr (tools, models) and rasr-dev (headers, libraries, CMake package, rasr.pc); apt
# installs both; examples/ is built against the installed /usr and run on the fixtures. Root
# only, and only where installing into /usr is wanted: check-bare-machine.sh runs it inside its
# Debian root after the tests. RASR_BUILD_DIR picks the build folder (default: build).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${RASR_BUILD_DIR:-$root/build}
[ "$(id -u)" -eq 0 ] || { echo "check-deb.sh: needs root (apt-get install)" >&2; exit 1; }
# cpack's DEB generator needs file(1) and dpkg-shlibdeps (dpkg-dev), which a bare root lacks.
DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends file dpkg-dev >/dev/null
packages=$(mktemp -d)
examples=$(mktemp -d)
trap 'rm -rf "$packages" "$examples"' EXIT
(cd "$build" && cpack -G DEB -B "$packages" >/dev/null)
ls "$packages"/rasr_*.deb "$packages"/rasr-dev_*.deb
DEBIAN_FRONTEND=noninteractive apt-get install -y -q "$packages"/rasr_*.deb "$packages"/rasr-dev_*.deb >/dev/null
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
cmake -S "$root/examples" -B "$examples" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$examples" --parallel "${RASR_JOBS:-2}" >/dev/null
out=$("$examples/calibrate_pair")
echo "calibrate_pair: $out"
grep -q '"heading_deg": -180.000000, "distance_m": 92.500000' <<<"$out"
data=$root/tests/data
if [ -x "$examples/navigate_pair" ]; then
  "$examples/navigate_pair" "$data/mast3r/image_a.png" "$data/mast3r/image_b.png" "$data/mast3r/model.pth" \
    "$data"/heads/{hierarchical,specialist,bucket_hybrid,public_mlp}.pt 128
fi
# The installed tools and pkg-config file.
rasr-calibrate --version
pkg-config --modversion rasr
echo "check-deb.sh: ok"
