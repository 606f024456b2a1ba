#!/usr/bin/env bash
# Every figure of the "first command" measurements (issue #32), on the released architecture
# with random weights: a ~2.75 GB .pth written once under $RASR_BENCH_DIR (default
# /var/tmp/rasr_bench; never in the repository). Run it on a quiet machine, page cache warm:
#   bench/first_command.sh                    # this build (build/bin)
#   MAIN_BIN=/path/to/other/build/bin bench/first_command.sh   # also that build, for comparison
# Lines, per build and precision:
#   rasr-bench-load ...      load_seconds, first_pair_seconds, pair_seconds, first_over_steady,
#                            peak_rss_mb (rasr-bench-load --help); again with --single-size
#                            (the images' size only, as rasr-run loads), where the build has it
#   first_command ...        rasr-run --current A --goal B from process start to its exit (a
#                            single_size model where the build has it), and
#                            its peak RSS (/usr/bin/time), and with RASR_KEEP_MALLOC=1 (glibc's
#                            default malloc, no retained free memory)
#   load_alone ...           rasr-backbone --check (reads and checks every tensor)
#   torch_load ...           bench/torch_load.py: PyTorch's torch.load of the same file
#   roofline / bf16 ratio    rasr-bench-backbone's steady state, fp32 and bf16 in one run
#   extract cost             rasr-bench-extract's per-pair seconds (reuse), fp32 and bf16, and
#                            the official test split's core-hours from them
# Steps can be skipped: SKIP="steady extract torch".
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${RASR_BIN:-$root/build/bin}
dir=${RASR_BENCH_DIR:-/var/tmp/rasr_bench}
threads=${THREADS:-2}
skip=" ${SKIP:-} "
ckpt=$dir/mast3r_released_random.pth
a=$root/tests/data/mast3r/image_a.png
b=$root/tests/data/mast3r/image_b.png
head=$root/models/rasr-pairuav-2026/distance_head_c.pt  # the release calibration wants four heads
heads=(--heads "$head" "$head" "$head" "$head")
mkdir -p "$dir"
[ -f "$ckpt" ] || "$bin/rasr-bench-load" --write-random "$ckpt"
cat "$ckpt" > /dev/null  # page cache warm

timed() {  # label, command...: wall seconds, peak RSS and system seconds of one process
  local label=$1; shift
  local out=$dir/timed.txt
  /usr/bin/time -o "$out" -f "%e %M %S" "$@" > /dev/null 2> "$dir/timed.err" || { echo "$label failed:"; tail -3 "$dir/timed.err"; return 0; }
  read -r wall rss sys < <(tail -1 "$out")
  echo "$label wall_seconds=$wall peak_rss_mb=$(( rss / 1024 )) system_seconds=$sys"
}

builds=("this:$bin")
[ -n "${MAIN_BIN:-}" ] && builds+=("other:$MAIN_BIN")
for entry in "${builds[@]}"; do
  name=${entry%%:*}; b_dir=${entry#*:}
  echo "== build $name ($b_dir)"
  for p in fp32 bf16; do
    if [ -x "$b_dir/rasr-bench-load" ]; then
      echo "rasr-bench-load $("$b_dir/rasr-bench-load" --checkpoint "$ckpt" --threads "$threads" --precision $p --runs 2)"
      if "$b_dir/rasr-bench-load" --help | grep -q -- --single-size; then
        echo "rasr-bench-load $("$b_dir/rasr-bench-load" --checkpoint "$ckpt" --threads "$threads" --precision $p --runs 2 --single-size)"
      fi
    fi
    timed "first_command precision=$p" "$b_dir/rasr-run" --backbone "$ckpt" --current "$a" --goal "$b" --threads "$threads" --precision $p "${heads[@]}"
    RASR_KEEP_MALLOC=1 timed "first_command precision=$p RASR_KEEP_MALLOC=1" \
      "$b_dir/rasr-run" --backbone "$ckpt" --current "$a" --goal "$b" --threads "$threads" --precision $p "${heads[@]}"
    timed "load_alone precision=$p" "$b_dir/rasr-backbone" --check --backbone "$ckpt" --threads "$threads" --precision $p
  done
  if [[ $skip != *" steady "* ]]; then
    "$b_dir/rasr-bench-backbone" --threads "$threads" --runs 2 --precision fp32 bf16 --matmul-size 2048 |
      grep -E "roofline_ratio|bf16_over_fp32|ratio|precision=" || true
  fi
  if [[ $skip != *" extract "* ]]; then
    for p in fp32 bf16; do
      flag=(); [ $p = bf16 ] && flag=(--precision bf16)
      line=$("$b_dir/rasr-bench-extract" --images 8 --threads "$threads" "${flag[@]}" 2>/dev/null | tail -1) || line="(no --precision in this build)"
      reuse=$(sed -n 's/.*per_pair_seconds_reuse=\([0-9.]*\).*/\1/p' <<<"$line")
      hours=""
      [ -n "$reuse" ] && hours=$(python3 -c "print(f'{2773116 * $reuse * $threads / 3600:.0f}')")
      echo "extract precision=$p $line test_split_core_hours_reuse=$hours"
    done
  fi
done
if [[ $skip != *" torch "* ]]; then
  # Debian's python3-torch is /usr/bin/python3's; a python3 earlier on PATH may lack it.
  py=${PYTHON:-python3}
  "$py" -c "import torch" 2>/dev/null || py=/usr/bin/python3
  echo "torch_load $(OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-SkylakeX} "$py" "$root/bench/torch_load.py" "$ckpt" --threads "$threads" 2>&1 | tail -1)"
fi
