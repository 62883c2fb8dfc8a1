#!/usr/bin/env bash
# Regenerates the figures of the README (docs/*.png) from scratch, on 2 cores in about fifteen
# minutes: the large world's map, the main result and the loss curves of `dol reproduce`, and a
# sweep over training-set sizes in the clustered scenario.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
dol=target/release/dol
tmp=$(mktemp -d)
$dol simulate --config configs/large_world.toml --rollouts 50 --out "$tmp/large"
cp "$tmp/large/map.png" docs/map_large.png
$dol simulate --rollouts 100 --out "$tmp/paper"
cp "$tmp/paper/map.png" docs/map_paper.png
$dol reproduce --out "$tmp/reproduce"
cp "$tmp/reproduce/paper/results.png" docs/results_paper.png
cp "$tmp/reproduce/clustered/results.png" docs/results_clustered.png
cp "$tmp/reproduce/paper/curves.png" docs/curves_paper.png
$dol sweep --scenario clustered --out "$tmp/sweep"
cp "$tmp/sweep/sweep.png" docs/sweep_clustered.png
# The large world's results are longer runs, not made here (about 9 minutes with the
# structured rows, and 45 minutes for the per-vertex world):
#   dol reproduce --config configs/large.toml → its results.png as docs/results_large.png
#   dol reproduce --config configs/large_pervertex.toml → its results.png as docs/results_large_pervertex.png
echo "figures written to docs/ (runs kept in $tmp)"
