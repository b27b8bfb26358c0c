#!/usr/bin/env bash
# A population study as a Slurm job array: one shard per array task, then one merge.
#   sbatch --array=0-15 deploy/study-slurm.sh config/studies/bd7-stock.toml out/bd7
#   daf study merge --config config/studies/bd7-stock.toml out/bd7     # after all tasks
# Every shard is deterministic (crossing i always draws from seed(i)) and resumable: a
# preempted task simply reruns and continues where it stopped.
#SBATCH --job-name=daf-study
#SBATCH --cpus-per-task=4
#SBATCH --time=04:00:00
set -euo pipefail
CONFIG=${1:?study config}
OUT=${2:?output dir}
N=${SLURM_ARRAY_TASK_COUNT:?run as an array job}
exec daf study --config "$CONFIG" --out "$OUT" --shard "${SLURM_ARRAY_TASK_ID}/${N}"
