#!/usr/bin/env bash
# Downloads the MASt3R weights rasr's navigator runs on (2.75 GB; MASt3R's own download, under its
# licence, CC BY-NC-SA 4.0 plus its training sets' terms) and verifies them with rasr.
#   bash scripts/fetch-models.sh [--dest DIR] [--url URL] [--expect-config ARCH.json]
# --dest   where the file goes (default models/mast3r); its name is the URL's last component.
# --url    default: the address naver/mast3r's README publishes for
#          MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth.
# --expect-config  the architecture to accept (JSON as `rasr-backbone --check` prints it);
#          default: the released MASt3R's.
# The download goes to NAME.part and is resumed from there when cut. The file then is loaded with
# `rasr-backbone --check` (every tensor read and CRC-checked, the architecture compared) and only
# then renamed to NAME; a corrupt, truncated or other model is deleted with the reason. Run again,
# it re-verifies a NAME already there. Uses curl (installed by install-deps.sh --models) and
# builds rasr-backbone into the build directory when it is missing (RASR_BACKBONE: another one).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
url=https://download.europe.naverlabs.com/ComputerVision/MASt3R/MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth
dest=$root/models/mast3r
expect=()
die() { echo "fetch-models: $*" >&2; exit 1; }
while [ $# -gt 0 ]; do
  case "$1" in
    --dest) dest=${2:?--dest needs a directory}; shift 2 ;;
    --url) url=${2:?--url needs an address}; shift 2 ;;
    --expect-config) expect=(--expect-config "${2:?--expect-config needs a file}"); shift 2 ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done

bash "$root/scripts/install-deps.sh" --models
build=${RASR_BUILD_DIR:-$root/build}
backbone=${RASR_BACKBONE:-$build/bin/rasr-backbone}
if [ ! -x "$backbone" ]; then
  [ -n "${RASR_BACKBONE:-}" ] && die "RASR_BACKBONE=$backbone is not an executable"
  RASR_TARGETS=rasr-backbone bash "$root/scripts/build.sh"
fi

name=${url##*/}
name=${name%%\?*}
[ -n "$name" ] || die "cannot name the file after $url (it ends in /)"
mkdir -p "$dest"
dest=$(cd "$dest" && pwd)
final=$dest/$name
part=$final.part

# Verifies $1 with rasr; on failure removes it, so no bad file stays behind under any name.
verify() {
  local log
  log=$("$backbone" --check --backbone "$1" "${expect[@]}" 2>&1 >/dev/null) && return 0
  rm -f "$1"
  die "refused $url (removed $1): ${log#rasr-backbone: error: }"
}

if [ -f "$final" ]; then
  echo "fetch-models: $final is there; verifying it again"
  verify "$final"
else
  echo "fetch-models: $url -> $final"
  [ -f "$part" ] && echo "fetch-models: resuming after $(stat -c %s "$part") bytes of $part"
  progress=(--silent --show-error)
  [ -t 2 ] && progress=(--progress-bar)
  if ! curl "${progress[@]}" --fail --location --continue-at - --output "$part" --retry 3 --connect-timeout 30 "$url"; then
    # A refused address leaves nothing; a cut transfer keeps its bytes for the next run.
    [ -s "$part" ] || rm -f "$part"
    [ -f "$part" ] && die "download of $url cut after $(stat -c %s "$part") bytes; run again to resume"
    die "cannot download $url"
  fi
  verify "$part"
  mv -f "$part" "$final"
fi
echo "fetch-models: verified $final (architecture as expected, every tensor read)"
echo "Run the navigator on it (head c is bundled; heads a, b, d: README \"Getting the models\"):"
echo "  $build/bin/rasr-run --current A.jpg --goal B.jpg --backbone $final \\"
echo "    --heads distance_head_a.pt distance_head_b.pt $root/models/rasr-pairuav-2026/distance_head_c.pt distance_head_d.pt"
