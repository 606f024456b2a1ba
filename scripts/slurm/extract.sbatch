#!/usr/bin/env bash
# One array task = one shard of the extraction stage of rasr-pairuav.
#
#   sbatch --array=0-99 scripts/slurm/extract.sbatch --data-root /data/uavm --split test \
#       --models models/ --out /shared/out
#
# The arguments are rasr-pairuav's (the same for every task). Task $SLURM_ARRAY_TASK_ID of
# $SLURM_ARRAY_TASK_COUNT writes OUT/shards/features_<I>.csv, heading_predictions_<I>.csv and
# summary_<I>.json, I counted from the array's first index (use one contiguous range, e.g.
# --array=0-99 or --array=0-99%20 to run at most 20 at once). A task that is requeued or
# resubmitted resumes its shard. OUT must be on a file system every node sees.
# Tools are taken from $RASR_BIN_DIR when set, else from PATH.
#SBATCH --job-name=rasr-extract
#SBATCH --output=rasr-extract_%A_%a.log
#SBATCH --requeue
set -euo pipefail
: "${SLURM_ARRAY_TASK_ID:?submit as an array job: sbatch --array=0-(K-1) $0 ...}"
count=${SLURM_ARRAY_TASK_COUNT:?this Slurm does not set SLURM_ARRAY_TASK_COUNT}
shard=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-0}))
threads=${SLURM_CPUS_PER_TASK:-0}
bin=${RASR_BIN_DIR:+$RASR_BIN_DIR/}
export RASR_PROGRESS=${RASR_PROGRESS:-1}  # rate and ETA in the task's log
exec "${bin}rasr-pairuav" --stage extract --num-shards "$count" --shard-id "$shard" --threads "$threads" "$@"
