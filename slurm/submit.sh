#!/bin/bash
# Submits `dol reproduce` to Slurm as a job array of SHARDS shards and an assembly job that runs
# when all of them have succeeded; prints the assembly's job id.
#   SHARDS=10 OUT=results/reproduce slurm/submit.sh [extra sbatch options for the shards]
# DOL, OUT and DOL_ARGS pass through to the jobs (see slurm/reproduce.sbatch).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
shards=${SHARDS:-10}
array=$(sbatch --parsable --export=ALL --array="1-${shards}" "$@" "$here/reproduce.sbatch")
array=${array%%;*}
sbatch --parsable --export=ALL --dependency="afterok:${array}" "$here/assemble.sbatch"
