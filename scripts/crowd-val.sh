#!/usr/bin/env bash
# The learned planner among crowds on mall layouts that no table reports: the crowd sweep's
# social-force scenarios (docs/results/crowd/scenarios) at 0, 147 and 245 people (0, 0.3 and
# 0.5 per m² of walkable floor) on the mall seeds 100-199, after the test seeds 0-99, with the
# shield and without it. For choices between trainings; the test seeds stay for the tables.
# One Markdown row per policy: successes / timeouts / collisions of 100 episodes per cell, and
# the share of control steps with v = 0 at 245 people with the shield. Usage, from the
# repository root after `cargo build --release`:
#   scripts/crowd-val.sh OUT NAME=POLICY [NAME=POLICY ...]
set -euo pipefail
out=${1:?usage: scripts/crowd-val.sh OUT NAME=POLICY ...}
shift
nav=${NAV:-./target/release/nav}
mkdir -p "$out"
for n in 0 147 245; do
  sed 's/^train = 0$/train = 100/; s/^val = 0$/val = 100/; s/^test = 100$/test = 0/' \
    "docs/results/crowd/scenarios/mall-social_force-$n.toml" > "$out/mall-val-$n.toml"
  grep -q '^train = 100$' "$out/mall-val-$n.toml" || { echo "split not rewritten in $n" >&2; exit 1; }
done
echo "| policy | 0, shield | 0, no shield | 147, shield | 147, no shield | 245, shield | 245, no shield | v = 0 at 245, shield |"
echo "|---|---|---|---|---|---|---|---|"
for spec in "$@"; do
  name=${spec%%=*}
  policy=${spec#*=}
  row="| $name"
  for n in 0 147 245; do
    for shield in on off; do
      dir="$out/$name-$n-$shield"
      sets=()
      [ "$shield" = off ] && sets=(--set sim.shield.horizon=0)
      cmds=()
      [ "$n" = 245 ] && [ "$shield" = on ] && cmds=(--commands)
      $nav -q "${sets[@]}" eval --policy "$policy" --scenarios "$out/mall-val-$n.toml" \
        --split val -n 100 --threads 2 "${cmds[@]}" --out "$dir" > "$dir.txt"
      cell=$(awk -F, 'NR>1{o[$2]++} END{printf "%d / %d / %d", o["success"], o["timeout"], o["collision"]}' "$dir/episodes.csv")
      row="$row | $cell"
    done
  done
  stand=$(awk -F, 'NR>1{t++; if($4==0)z++} END{printf "%.1f %%", 100*z/t}' "$out/$name-245-on/commands.csv")
  echo "$row | $stand |"
done
