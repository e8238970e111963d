#!/usr/bin/env bash
# Every method on the test seeds of the dynamic families under both pedestrian models (the
# built-in family, weakly reactive walkers, and its social-force variant file); one line per
# run. Usage: scripts/pedestrian-models.sh [policy] [out-folder]  (run from the repository root
# after `cargo build --release`).
set -euo pipefail
policy=${1:-policies/cnn-dqn.safetensors}
out=${2:-results/pedestrian-models}
nav=./target/release/nav
for f in warehouse factory mall; do
  for m in "--policy $policy" "--method astar" "--method dwa" "--method stand"; do
    for v in builtin social-force; do
      if [ "$v" = social-force ]; then sc=scenarios/variants/$f-social-force.toml; else sc=$f; fi
      name=$(echo "$m" | awk '{print $NF}' | xargs basename | sed 's/\.safetensors//')
      r=$($nav -q eval $m --scenarios "$sc" --split test -n 100 --threads 2 \
            --out "$out/$f-$v-$name" | sed -n 2,4p | tr -s ' ' | tr '\n' ' ')
      echo "$f | $v | $name | $r"
    done
  done
done
