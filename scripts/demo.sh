#!/usr/bin/env bash
# The RASR calibration demo on SYNTHETIC PairUAV-like data, end to end:
#   install deps + build the four tools (scripts/build.sh) -> generate (rasr-synth) -> scene split + fit +
#   ablation report + plots (rasr-fit) -> calibrate the held-out scenes with the fitted files
#   (rasr-calibrate) -> score result.txt against the labels (rasr-eval).
# Environment: RASR_BUILD_DIR (default ./build), RASR_DEMO_OUT (default $RASR_BUILD_DIR/demo),
# RASR_DEMO_ROWS / RASR_DEMO_SCENES / RASR_DEMO_SEED, RASR_JOBS (build parallelism),
# RASR_DEMO_TRAIN_HEADS=1 (also train the heads with LibTorch on synthetic feature rows).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
# Only the tools run below, without LibTorch (unless heads are trained), and only the torch-free
# library's packages: scripts/test.sh continues this build.
targets="rasr-synth rasr-fit rasr-calibrate rasr-eval"
torch=OFF
[ "${RASR_DEMO_TRAIN_HEADS:-0}" = 1 ] && { targets+=" rasr-heads"; torch=ON; }
RASR_TARGETS=$targets RASR_WITH_TORCH=$torch bash "$root/scripts/build.sh"
build=${RASR_BUILD_DIR:-$root/build}
bin=$build/bin
out=${RASR_DEMO_OUT:-$build/demo}
rows=${RASR_DEMO_ROWS:-120000}
scenes=${RASR_DEMO_SCENES:-240}
seed=${RASR_DEMO_SEED:-2026}
mkdir -p "$out"
start=$(date +%s)

echo "== 1/4 generating $rows SYNTHETIC labelled pairs in $scenes scenes (seed $seed)"
"$bin/rasr-synth" --out "$out/synthetic_calibration.csv" --rows "$rows" --scenes "$scenes" --seed "$seed"

echo "== 2/4 fitting on 70% of the scenes, ablation on the 30% held out"
"$bin/rasr-fit" --calib "$out/synthetic_calibration.csv" --out "$out/fit" --holdout-fraction 0.3 --seed 7 \
  > "$out/fit_summary.json"

echo "== 3/4 calibrating the held-out scenes with the fitted config (rasr-calibrate)"
h=$out/fit/holdout
"$bin/rasr-calibrate" --heads "$h/distance_head_a.csv" "$h/distance_head_b.csv" "$h/distance_head_c.csv" \
  "$h/distance_head_d.csv" --heading "$h/heading_predictions.csv" \
  --calibration "$out/fit/lastmeter_config.json" --heading-transform "$out/fit/heading_transform.json" \
  --out "$out/calibrated" > "$out/calibrate_summary.json"

echo "== 4/4 scoring result.txt against the held-out labels (rasr-eval)"
"$bin/rasr-eval" --result "$out/calibrated/result.txt" --truth "$h/labels.csv" --out "$out/score.json"

if [ "${RASR_DEMO_TRAIN_HEADS:-0}" = 1 ]; then
  echo "== extra: training the four head families + public MLP on SYNTHETIC 422-value feature rows"
  "$bin/rasr-synth" --out "$out/heads_calibration.csv" --features "$out/heads_features.csv" --feature-count 422 \
    --rows 20000 --scenes 80 --seed "$seed" > /dev/null
  "$bin/rasr-fit" --train-heads --features "$out/heads_features.csv" --out "$out/train" --holdout-fraction 0.25 \
    --seed 7 > "$out/train_summary.json"
  models=()
  for ckpt in "$out"/train/heads/*.pt; do models+=(--model "$ckpt"); done
  "$bin/rasr-heads" --features "$out/heads_features.csv" "${models[@]}" --out "$out/train/evaluated" > /dev/null
  echo "  checkpoints: $out/train/heads/*.pt (torch.load-able); rasr-heads outputs: $out/train/evaluated/"
fi

echo
sed -n '/## Ablation/,/^Metrics/p' "$out/fit/report.md"
echo
echo "done in $(( $(date +%s) - start )) s (after the build). SYNTHETIC data: a benchmark of the procedure."
echo "  report:     $out/fit/report.md  (and report.json)"
echo "  plots:      $out/fit/plots/distance_error_by_range.png, $out/fit/plots/mixture_weights.png"
echo "  configs:    $out/fit/lastmeter_config.json, $out/fit/heading_transform.json"
echo "  result.txt: $out/calibrated/result.txt  (score: $out/score.json)"
