#!/usr/bin/env bash
# Downloads what rasr's navigator runs on and verifies each file before it takes its final name:
# the MASt3R weights (2.75 GB; MASt3R's own download, under its licence, CC BY-NC-SA 4.0 plus its
# training sets' terms) and the four released RASR distance heads (lht-research/rasr-pairuav, MIT),
# all into one folder that `rasr-run --models DIR` then uses with the bundled calibration.
#   bash scripts/fetch-models.sh [--dest DIR] [--url URL] [--expect-config ARCH.json]
#                                [--heads a,b,c,d | none] [--heads-url BASE] [--no-backbone]
# --dest   where the files go (default models/mast3r); the checkpoint is named after the URL.
# --url    the checkpoint; default: the address naver/mast3r's README publishes for
#          MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth.
# --expect-config  the architecture to accept (JSON as `rasr-backbone --check` prints it);
#          default: the released MASt3R's.
# --heads  which released heads to fetch (default a,b,c,d; none: no heads).
# --heads-url  where distance_head_X.pt are (default: the release's repository at the commit
#          that published them); each must match its pinned git blob id whatever the address.
# --no-backbone  only the heads.
# Verification: a head is accepted when `git hash-object` gives the blob id the release's git tree
# records for it (pinned below); the checkpoint, for which naver publishes no digest, when
# `rasr-backbone --check` loads it completely (every tensor read and CRC-checked) and finds the
# expected architecture. A download goes to NAME.part and resumes from there when cut; a .part the
# server cannot continue (it ignores the range, or answers 416 because the .part is as long as the
# file or longer) starts again from zero. A fresh download that fails verification is kept as
# NAME.rejected with the reason. A file under its final name verified when it was fetched: a rerun
# verifies it again and, if that fails for any reason, reports it and keeps it, never deletes it.
# Uses curl and git (install-deps.sh --models) and builds rasr-backbone into the build directory
# when it is missing (RASR_BACKBONE: another one).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
url=https://download.europe.naverlabs.com/ComputerVision/MASt3R/MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth
# The commit of lht-research/rasr-pairuav that added models/distance_head_{a,b,c,d}.pt (unchanged
# since); an address at a commit serves the same bytes forever.
heads_url=https://raw.githubusercontent.com/lht-research/rasr-pairuav/bfa93f89f476562800fb4ff9609c0f682f55fe38/models
declare -A head_blob=(
  [a]=e66cb00f894f13e153cec83e5a701cceb629288b
  [b]=42cf6ce694dad81a3f53459f46d70995c56d7065
  [c]=94267a2901f20c4cdb2ed037c77a4f7fd6c7ebfc
  [d]=60af45a95c8210f3567b9d61214718141f84febe
)
dest=$root/models/mast3r
expect=()
heads=(a b c d)
want_backbone=1
die() { echo "fetch-models: $*" >&2; exit 1; }
while [ $# -gt 0 ]; do
  case "$1" in
    --dest) dest=${2:?--dest needs a directory}; shift 2 ;;
    --url) url=${2:?--url needs an address}; shift 2 ;;
    --expect-config) expect=(--expect-config "${2:?--expect-config needs a file}"); shift 2 ;;
    --heads)
      list=${2:?--heads needs a list such as a,b,c,d or none}; shift 2
      heads=()
      if [ "$list" != none ]; then
        IFS=, read -r -a heads <<< "$list"
        for h in "${heads[@]}"; do
          [ -n "${head_blob[$h]+x}" ] || die "--heads: '$h' is not a released head (a, b, c, d or none)"
        done
      fi ;;
    --heads-url) heads_url=${2:?--heads-url needs an address}; shift 2 ;;
    --no-backbone) want_backbone=0; shift ;;
    -h|--help) sed -n '2,26p' "$0" | cut -c3-; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
# Checked before anything is downloaded: a mistyped file would otherwise fail the verification.
if [ ${#expect[@]} -gt 0 ] && { [ ! -f "${expect[1]}" ] || [ ! -r "${expect[1]}" ]; }; then
  die "--expect-config ${expect[1]}: not a readable file"
fi

bash "$root/scripts/install-deps.sh" --models
build=${RASR_BUILD_DIR:-$root/build}
backbone=${RASR_BACKBONE:-$build/bin/rasr-backbone}
if [ "$want_backbone" -eq 1 ] && [ ! -x "$backbone" ]; then
  [ -n "${RASR_BACKBONE:-}" ] && die "RASR_BACKBONE=$backbone is not an executable"
  RASR_TARGETS=rasr-backbone bash "$root/scripts/build.sh"
fi
mkdir -p "$dest"
dest=$(cd "$dest" && pwd)
failures=0
failed() { echo "fetch-models: $*" >&2; failures=$((failures + 1)); }

# Verifiers: `verify_KIND FILE` returns 0 (accepted), 1 (refused: the file is wrong, reason on
# stdout) or 2 (no verdict: the verifier itself failed, reason on stdout).
verify_backbone() {
  local log rc=0
  log=$("$backbone" --check --backbone "$1" "${expect[@]}" 2>&1 >/dev/null) || rc=$?
  [ "$rc" -eq 0 ] && return 0
  # 1 is rasr's verdict on the file; anything else (a usage error, a kill, no program) is none.
  if [ "$rc" -ne 1 ]; then echo "rasr-backbone ended with status $rc: ${log:-no message}"; return 2; fi
  echo "${log#rasr-backbone: error: }"
  return 1
}
verify_head() {  # FILE LETTER
  local got
  got=$(git hash-object --no-filters -- "$1" 2>&1) || { echo "git hash-object failed: $got"; return 2; }
  [ "$got" = "${head_blob[$2]}" ] && return 0
  echo "git blob id $got, expected ${head_blob[$2]}"
  return 1
}

# download URL PART KIND [LETTER]: into PART, resuming a PART already there; 0 when complete.
download() {
  local url=$1 part=$2 kind=$3 letter=${4:-} code rc
  local progress=(--silent --show-error)
  [ -t 2 ] && progress=(--progress-bar)
  local curl_args=("${progress[@]}" --fail --location --retry 3 --connect-timeout 30 --write-out '%{http_code}')
  if [ -s "$part" ]; then
    echo "fetch-models: resuming after $(stat -c %s "$part") bytes of $part"
    rc=0
    code=$(curl "${curl_args[@]}" --continue-at - --output "$part" "$url") || rc=$?
    # curl takes a 416 to a resume as "already complete": the .part is as long as the file (a run
    # stopped before its rename) or longer (stale). Only a .part that verifies is kept; any other
    # starts again from zero, as when the server ignores the range (curl status 33).
    if [ "$rc" -eq 0 ] && [ "$code" = 416 ] && "verify_$kind" "$part" "$letter" > /dev/null; then
      return 0
    elif [ "$rc" -eq 33 ] || { [ "$rc" -eq 0 ] && [ "$code" = 416 ]; }; then
      echo "fetch-models: the server cannot continue $part ($([ "$rc" -eq 33 ] && echo "it ignores the range" || echo "416: the .part is not shorter than the file")); downloading it again from the start"
      rm -f "$part"
    elif [ "$rc" -eq 0 ]; then
      return 0
    else
      report_cut "$url" "$part" "$rc"
      return 1
    fi
  fi
  rc=0
  code=$(curl "${curl_args[@]}" --output "$part" "$url") || rc=$?
  [ "$rc" -eq 0 ] && return 0
  report_cut "$url" "$part" "$rc"
  return 1
}
report_cut() {  # URL PART CURL_RC
  # A refused address leaves nothing; a cut transfer keeps its bytes for the next run.
  [ -s "$2" ] || rm -f "$2"
  if [ -f "$2" ]; then failed "download of $1 cut after $(stat -c %s "$2") bytes (curl status $3); run again to resume"
  else failed "cannot download $1 (curl status $3)"; fi
}

# fetch KIND URL FINAL [LETTER]: FINAL verified, from the URL if it is not there yet.
fetch() {
  local kind=$1 url=$2 final=$3 letter=${4:-} why rc
  local part=$final.part rejected=$final.rejected
  if [ -f "$final" ]; then
    echo "fetch-models: $final is there; verifying it again"
    rc=0; why=$("verify_$kind" "$final" "$letter") || rc=$?
    if [ "$rc" -eq 0 ]; then echo "fetch-models: verified $final"; return 0; fi
    # It verified when it was fetched: whatever fails now (the verifier, its options, the file),
    # the user decides; the file stays.
    failed "$final no longer verifies (kept, not deleted): $why"
    return 0
  fi
  echo "fetch-models: $url -> $final"
  download "$url" "$part" "$kind" "$letter" || return 0
  rc=0; why=$("verify_$kind" "$part" "$letter") || rc=$?
  case "$rc" in
    0) mv -f "$part" "$final"; echo "fetch-models: verified $final" ;;
    2) failed "cannot verify $part (kept for the next run): $why" ;;
    *) mv -f "$part" "$rejected"
       failed "refused $url (kept as $rejected): $why" ;;
  esac
}

for h in "${heads[@]}"; do
  fetch head "$heads_url/distance_head_$h.pt" "$dest/distance_head_$h.pt" "$h"
done
if [ "$want_backbone" -eq 1 ]; then
  name=${url##*/}
  name=${name%%\?*}
  [ -n "$name" ] || die "cannot name the file after $url (it ends in /)"
  fetch backbone "$url" "$dest/$name"
  final=$dest/$name
fi
[ "$failures" -eq 0 ] || die "$failures file(s) not verified (see above)"

echo "fetch-models: every file verified in $dest"
missing=()
for h in a b c d; do [ -f "$dest/distance_head_$h.pt" ] || missing+=("$h"); done
pths=("$dest"/*.pth)
if [ ${#missing[@]} -eq 0 ] && [ ${#pths[@]} -eq 1 ] && [ -f "${pths[0]}" ]; then
  echo "Run the released chain (four heads and the checkpoint from $dest, the bundled calibration):"
  echo "  $build/bin/rasr-run --models $dest --goal B.jpg --current A.jpg"
elif [ "$want_backbone" -eq 1 ]; then
  [ ${#missing[@]} -eq 0 ] ||
    echo "fetch-models: heads not in $dest: ${missing[*]} (fetch them with --heads $(IFS=,; echo "${missing[*]}"))"
  echo "Run the navigator on it:"
  echo "  $build/bin/rasr-run --goal B.jpg --current A.jpg --backbone $final \\"
  echo "    --heads $dest/distance_head_a.pt $dest/distance_head_b.pt $dest/distance_head_c.pt $dest/distance_head_d.pt"
fi
