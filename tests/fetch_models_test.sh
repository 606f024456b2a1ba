#!/usr/bin/env bash
# scripts/fetch-models.sh offline: the fixture checkpoint served from 127.0.0.1 by
# tests/range_server.py (python3's http.server with Range), four cases: a full download (and a
# rerun that re-verifies), a resume after a cut, corrupt / truncated / other-architecture files
# refused and removed, and a wrong URL.
#   fetch_models_test.sh SOURCE_DIR RASR_BACKBONE PYTHON3
set -euo pipefail
src=$1 backbone=$2 python=$3
work=$(mktemp -d "${TMPDIR:-/tmp}/rasr-fetch-test.XXXXXX")
server=
stop_server() { if [ -n "$server" ]; then kill "$server" 2>/dev/null || true; wait "$server" 2>/dev/null || true; server=; fi; }
trap 'stop_server; rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
fixture=$src/tests/data/mast3r/model.pth
arch=$src/tests/data/mast3r/architecture.json
size=$(stat -c %s "$fixture")
mkdir "$work/www"
cp "$fixture" "$work/www/model.pth"
head -c $(( size / 2 )) "$fixture" > "$work/www/truncated.pth"
# 64 bytes in the middle of the tensor data inverted: the zip CRC of that record no longer holds.
"$python" -c "import sys; b = bytearray(open(sys.argv[1], 'rb').read()); m = len(b) // 2
b[m:m + 64] = bytes(x ^ 0xFF for x in b[m:m + 64]); open(sys.argv[2], 'wb').write(b)" "$fixture" "$work/www/corrupt.pth"

start_server() {  # [--cut-after N]
  rm -f "$work/port" "$work/requests.log"
  "$python" "$src/tests/range_server.py" --root "$work/www" --port-file "$work/port" --log "$work/requests.log" \
    --lifetime 300 "$@" &
  server=$!
  for _ in $(seq 100); do [ -s "$work/port" ] && break; sleep 0.1; done
  [ -s "$work/port" ] || fail "the test server did not start"
  base=http://127.0.0.1:$(cat "$work/port")
}
# fetch NAME DEST_SUBDIR [args]: runs fetch-models.sh, output in $work/NAME.out, sets rc.
fetch() {
  local name=$1 dest=$2
  shift 2
  rc=0
  RASR_BACKBONE=$backbone bash "$src/scripts/fetch-models.sh" --dest "$work/$dest" "$@" > "$work/$name.out" 2>&1 || rc=$?
  echo "--- $name (rc $rc)"; cat "$work/$name.out"
}
expect_refused() {  # name dest file pattern
  [ "$rc" -ne 0 ] || fail "$1: accepted"
  grep -q "$4" "$work/$1.out" || fail "$1: no '$4' in the message"
  [ ! -e "$work/$2/$3" ] || fail "$1: $3 left under its final name"
  [ ! -e "$work/$2/$3.part" ] || fail "$1: $3.part left behind"
}

start_server
# 1. A full download, then a rerun that finds and re-verifies the file.
fetch full d1 --url "$base/model.pth" --expect-config "$arch"
[ "$rc" -eq 0 ] || fail "full download failed"
cmp "$fixture" "$work/d1/model.pth" || fail "downloaded file differs from the fixture"
[ ! -e "$work/d1/model.pth.part" ] || fail "the .part file stayed"
grep -q "rasr-run .*--backbone $work/d1/model.pth" "$work/full.out" || fail "no rasr-run command for the file"
fetch again d1 --url "$base/model.pth" --expect-config "$arch"
[ "$rc" -eq 0 ] && grep -q "verifying it again" "$work/again.out" || fail "rerun did not re-verify"
[ "$(wc -l < "$work/requests.log")" -eq 1 ] || fail "rerun downloaded again"

# 2. A transfer cut after 5 MB, then a resume from there (a Range request), byte-identical.
stop_server
start_server --cut-after 5000000
fetch cut d2 --url "$base/model.pth" --expect-config "$arch"
[ "$rc" -ne 0 ] && grep -q "run again to resume" "$work/cut.out" || fail "a cut transfer was not reported"
[ ! -e "$work/d2/model.pth" ] || fail "a cut transfer left the final name"
[ "$(stat -c %s "$work/d2/model.pth.part")" -eq 5000000 ] || fail "the cut did not keep its 5000000 bytes"
fetch resume d2 --url "$base/model.pth" --expect-config "$arch"
[ "$rc" -eq 0 ] || fail "resume failed"
grep -q "^/model.pth bytes=5000000-$" "$work/requests.log" || fail "no resume request: $(cat "$work/requests.log")"
cmp "$fixture" "$work/d2/model.pth" || fail "resumed file differs from the fixture"

# 3. Corrupt, truncated, and another architecture (the fixture against the released one).
fetch corrupt d3 --url "$base/corrupt.pth" --expect-config "$arch"
expect_refused corrupt d3 corrupt.pth "refused $base/corrupt.pth"
fetch truncated d3 --url "$base/truncated.pth" --expect-config "$arch"
expect_refused truncated d3 truncated.pth "refused $base/truncated.pth"
fetch other d3 --url "$base/model.pth"
expect_refused other d3 model.pth "not the expected MASt3R architecture"
grep -q "enc_embed_dim: expected 1024, found 32" "$work/other.out" || fail "other: the difference is not named"

# 4. A wrong URL: a clear message, nothing left.
fetch missing d4 --url "$base/no-such-model.pth" --expect-config "$arch"
expect_refused missing d4 no-such-model.pth "cannot download $base/no-such-model.pth"
stop_server
echo "fetch-models: all four cases pass"
