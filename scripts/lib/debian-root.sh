# Shared by scripts/check-bare-machine.sh and scripts/check-aarch64.sh, which source it: the steps
# both take to make a Debian 12 root and to take it down again. The caller defines `die`.

# Installs mmdebstrap (a Debian package) when it is missing. $1: the caller's name, for messages.
rasr_need_mmdebstrap() {
  command -v mmdebstrap >/dev/null && return 0
  echo "$1: installing mmdebstrap (Debian package)" >&2
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends mmdebstrap >/dev/null ||
    die "cannot install mmdebstrap (apt-get install mmdebstrap)"
}

# Sets the array `sources` to RASR_BARE_SOURCES, else to the host's apt source files that name
# Debian bookworm (other vendors' lists are left out), read at run time.
rasr_bookworm_sources() {
  local f
  sources=()
  if [ -n "${RASR_BARE_SOURCES:-}" ]; then
    sources=("$RASR_BARE_SOURCES")
  else
    for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list /etc/apt/sources.list.d/*.sources; do
      [ -f "$f" ] && grep -qE '^[^#]*debian[^#]*bookworm|^Suites:.*bookworm' "$f" && sources+=("$f")
    done
  fi
  [ ${#sources[@]} -gt 0 ] || die "no Debian bookworm apt source configured (set RASR_BARE_SOURCES)"
}

# Kills what still runs inside the root $1 (daemons a test left behind), then unmounts everything
# under it, deepest first.
rasr_release_root() {
  local root=$1 p m
  for p in /proc/[0-9]*; do
    [ "$(readlink "$p/root" 2>/dev/null)" = "$root" ] && kill -KILL "${p#/proc/}" 2>/dev/null
  done
  sleep 0.5
  for m in $(findmnt -rn -o TARGET | grep -E "^$root(/|$)" | sort -r); do
    umount "$m" 2>/dev/null || umount -l "$m" || true
  done
}
