#!/bin/bash
# Assembles the tables of a sharded `dol reproduce` once every shard has finished: submit it with
# --dependency=afterok:<the array's job id> (slurm/submit.sh does). The same environment as
# slurm/reproduce.sbatch; it finds every cell finished in OUT/cells and writes the tables.
#SBATCH --job-name=dol-assemble
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00
#SBATCH --output=slurm-%x-%j.out
set -euo pipefail
dol=${DOL:-target/release/dol}
out=${OUT:-results/reproduce}
# shellcheck disable=SC2086
exec "$dol" reproduce ${DOL_ARGS:-} --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$out"
