#!/usr/bin/env bash
# A soft actor-critic's policy beside a DQN's on the episodes issue 38 names: the 100 warehouse
# test layouts, the office and factory test layouts (Table 3's families, with the shield), the
# crowd sweep's social-force mall test layouts at the densities where the
# DQN stays below 90 % (147, 196 and 245 people: 0.3, 0.4 and 0.5 per m²), each with the
# shield and without it, and the 300 BARN worlds with the shield. Same seeds for both; for each
# cell the paired comparison of scripts/paired.py (SR, CR, exact McNemar, MAVV and mean |Δω|
# on the episodes both solve). Usage, from the repository root after `cargo build --release`:
#   scripts/sac-eval.sh OUT SAC_POLICY DQN_POLICY
# N (default 100) and BARN_N (default 300) set the episodes per cell. A cell whose
# episodes.csv is already in OUT is not run again (an interrupted run resumes, and a second
# SAC policy can be compared with the DQN cells of a first: copy them into its OUT).
set -euo pipefail
out=${1:?usage: scripts/sac-eval.sh OUT SAC_POLICY DQN_POLICY}
sac=${2:?the soft actor-critic policy}
dqn=${3:?the DQN policy}
nav=${NAV:-./target/release/nav}
n=${N:-100}
barn_n=${BARN_N:-300}
threads=${THREADS:-2}
mkdir -p "$out"
cells=(
  "warehouse|warehouse|on|$n"
  "warehouse|warehouse|off|$n"
  "office|office|on|$n"
  "factory|factory|on|$n"
)
for people in 147 196 245; do
  for shield in on off; do
    cells+=("mall-$people|docs/results/crowd/scenarios/mall-social_force-$people.toml|$shield|$n")
  done
done
cells+=("barn|barn|on|$barn_n")
for cell in "${cells[@]}"; do
  IFS='|' read -r name family shield episodes <<< "$cell"
  sets=()
  [ "$shield" = off ] && sets=(--set sim.shield.horizon=0)
  for who in sac dqn; do
    policy=$sac
    [ "$who" = dqn ] && policy=$dqn
    dir="$out/$name-$shield-$who"
    [ -f "$dir/episodes.csv" ] && continue
    $nav -q "${sets[@]}" eval --policy "$policy" --scenarios "$family" --split test \
      -n "$episodes" --threads "$threads" --out "$dir" > "$dir.txt"
  done
  echo "## $name, shield $shield ($episodes episodes; A = SAC, B = DQN)"
  python3 scripts/paired.py "$out/$name-$shield-sac/episodes.csv" "$out/$name-$shield-dqn/episodes.csv"
  echo
done
