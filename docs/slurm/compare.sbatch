#!/usr/bin/env bash
# A SLURM job array for `nav compare` on a cluster: train the policies once, then let each
# array task evaluate one shard of the units into its own folder, then merge.
#
#   sbatch --wait docs/slurm/compare.sbatch train     # one job: trains what runs/ lacks
#   sbatch --wait --array=0-3 docs/slurm/compare.sbatch shard
#   nav merge results/compare results/compare-shard-*  # join, then rebuild the table:
#   nav --profile paper compare --out results/compare
#
#SBATCH --job-name=nav-compare
#SBATCH --cpus-per-task=2
#SBATCH --time=04:00:00
set -euo pipefail
PROFILE=${PROFILE:-paper}
N=${SLURM_ARRAY_TASK_COUNT:-4}
case "${1:-shard}" in
  train) nav --profile "$PROFILE" compare --train-only --threads "$SLURM_CPUS_PER_TASK" ;;
  shard) nav --profile "$PROFILE" compare --threads "$SLURM_CPUS_PER_TASK" \
           --shard "${SLURM_ARRAY_TASK_ID}/${N}" --out "results/compare-shard-${SLURM_ARRAY_TASK_ID}" ;;
esac
