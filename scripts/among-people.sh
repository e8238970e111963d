#!/usr/bin/env bash
# The learned planner on its own and with the shield, beside the classic planners, on the
# test seeds of the warehouse, the mall (social force, the default, and the unaware stress
# variant), the office and the factory: one Markdown row per (family, method), SR / CR /
# at-fault CR / timeouts in %. Usage, from the repository root after `cargo build --release`:
#   scripts/among-people.sh POLICY [OUT] [METHODS]
# METHODS defaults to "dqn dqn-off astar dwa mppi stand"; each `nav eval` writes OUT/<family>-<method>/.
set -euo pipefail
policy=${1:?usage: scripts/among-people.sh POLICY [OUT] [METHODS]}
out=${2:-results/among-people}
methods=${3:-dqn dqn-off astar dwa mppi stand}
nav=./target/release/nav
mkdir -p "$out"
echo "| family | method | SR | CR | CR at fault | timeout |"
echo "|---|---|---|---|---|---|"
for f in warehouse scenarios/variants/warehouse-unaware.toml mall scenarios/variants/mall-unaware.toml office factory; do
  name=$(basename "$f" .toml)
  for m in $methods; do
    case $m in
      dqn) args=(--policy "$policy") ;;
      dqn-off) args=(--policy "$policy" --set sim.shield.horizon=0) ;;
      *) args=(--method "$m") ;;
    esac
    dir="$out/$name-$m"
    $nav -q eval "${args[@]}" --scenarios "$f" --split test -n 100 --threads 2 --out "$dir" > "$dir.txt"
    row=$(awk '/^  SR /{sr=$2} /^  CR /{cr=$2; af=$8} /^  timeout /{to=$2} END {printf "%s | %s | %s | %s", sr, cr, af, to}' "$dir.txt")
    echo "| $name | $m | $row |"
  done
done
