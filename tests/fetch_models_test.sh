#!/usr/bin/env bash
# scripts/fetch-models.sh offline: the fixture checkpoint and the released head c served from
# 127.0.0.1 by tests/range_server.py (python3's http.server with Range). The checkpoint: a full
# download (and a rerun that re-verifies), a resume after a cut, .part files the server cannot
# continue (it ignores the range; 416 for a .part as long as the file or longer), corrupt /
# truncated / other-architecture downloads refused and kept as .rejected, a wrong URL, and a
# verified file kept whatever its re-verification meets (another architecture asked for, a killed
# verifier, a mistyped --expect-config). The heads: head c fetched and verified by its pinned git
# blob id, a tampered head refused, a verified head that changed kept and reported.
#   fetch_models_test.sh SOURCE_DIR RASR_BACKBONE PYTHON3
# RASR_BACKBONE empty (a build without LibTorch): only the head cases.
set -euo pipefail
src=$1 backbone=$2 python=$3
work=$(mktemp -d "${TMPDIR:-/tmp}/rasr-fetch-test.XXXXXX")
server=
stop_server() { if [ -n "$server" ]; then kill "$server" 2>/dev/null || true; wait "$server" 2>/dev/null || true; server=; fi; }
trap 'stop_server; rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
fixture=$src/tests/data/mast3r/model.pth
arch=$src/tests/data/mast3r/architecture.json
head_c=$src/models/rasr-pairuav-2026/distance_head_c.pt
size=$(stat -c %s "$fixture")
mkdir -p "$work/www/models" "$work/www/tampered"
cp "$fixture" "$work/www/model.pth"
cp "$head_c" "$work/www/models/distance_head_c.pt"
head -c $(( size / 2 )) "$fixture" > "$work/www/truncated.pth"
# 64 bytes in the middle inverted: the checkpoint's zip CRC of that record, or the head's blob id,
# no longer holds.
invert_middle() {
  "$python" -c "import sys; b = bytearray(open(sys.argv[1], 'rb').read()); m = len(b) // 2
b[m:m + 64] = bytes(x ^ 0xFF for x in b[m:m + 64]); open(sys.argv[2], 'wb').write(b)" "$1" "$2"
}
invert_middle "$fixture" "$work/www/corrupt.pth"
invert_middle "$head_c" "$work/www/tampered/distance_head_c.pt"

start_server() {  # [--cut-after N] [--ignore-range]
  rm -f "$work/port" "$work/requests.log"
  "$python" "$src/tests/range_server.py" --root "$work/www" --port-file "$work/port" --log "$work/requests.log" \
    --lifetime 300 "$@" &
  server=$!
  for _ in $(seq 300); do [ -s "$work/port" ] && break; sleep 0.1; done
  [ -s "$work/port" ] || fail "the test server did not start"
  base=http://127.0.0.1:$(cat "$work/port")
  touch "$work/requests.log"
}
# fetch NAME DEST_SUBDIR [args]: runs fetch-models.sh, output in $work/NAME.out, sets rc.
fetch() {
  local name=$1 dest=$2
  shift 2
  rc=0
  RASR_BACKBONE=${verifier:-$backbone} bash "$src/scripts/fetch-models.sh" --dest "$work/$dest" "$@" \
    > "$work/$name.out" 2>&1 || rc=$?
  echo "--- $name (rc $rc)"; cat "$work/$name.out"
}
requests() { wc -l < "$work/requests.log"; }
expect_refused() {  # name dest file pattern
  [ "$rc" -ne 0 ] || fail "$1: accepted"
  grep -q "$4" "$work/$1.out" || fail "$1: no '$4' in the message"
  [ ! -e "$work/$2/$3" ] || fail "$1: $3 left under its final name"
  [ ! -e "$work/$2/$3.part" ] || fail "$1: $3.part left behind"
}
expect_kept() {  # name file original pattern: a verified file that no longer verifies stays as it was
  [ "$rc" -ne 0 ] || fail "$1: a failed re-verification was not reported"
  grep -q "no longer verifies (kept, not deleted)" "$work/$1.out" || fail "$1: not reported as kept"
  grep -q "$4" "$work/$1.out" || fail "$1: no '$4' in the message"
  cmp "$2" "$3" || fail "$1: the verified file was changed or removed"
}

start_server
# Heads (no checkpoint): head c by its blob id, then a rerun that re-verifies without a request.
fetch head_c h1 --no-backbone --heads c --heads-url "$base/models"
[ "$rc" -eq 0 ] || fail "head c was not fetched"
cmp "$head_c" "$work/h1/distance_head_c.pt" || fail "head c differs from the fixture"
[ "$(git hash-object "$work/h1/distance_head_c.pt")" = 94267a2901f20c4cdb2ed037c77a4f7fd6c7ebfc ] || fail "head c's blob id"
grep -q "^/models/distance_head_c.pt -$" "$work/requests.log" || fail "head c was not asked at --heads-url"
fetch head_again h1 --no-backbone --heads c --heads-url "$base/models"
[ "$rc" -eq 0 ] && grep -q "verifying it again" "$work/head_again.out" || fail "head rerun did not re-verify"
[ "$(requests)" -eq 1 ] || fail "head rerun downloaded again"
# A head whose bytes are not the released ones: refused and kept as .rejected, never final.
fetch head_tampered h2 --no-backbone --heads c --heads-url "$base/tampered"
expect_refused head_tampered h2 distance_head_c.pt "expected 94267a2901f20c4cdb2ed037c77a4f7fd6c7ebfc"
cmp "$work/www/tampered/distance_head_c.pt" "$work/h2/distance_head_c.pt.rejected" || fail "the rejected head's bytes were not kept"
# A verified head that changed since: reported, kept as it is.
cp "$work/www/tampered/distance_head_c.pt" "$work/h1/distance_head_c.pt"
fetch head_changed h1 --no-backbone --heads c --heads-url "$base/models"
expect_kept head_changed "$work/h1/distance_head_c.pt" "$work/www/tampered/distance_head_c.pt" "git blob id"
# A head the server does not have, and a name that is no released head.
fetch head_missing h3 --no-backbone --heads a --heads-url "$base/models"
expect_refused head_missing h3 distance_head_a.pt "cannot download $base/models/distance_head_a.pt"
fetch head_bad h3 --no-backbone --heads c,e
[ "$rc" -ne 0 ] && grep -q "'e' is not a released head" "$work/head_bad.out" || fail "--heads e was accepted"
if [ -z "$backbone" ]; then
  stop_server
  echo "fetch-models: the head cases pass (no rasr-backbone: checkpoint cases not run)"
  exit 0
fi

# 1. A full download (with head c beside it), then a rerun that finds and re-verifies both.
stop_server
start_server
fetch full d1 --url "$base/model.pth" --expect-config "$arch" --heads c --heads-url "$base/models"
[ "$rc" -eq 0 ] || fail "full download failed"
cmp "$fixture" "$work/d1/model.pth" || fail "downloaded file differs from the fixture"
cmp "$head_c" "$work/d1/distance_head_c.pt" || fail "head c beside the checkpoint differs"
[ ! -e "$work/d1/model.pth.part" ] || fail "the .part file stayed"
grep -q "rasr-run .*--backbone $work/d1/model.pth" "$work/full.out" || fail "no rasr-run command for the file"
grep -q -- "--heads .*$work/d1/distance_head_c.pt" "$work/full.out" || fail "no head c in the rasr-run command"
grep -q "heads not in $work/d1: a b d (fetch them with --heads a,b,d)" "$work/full.out" || fail "the missing heads are not named"
fetch again d1 --url "$base/model.pth" --expect-config "$arch" --heads c --heads-url "$base/models"
[ "$rc" -eq 0 ] && [ "$(grep -c "verifying it again" "$work/again.out")" -eq 2 ] || fail "rerun did not re-verify"
[ "$(requests)" -eq 2 ] || fail "rerun downloaded again"

# 2. Never deleted once verified: another architecture asked for, a mistyped --expect-config, a
# verifier killed by a signal.
fetch other_arch d1 --url "$base/model.pth" --heads none
expect_kept other_arch "$work/d1/model.pth" "$fixture" "enc_embed_dim: expected 1024, found 32"
fetch typo d1 --url "$base/model.pth" --heads none --expect-config "$work/no-such-architecture.json"
[ "$rc" -ne 0 ] && grep -q "no-such-architecture.json: not a readable file" "$work/typo.out" || fail "typo: not refused up front"
cmp "$fixture" "$work/d1/model.pth" || fail "typo: the verified file was touched"
printf '#!/bin/sh\nkill -9 $$\n' > "$work/killed-verifier"
chmod +x "$work/killed-verifier"
verifier=$work/killed-verifier fetch killed d1 --url "$base/model.pth" --heads none --expect-config "$arch"
expect_kept killed "$work/d1/model.pth" "$fixture" "status 137"
[ "$(requests)" -eq 2 ] || fail "a failed re-verification downloaded again"

# 3. A transfer cut after 5 MB, then a resume from there (a Range request), byte-identical.
stop_server
start_server --cut-after 5000000
fetch cut d2 --url "$base/model.pth" --expect-config "$arch" --heads none
[ "$rc" -ne 0 ] && grep -q "run again to resume" "$work/cut.out" || fail "a cut transfer was not reported"
[ ! -e "$work/d2/model.pth" ] || fail "a cut transfer left the final name"
[ "$(stat -c %s "$work/d2/model.pth.part")" -eq 5000000 ] || fail "the cut did not keep its 5000000 bytes"
fetch resume d2 --url "$base/model.pth" --expect-config "$arch" --heads none
[ "$rc" -eq 0 ] || fail "resume failed"
grep -q "^/model.pth bytes=5000000-$" "$work/requests.log" || fail "no resume request: $(cat "$work/requests.log")"
cmp "$fixture" "$work/d2/model.pth" || fail "resumed file differs from the fixture"

# 4. .part files the server cannot continue start again: a server that ignores the range, a
# .part longer than the file (416); a .part as long as the file (416) that verifies is taken.
stop_server
start_server --ignore-range
mkdir -p "$work/d5" "$work/d6" "$work/d7"
head -c 5000000 "$fixture" > "$work/d5/model.pth.part"
fetch no_range d5 --url "$base/model.pth" --expect-config "$arch" --heads none
[ "$rc" -eq 0 ] && grep -q "it ignores the range" "$work/no_range.out" || fail "no_range: not restarted"
cmp "$fixture" "$work/d5/model.pth" || fail "no_range: the file differs from the fixture"
[ "$(tr '\n' ' ' < "$work/requests.log")" = "/model.pth bytes=5000000- /model.pth - " ] || fail "no_range: $(cat "$work/requests.log")"
stop_server
start_server
{ cat "$fixture"; head -c 4096 /dev/zero; } > "$work/d6/model.pth.part"
fetch too_long d6 --url "$base/model.pth" --expect-config "$arch" --heads none
[ "$rc" -eq 0 ] && grep -q "416: the .part is not shorter than the file" "$work/too_long.out" || fail "too_long: not restarted"
cmp "$fixture" "$work/d6/model.pth" || fail "too_long: the file differs from the fixture"
cp "$fixture" "$work/d7/model.pth.part"
fetch whole_part d7 --url "$base/model.pth" --expect-config "$arch" --heads none
[ "$rc" -eq 0 ] && ! grep -q "again from the start" "$work/whole_part.out" || fail "whole_part: a complete .part was not taken"
cmp "$fixture" "$work/d7/model.pth" || fail "whole_part: the file differs from the fixture"

# 5. Corrupt, truncated, and another architecture (the fixture against the released one): each
# refused, its bytes kept as .rejected.
fetch corrupt d3 --url "$base/corrupt.pth" --expect-config "$arch" --heads none
expect_refused corrupt d3 corrupt.pth "refused $base/corrupt.pth (kept as $work/d3/corrupt.pth.rejected)"
cmp "$work/www/corrupt.pth" "$work/d3/corrupt.pth.rejected" || fail "corrupt: the rejected bytes were not kept"
fetch truncated d3 --url "$base/truncated.pth" --expect-config "$arch" --heads none
expect_refused truncated d3 truncated.pth "refused $base/truncated.pth"
fetch other d3 --url "$base/model.pth" --heads none
expect_refused other d3 model.pth "not the expected MASt3R architecture"
grep -q "enc_embed_dim: expected 1024, found 32" "$work/other.out" || fail "other: the difference is not named"

# 6. A wrong URL: a clear message, nothing left.
fetch missing d4 --url "$base/no-such-model.pth" --expect-config "$arch" --heads none
expect_refused missing d4 no-such-model.pth "cannot download $base/no-such-model.pth"
stop_server
echo "fetch-models: all cases pass"
