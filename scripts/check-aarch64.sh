#!/usr/bin/env bash
# aarch64 (arm64) built and tested on this x86-64 machine: in a Debian 12 root of its own
# (mmdebstrap, amd64 + arm64 multiarch: the cross compiler g++-aarch64-linux-gnu, the arm64 -dev
# packages of the torch-free library, qemu-user-static), cross-builds a clean clone of HEAD's
# torch-free library, tools and tests (cmake/aarch64-linux-gnu.cmake), runs the tests under
# qemu-user through ctest's emulator, and checks that rasr-calibrate, run under emulation on the
# tests/data/calibration fixture, writes the reference's result.txt byte for byte.
# The root is separate because arm64 -dev packages installed beside the amd64 ones replace
# libtorch-dev and OpenCV's amd64 -dev packages (they are not co-installable).
# Not tested this way: the LibTorch backbone (and so the navigator) on ARM, speed, and, where
# qemu-user cannot start threads (checked first with a three-line program), the tests labelled
# `threads` (they are then skipped, and named).
# Tests labelled `spawns` run rasr-* programs as child processes: an emulated process cannot exec
# another aarch64 program without binfmt_misc, which is a setting of the host's kernel, so they
# are skipped here (their logic is the tools' library calls, which the other tests cover).
# ctest runs with RASR_TEST_EMULATOR set: qemu-user accepts and ignores RLIMIT_AS, so the tests of
# an allocation failure under an address-space cap skip that case with a warning.
#
# Needs root (mmdebstrap --mode=root, chroot, mounts); installs mmdebstrap if missing. Kept
# between runs in RASR_AARCH64_CACHE (default /var/cache/rasr-aarch64): the .debs, the root
# itself (rebuilt when the package list or the apt sources change; RASR_AARCH64_FRESH=1 rebuilds
# it) and a ccache, so that a rerun compiles only what changed. RASR_JOBS (default 2).
# RASR_BARE_SOURCES=FILE as in check-bare-machine.sh. The whole script is one block, read before
# it runs.
{
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
die() { echo "check-aarch64: $*" >&2; exit 1; }
. "$repo/scripts/lib/debian-root.sh"
[ "$(id -u)" -eq 0 ] || die "needs root (mmdebstrap --mode=root, chroot, mounts)"
[ $# -eq 0 ] || die "usage: check-aarch64.sh (no arguments; see the header for the variables)"
rasr_need_mmdebstrap check-aarch64
start=$(date +%s)
head=$(git -C "$repo" rev-parse HEAD)
git -C "$repo" diff --quiet HEAD || echo "check-aarch64: uncommitted changes are NOT tested (clone of $head)" >&2

rasr_bookworm_sources

# Build machine's tools (amd64), then the torch-free library's packages for the target: the
# arch-specific ones as :arm64, the header-only ones (Architecture: all) once.
packages=(
  cmake ninja-build ccache pkg-config make python3 zip unzip g++-aarch64-linux-gnu qemu-user-static
  libeigen3-dev libxtensor-dev libxtensor-blas-dev nlohmann-json3-dev libcli11-dev
  catch2:arm64 libopenblas-dev:arm64 libopenblas0-pthread:arm64 libfmt-dev:arm64 libzip-dev:arm64
  zlib1g-dev:arm64 libnlopt-cxx-dev:arm64 libglpk-dev:arm64
  libopencv-core-dev:arm64 libopencv-imgproc-dev:arm64 libopencv-imgcodecs-dev:arm64
)
cache=${RASR_AARCH64_CACHE:-/var/cache/rasr-aarch64}
mkdir -p "$cache/apt" "$cache/ccache"
key=$( (printf '%s\n' "${packages[@]}"; cat "${sources[@]}") | sha256sum | cut -c1-16)
rootfs=$cache/root-$key
inside=/opt/rasr  # fixed, so that ccache hits across runs

# Stops what still runs in the root, then unmounts, deepest first.
cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  rasr_release_root "$rootfs"
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

t0=$(date +%s)
if [ "${RASR_AARCH64_FRESH:-0}" = 1 ] || [ ! -f "$rootfs/.rasr-complete" ]; then
  echo "== Debian 12 root, amd64 + arm64 (mmdebstrap) in $rootfs"
  rm -rf --one-file-system "$rootfs" "$rootfs.partial"
  for old in "$cache"/root-*; do [ -d "$old" ] && rm -rf --one-file-system "$old"; done
  # The .debs are synced in and out of the cache, so that a new root downloads nothing it had.
  include=$(IFS=,; echo "${packages[*]}")
  mmdebstrap --variant=minbase --mode=root --quiet --architectures=amd64,arm64 --include="$include" \
    --skip=download/empty --setup-hook='mkdir -p "$1"/var/cache/apt/archives/' \
    --setup-hook="sync-in $cache/apt /var/cache/apt/archives/" \
    --customize-hook="sync-out /var/cache/apt/archives $cache/apt" \
    --customize-hook='rm -f "$1"/var/cache/apt/archives/*.deb' \
    bookworm "$rootfs.partial" "${sources[@]}"
  touch "$rootfs.partial/.rasr-complete"
  mv "$rootfs.partial" "$rootfs"
  echo "   $(( $(date +%s) - t0 )) s"
fi
root_seconds=$(( $(date +%s) - t0 ))

rm -rf --one-file-system "${rootfs:?}$inside"
mkdir -p "$rootfs$inside"
git clone --quiet --no-checkout "$repo" "$rootfs$inside"
git -C "$rootfs$inside" checkout --quiet --detach "$head"
rm -rf --one-file-system "$rootfs/tmp" && mkdir -m 1777 "$rootfs/tmp"
mount -t proc proc "$rootfs/proc"
mount --rbind /dev "$rootfs/dev" && mount --make-rslave "$rootfs/dev"
mkdir -p "$rootfs/var/cache/ccache" && mount --bind "$cache/ccache" "$rootfs/var/cache/ccache"

inside_env=(env -i HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8
            CCACHE_DIR=/var/cache/ccache CCACHE_BASEDIR="$inside")
run_inside() { "${inside_env[@]}" nice -n 10 chroot "$rootfs" /bin/bash -c "cd $inside && $1"; }

# Where qemu-user cannot start a thread (it hangs on some hosts), the threaded tests are skipped.
cat > "$rootfs/tmp/thread_probe.cpp" <<'PROBE'
#include <thread>
int main() { std::thread t([] {}); t.join(); }
PROBE
exclude=spawns
if run_inside "aarch64-linux-gnu-g++ -O1 -pthread /tmp/thread_probe.cpp -o /tmp/thread_probe &&
               timeout 30 qemu-aarch64-static /tmp/thread_probe"; then
  threads_note="qemu-user starts threads here: the tests labelled threads run too"
else
  exclude="spawns|threads"
  threads_note="qemu-user cannot start a thread on this host (a three-line program hangs): skipped, label threads:"
fi

jobs=${RASR_JOBS:-2}
t1=$(date +%s)
echo "== cross-build for aarch64 (torch-free library, tools, tests) in $inside/build-aarch64"
run_inside "cmake -S . -B build-aarch64 -G Ninja -DCMAKE_BUILD_TYPE=Release \
              -DCMAKE_TOOLCHAIN_FILE=cmake/aarch64-linux-gnu.cmake -DRASR_WITH_TORCH=OFF \
              -DRASR_BUILD_BENCH=OFF -DRASR_BUILD_PYTHON=OFF > /tmp/configure.log ||
            { cat /tmp/configure.log; exit 1; }
            cmake --build build-aarch64 --parallel $jobs"
build_seconds=$(( $(date +%s) - t1 ))

t2=$(date +%s)
echo "== tests under qemu-user (ctest, emulator $(run_inside 'qemu-aarch64-static --version | head -1'))"
echo "   skipped, label spawns (an emulated process cannot exec an aarch64 program without the host's binfmt_misc):"
run_inside "cd build-aarch64 && ctest -N -L spawns | sed -n 's/^ *Test *#[0-9]*: /     /p'"
if [ "$exclude" != spawns ]; then
  echo "   $threads_note"
  run_inside "cd build-aarch64 && ctest -N -L threads -LE spawns | sed -n 's/^ *Test *#[0-9]*: /     /p'"
else
  echo "   $threads_note"
fi
test_rc=0
run_inside "cd build-aarch64 && RASR_TEST_EMULATOR=qemu-aarch64 ctest --output-on-failure --parallel $jobs -LE '$exclude' \
              -E '^install_and_build_examples\$'" || test_rc=$?

echo "== rasr-calibrate on tests/data/calibration under qemu-user"
fixture=tests/data/calibration
calibrate_rc=0
run_inside "rm -rf /tmp/calibrated && qemu-aarch64-static build-aarch64/bin/rasr-calibrate --quiet \
              --heads $fixture/distance_head_a.csv $fixture/distance_head_b.csv $fixture/distance_head_c.csv \
              $fixture/distance_head_d.csv --heading $fixture/heading_predictions.csv --out /tmp/calibrated >/dev/null &&
            cmp /tmp/calibrated/result.txt $fixture/expected/result.txt &&
            echo \"   result.txt byte-identical to $fixture/expected/result.txt (\$(wc -l < /tmp/calibrated/result.txt) rows)\"" ||
  calibrate_rc=$?
test_seconds=$(( $(date +%s) - t2 ))

echo
echo "== aarch64 summary (clone of $head)"
echo "   root ${root_seconds} s, cross-build ${build_seconds} s, emulated tests + calibrate ${test_seconds} s," \
     "$(( $(date +%s) - start )) s in all"
echo "   ctest rc $test_rc, rasr-calibrate result.txt rc $calibrate_rc"
[ "$test_rc" -eq 0 ] && [ "$calibrate_rc" -eq 0 ]
exit
}
