#!/bin/sh
# Regenerates the figures and CSVs of the default scenario in results/ (run from the repository root).
#   results/default-run/  lcsim run: summary.csv and trace.csv of the default scenario (seed 42),
#                     scenario.toml, neighbours.csv, manoeuvres.csv and lcsim animate's animation.gif
#   results/figures/  lcsim figures: the paper's figures 3-9 from the planner, and the SUMO run
#   results/sweep/    lcsim sweep examples/sweep.toml (27 runs, about 20 s) and lcsim plot of it
#   results/compare/  lcsim compare: this planner (6 order combinations) against SUMO's LC2013 and
#                     SL2015, seeds 1-5 (40 runs, about 2 min on 2 cores); compare.csv and compare.png
set -eu
cd "$(dirname "$0")/.."
lcsim run --out results/default-run
lcsim animate results/default-run --out results/default-run/animation.gif --speed 2 --fps 8 \
    --width 640 --quiet
lcsim figures --out results/figures
lcsim compare --out results/compare --seeds 1 2 3 4 5
lcsim sweep examples/sweep.toml --out results/sweep/sweep.csv --overwrite --no-progress
lcsim plot results/sweep/sweep.csv --out results/sweep
