#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ with clang (-fsanitize=fuzzer,address,undefined) into
# ./build-fuzz and runs each for a while on its corpus (fuzz/corpus/<target>).
#
#   scripts/fuzz.sh [--seconds S] [--runs N] [--build-only] [TARGET...]
#
# TARGET: pickle safetensors npy csv config literal pair_json config_depth shard_identity
# frozen_manifest (default: all, one after another).
# --seconds S: time per target (default 60); --runs N: stop a target after N executions (or
# after S seconds, default 1800, whichever comes first).
# New interesting inputs go to build-fuzz/corpus/<target> (the committed corpus is only read);
# a crash leaves crash-* in build-fuzz/findings/<target>: add it to fuzz/corpus/<target> as
# crash_<what> once fixed, and ctest replays it from then on. The log of each run is
# build-fuzz/findings/<target>.log (its last "#N DONE" line gives the executions).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
seconds= runs= build_only=0 targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --runs) runs=$2; shift 2 ;;
    --build-only) build_only=1; shift ;;
    -h|--help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
[ ${#targets[@]} -eq 0 ] && targets=(pickle safetensors npy csv config literal pair_json config_depth shard_identity frozen_manifest)
cc=${RASR_FUZZ_CC:-clang-14} cxx=${RASR_FUZZ_CXX:-clang++-14}
command -v "$cxx" >/dev/null || { echo "fuzz.sh: $cxx not found (scripts/install-deps.sh installs clang-14)" >&2; exit 1; }
build=${RASR_FUZZ_BUILD_DIR:-$root/build-fuzz}
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
if [ ! -f "$build/CMakeCache.txt" ]; then
  # The libraries get coverage instrumentation (fuzzer-no-link); only the targets link libFuzzer.
  cmake -S "$root" -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" \
    -DCMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DRASR_WITH_TORCH=OFF -DRASR_BUILD_TESTS=OFF -DRASR_BUILD_TOOLS=OFF -DRASR_BUILD_BENCH=OFF -DRASR_FUZZ_ENGINE=ON
fi
cmake --build "$build" --parallel "${RASR_JOBS:-2}" --target "${targets[@]/#/fuzz_}"
[ "$build_only" = 1 ] && exit 0
status=0
for t in "${targets[@]}"; do
  mkdir -p "$build/corpus/$t" "$build/findings"
  # --runs alone stops at N executions or 30 minutes, whichever comes first.
  limit=(-max_total_time="${seconds:-60}")
  [ -n "$runs" ] && limit=(-runs="$runs" -max_total_time="${seconds:-1800}")
  echo "fuzz.sh: $t (${limit[*]})" >&2
  # -rss_limit_mb: a hostile size must be an error, not a huge allocation.
  if ! (cd "$build/findings" && UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
        "$build/bin/fuzz_$t" "${limit[@]}" -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=10 \
        -artifact_prefix="$build/findings/$t-" -print_final_stats=1 \
        "$build/corpus/$t" "$root/fuzz/corpus/$t" >"$build/findings/$t.log" 2>&1); then
    echo "fuzz.sh: $t found a problem; see $build/findings/$t.log and $build/findings/$t-*" >&2
    status=1
  fi
  grep -E "^#[0-9]+.*DONE|stat::number_of_executed_units" "$build/findings/$t.log" | tail -2 >&2 || true
done
exit $status
