#!/usr/bin/env bash
# After every extraction shard: merge the shards (rasr-merge), then the heads and calibration
# stages of rasr-pairuav, giving OUT/result.zip. Takes the same arguments as extract.sbatch;
# submit it with --dependency=afterok:<array job id> (scripts/slurm/submit.sh does).
#SBATCH --job-name=rasr-merge
#SBATCH --output=rasr-merge_%j.log
set -euo pipefail
out=
args=("$@")
for ((i = 0; i < ${#args[@]}; ++i)); do
  case "${args[i]}" in
    --out) out=${args[i + 1]:-} ;;
    --out=*) out=${args[i]#--out=} ;;
  esac
done
[ -n "$out" ] || { echo "merge.sbatch: give the job's --out folder" >&2; exit 2; }
bin=${RASR_BIN_DIR:+$RASR_BIN_DIR/}
threads=${SLURM_CPUS_PER_TASK:-0}
shopt -s nullglob
features=("$out"/shards/features_*.csv)
headings=("$out"/shards/heading_predictions_*.csv)
summaries=("$out"/shards/summary_*.json)
[ ${#features[@]} -gt 0 ] || { echo "merge.sbatch: no shards in $out/shards" >&2; exit 1; }
[ ${#summaries[@]} -gt 0 ] || { echo "merge.sbatch: no shard summaries in $out/shards" >&2; exit 1; }
# Every shard summary records the number of pairs of the whole split: all of them must be there.
total=$(grep -ho '"total_pairs": [0-9]*' "${summaries[@]}" | awk '{print $2}' | sort -u)
[ -n "$total" ] && [ "$(echo "$total" | wc -l)" -eq 1 ] || { echo "merge.sbatch: shard summaries disagree on total_pairs: $total" >&2; exit 1; }
"${bin}rasr-merge" --expected-rows "$total" --out "$out/features.csv" "${features[@]}"
if [ ${#headings[@]} -gt 0 ]; then
  "${bin}rasr-merge" --expected-rows "$total" --out "$out/heading_predictions.csv" "${headings[@]}"
fi
export RASR_PROGRESS=${RASR_PROGRESS:-1}
exec "${bin}rasr-pairuav" --stage heads,calibrate --threads "$threads" "$@"
