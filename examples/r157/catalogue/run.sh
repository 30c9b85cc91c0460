#!/usr/bin/env sh
# The R157 catalogue: each sweep (every cell with the planner, the CCHDM, the FSM and LC2013, on a
# free road and at 1500 veh/h/lane), then its figure and table (lcsim plot writes
# OUT/TYPE_catalogue.png and OUT/TYPE_catalogue.md). Usage: sh examples/r157/catalogue/run.sh [OUT]
set -eu
here=$(dirname "$0")
out=${1:-results/r157}
mkdir -p "$out"
for type in cut_in cut_out lead_braking; do
    lcsim sweep "$here/$type.toml" --out "$out/$type.csv" --overwrite --no-progress
    lcsim plot "$out/$type.csv" --out "$out"
done
