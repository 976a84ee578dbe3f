#!/bin/bash
#SBATCH --job-name=kdsm-generate
#SBATCH --array=0-15
#SBATCH --cpus-per-task=8
#SBATCH --mem=4G
#SBATCH --requeue
# kdsm generate as a Slurm job array: task I of N writes shard I/N of the poses to SHARDS/I.
#   sbatch scripts/slurm_generate.sh SHARDS [kdsm generate options...]
# The array's ids must be 0..N-1 (sbatch --array=0-3 makes 4 shards). A requeued or
# resubmitted task continues its shard (--resume) and skips a finished one. Set KDSM to the
# binary if kdsm is not on the PATH. When every task is done: kdsm merge --out DIR SHARDS/*
set -euo pipefail
shards=${1:?usage: sbatch slurm_generate.sh SHARDS [kdsm generate options...]}
shift
i=${SLURM_ARRAY_TASK_ID:?not a Slurm array task (submit with sbatch --array=0-N)}
n=${SLURM_ARRAY_TASK_COUNT}
if [ "${SLURM_ARRAY_TASK_MIN}" != 0 ] || [ "${SLURM_ARRAY_TASK_MAX}" != $((n - 1)) ]; then
  echo "slurm_generate: array ids ${SLURM_ARRAY_TASK_MIN}-${SLURM_ARRAY_TASK_MAX} of $n tasks: need 0-$((n - 1))" >&2
  exit 2
fi
out=$shards/$i
if [ -f "$out/manifest.json" ]; then
  echo "slurm_generate: shard $i/$n is already finished in $out"
  exit 0
fi
mkdir -p "$shards"
exec "${KDSM:-kdsm}" generate --shard "$i/$n" --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$out" --resume "$@"
