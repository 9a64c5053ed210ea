#!/bin/bash
# Slurm job array over a jobs file written by `cmx sweep ... --emit-jobs jobs.txt`: task i runs
# line i (each line is a self-contained synth + run + eval of one grid cell).
#   sbatch --array=1-$(wc -l < jobs.txt) scripts/sweep.sbatch jobs.txt
#   (throttle with --array=1-N%8; then: cmx report <sweep out folder> --out reports/sweep)
#SBATCH --job-name=cmx-sweep
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=01:00:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
jobs_file="${1:?usage: sbatch --array=1-N scripts/sweep.sbatch jobs.txt}"
line="$(sed -n "${SLURM_ARRAY_TASK_ID}p" "$jobs_file")"
if [ -z "$line" ]; then
  echo "no line ${SLURM_ARRAY_TASK_ID} in $jobs_file" >&2
  exit 1
fi
echo "task ${SLURM_ARRAY_TASK_ID}: $line"
exec bash -c "$line"
