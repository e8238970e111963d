#!/usr/bin/env bash
# The paper's protocol, one experiment after another, each timed: compare (Table 1), generalize
# (Table 3, with the ROS maps of ../shared/data/rosmaps), interpret (Figure 3), ablation (Table
# 2), convergence (Figure 2), the BARN benchmark and the crowd sweep, then `nav report`. Trained policies are reused from `runs/` when
# their configuration matches (`nav <experiment> --runs`), so a second call only evaluates.
# Usage: scripts/protocol.sh OUT [PROFILE|default] [EXPERIMENT ...]
#   e.g. scripts/protocol.sh results/protocol-default default compare generalize
# Writes OUT/<experiment>/, OUT/timings.csv (experiment, wall seconds, start time) and
# OUT/report.md / report.html. NAV picks the binary (default target/release/nav; copy it aside
# when you rebuild during a long run).
set -euo pipefail
out=${1:?usage: scripts/protocol.sh OUT [PROFILE|default] [EXPERIMENT ...]}
profile=${2:-default}
shift $(( $# >= 2 ? 2 : 1 ))
exps=("$@")
[ ${#exps[@]} -gt 0 ] || exps=(compare generalize interpret ablation convergence barn crowd)
nav=${NAV:-target/release/nav}
maps=${MAPS:-../shared/data/rosmaps}
args=(-q)
[ "$profile" = default ] || args+=(--profile "$profile")
mkdir -p "$out"
[ -f "$out/timings.csv" ] || echo "experiment,wall_s,started" > "$out/timings.csv"
for e in "${exps[@]}"; do
  extra=()
  if [ "$e" = generalize ] && [ -d "$maps" ]; then extra=(--maps "$maps"); fi
  t0=$(date +%s)
  echo "== $e (profile $profile) from $(date -u +%H:%M:%S)"
  "$nav" "${args[@]}" "$e" --runs runs --threads 2 --out "$out/$e" "${extra[@]}"
  t1=$(date +%s)
  echo "$e,$((t1 - t0)),$(date -u -d @"$t0" +%FT%TZ)" >> "$out/timings.csv"
  echo "== $e took $((t1 - t0)) s"
done
"$nav" -q report "$out"
