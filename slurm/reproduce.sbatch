#!/bin/bash
# One shard of `dol reproduce` as a task of a Slurm job array: task I of N computes every N-th
# cell into the shared folder OUT (its finished cells under OUT/cells/). Submit the array and the
# assembly together with slurm/submit.sh, or by hand:
#   jid=$(sbatch --parsable slurm/reproduce.sbatch)
#   sbatch --dependency=afterok:$jid slurm/assemble.sbatch
# Environment: DOL (the binary; default target/release/dol), OUT (default results/reproduce),
# DOL_ARGS (extra arguments of `dol reproduce`, e.g. "--quick" or "--config configs/large.toml").
#SBATCH --job-name=dol-shard
#SBATCH --array=1-10
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail
dol=${DOL:-target/release/dol}
out=${OUT:-results/reproduce}
shards=${SLURM_ARRAY_TASK_COUNT:?submit this as a job array (sbatch --array=1-N)}
# shellcheck disable=SC2086 # DOL_ARGS is a list of arguments
exec "$dol" reproduce ${DOL_ARGS:-} --threads "${SLURM_CPUS_PER_TASK:-1}" \
  --shard "${SLURM_ARRAY_TASK_ID}/${shards}" --out "$out"
