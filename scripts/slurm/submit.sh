#!/usr/bin/env bash
# Submits the split job to Slurm: K extraction array tasks, then the merge job after them.
#
#   scripts/slurm/submit.sh K [rasr-pairuav arguments...]
#   scripts/slurm/submit.sh 100 --data-root /data/uavm --split test --models models/ --out /shared/out
#
# Extra sbatch options: $RASR_SBATCH_EXTRACT (e.g. "--cpus-per-task=16 --mem=32G --time=12:00:00"),
# $RASR_SBATCH_MERGE, and $RASR_SBATCH (both). RASR_SLURM_WAIT=1 waits for the merge job and
# returns its exit status. Prints the two job ids.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
shards=${1:?usage: $0 K rasr-pairuav-arguments...}
shift
[ "$shards" -ge 1 ] 2>/dev/null || { echo "submit.sh: K must be a positive number, got '$shards'" >&2; exit 2; }
# shellcheck disable=SC2086
array=$(sbatch --parsable ${RASR_SBATCH:-} ${RASR_SBATCH_EXTRACT:-} --array=0-$((shards - 1)) "$here/extract.sbatch" "$@")
array=${array%%;*}
wait=()
[ "${RASR_SLURM_WAIT:-0}" = 1 ] && wait=(--wait)
echo "extract array job: $array ($shards tasks)"
# shellcheck disable=SC2086
merge=$(sbatch --parsable "${wait[@]}" ${RASR_SBATCH:-} ${RASR_SBATCH_MERGE:-} --dependency=afterok:"$array" \
  --kill-on-invalid-dep=yes "$here/merge.sbatch" "$@")
echo "merge job: ${merge%%;*}"
