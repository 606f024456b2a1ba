#!/usr/bin/env bash
# Proves the README's two commands on a bare Debian 12 machine: builds a minbase bookworm root with
# mmdebstrap from this machine's Debian apt sources, puts a clean clone of HEAD in it, and runs, as
# root inside, `bash scripts/demo.sh` then `bash scripts/test.sh`. Prints each command's wall time
# and the test summary; exits non-zero if either fails. Needs root; installs mmdebstrap if missing.
#
# Kept between runs, outside the root (RASR_BARE_CACHE, default /var/cache/rasr-bare-machine):
# the downloaded .debs and a ccache, so that a rerun neither downloads nor compiles everything
# again. Nothing installed on the host is used: the root installs its own packages.
# RASR_BARE_CCACHE=DIR uses that ccache directory instead (.ci/run passes the host's, so that the
# root's compiles of the same sources hit what the host's build just compiled: a hit still needs
# every header the compile reads, and configure and link run for real, so a missing package fails
# as it would without the cache). Paths are made relative to the clone (CCACHE_BASEDIR), which is
# what lets a clone elsewhere on the host share the entries.
# `check-bare-machine.sh --align-host` (root) only brings this host's header packages (every
# installed package with files under /usr/include) to the archive's current versions, the ones a
# fresh root installs: a host made from an older image than the archive compiles against other
# headers (libc6-dev's pthread.h, read by every translation unit), so none of the root's compiles
# could hit the host's ccache. .ci/run runs it before its own build. It upgrades packages the host
# has; it installs none.
# RASR_BARE_SOURCES=FILE uses that apt sources file instead of the host's Debian entries;
# RASR_BARE_KEEP=1 keeps the root (its path is printed); RASR_BARE_DEMO_ONLY=1 stops after the
# demo (to time it); RASR_JOBS (default 2) as in the scripts.
# The whole script is one block, read before it runs: editing the file during a run (it takes
# long) cannot change what the run does.
{
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
die() { echo "check-bare-machine: $*" >&2; exit 1; }
. "$repo/scripts/lib/debian-root.sh"
[ "$(id -u)" -eq 0 ] || die "needs root (mmdebstrap --mode=root, chroot, mounts)"
if [ "${1:-}" = --align-host ]; then
  mapfile -t header_packages < <(dpkg-query -S '/usr/include/*' 2>/dev/null | cut -d: -f1 | tr ',' '\n' |
                                 sed 's/ //g; s/:.*//' | sort -u)
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  before=$(dpkg-query -W -f='${Package}=${Version}\n' "${header_packages[@]}" 2>/dev/null | sort)
  apt-get install -y -qq --only-upgrade --no-install-recommends "${header_packages[@]}" >/dev/null ||
    die "cannot upgrade the host's header packages"
  changed=$(comm -13 <(echo "$before") <(dpkg-query -W -f='${Package}=${Version}\n' "${header_packages[@]}" 2>/dev/null | sort))
  echo "check-bare-machine: ${#header_packages[@]} header packages; upgraded: ${changed:-none}" | tr '\n' ' ' >&2
  echo >&2
  exit 0
fi
[ $# -eq 0 ] || die "usage: check-bare-machine.sh [--align-host]"
rasr_need_mmdebstrap check-bare-machine
head=$(git -C "$repo" rev-parse HEAD)
git -C "$repo" diff --quiet HEAD || echo "check-bare-machine: uncommitted changes are NOT tested (clone of $head)" >&2

rasr_bookworm_sources

cache=${RASR_BARE_CACHE:-/var/cache/rasr-bare-machine}
ccache_dir=${RASR_BARE_CCACHE:-$cache/ccache}
mkdir -p "$cache/apt" "$ccache_dir"
work=$(mktemp -d "${TMPDIR:-/var/tmp}/rasr-bare.XXXXXX")
rootfs=$work/root
inside=/opt/rasr  # fixed, so that ccache hits across runs

# Stops what still runs in the root (daemons a test left behind), then unmounts, deepest first.
cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  rasr_release_root "$rootfs"
  if findmnt -rn -o TARGET | grep -qE "^$rootfs(/|$)"; then
    echo "check-bare-machine: mounts remain under $rootfs; not removing it" >&2
  elif [ "${RASR_BARE_KEEP:-0}" = 1 ]; then
    echo "check-bare-machine: root kept in $rootfs" >&2
  else
    rm -rf --one-file-system "$work"
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

echo "== bare Debian 12 root (mmdebstrap, minbase) from ${sources[*]}"
t0=$(date +%s)
mmdebstrap --variant=minbase --mode=root --quiet bookworm "$rootfs" "${sources[@]}"
# What a fresh install has and a minbase root lacks: names for this host (slurmd resolves it).
printf '127.0.0.1\tlocalhost\n127.0.1.1\t%s\n::1\tlocalhost ip6-localhost\n' "$(hostname)" > "$rootfs/etc/hosts"
echo "   $(( $(date +%s) - t0 )) s"

mkdir -p "$rootfs$inside"
git clone --quiet --no-checkout "$repo" "$rootfs$inside"
git -C "$rootfs$inside" checkout --quiet --detach "$head"

mount -t proc proc "$rootfs/proc"
mount --rbind /dev "$rootfs/dev" && mount --make-rslave "$rootfs/dev"
# The host's /sys, recursively: slurmd needs the cgroup file system under /sys/fs/cgroup.
mount --rbind /sys "$rootfs/sys" && mount --make-rslave "$rootfs/sys"
mkdir -p "$work/tmp" && chmod 1777 "$work/tmp" && mount --bind "$work/tmp" "$rootfs/tmp"
mount --bind "$cache/apt" "$rootfs/var/cache/apt/archives"
mkdir -p "$rootfs/var/cache/ccache" && mount --bind "$ccache_dir" "$rootfs/var/cache/ccache"

# Runs one README command as root inside, with a clean environment; logs to $work/NAME.log.
run_inside() {
  local name=$1 command=$2 start rc=0
  start=$(date +%s)
  echo "== $command  (inside the root, in $inside)"
  # In the background and waited for: a Ctrl-C then reaches the trap at once (the command itself
  # ignores it), and cleanup stops what runs in the root.
  (env -i HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8 \
    TERM="${TERM:-dumb}" RASR_JOBS="${RASR_JOBS:-2}" CCACHE_DIR=/var/cache/ccache CCACHE_BASEDIR="$inside" \
    nice -n 10 chroot "$rootfs" /bin/bash -c "cd $inside && $command" 2>&1 | tee "$work/$name.log") &
  wait $! || rc=$?
  eval "${name}_seconds=$(( $(date +%s) - start ))"
  return "$rc"
}
demo_rc=0 test_rc=0
run_inside demo "bash scripts/demo.sh" || demo_rc=$?
demo_only=${RASR_BARE_DEMO_ONLY:-0}
[ "$demo_rc" -eq 0 ] && [ "$demo_only" != 1 ] && { run_inside test "bash scripts/test.sh" || test_rc=$?; }
# The Debian packages of that build: cpack, apt-get install, examples/ against /usr.
deb_rc=skipped
[ "$demo_rc" -eq 0 ] && [ "$demo_only" != 1 ] && [ "$test_rc" -eq 0 ] && { deb_rc=0; run_inside deb "bash scripts/check-deb.sh" || deb_rc=$?; }

echo
echo "== bare-machine summary (clone of $head, RASR_JOBS=${RASR_JOBS:-2})"
echo "   bash scripts/demo.sh: rc $demo_rc, ${demo_seconds} s (installs included)"
if [ "$demo_only" = 1 ]; then
  echo "   bash scripts/test.sh: not run (RASR_BARE_DEMO_ONLY=1)"
elif [ "$demo_rc" -eq 0 ]; then
  echo "   bash scripts/test.sh: rc $test_rc, ${test_seconds} s"
  grep -E 'tests passed|tests failed out of' "$work/test.log" | sed 's/^/   /' || true
  echo "   bash scripts/check-deb.sh: rc $deb_rc${deb_seconds:+, ${deb_seconds} s}"
else
  echo "   bash scripts/test.sh: not run (the demo failed)"
fi
[ "$demo_rc" -eq 0 ] && [ "$test_rc" -eq 0 ] && [ "$deb_rc" = 0 -o "$demo_only" = 1 ]
exit
}
