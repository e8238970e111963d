#!/usr/bin/env bash
# Opens `nav report`'s page and three `nav render --html` episode viewers in a real headless
# Chromium (Debian's package, driven by Playwright from PyPI in a venv of its own, gitignored)
# and fails on a console error, a figure of zero size, or a slider that does not move the robot
# (scripts/browser_check.py). Without Chromium it installs Debian's package when it may
# (NAV_INSTALL_CHROMIUM=1 and root, as .ci/run sets), else prints a skip notice and exits 0.
# Usage: scripts/browser-check.sh [screenshot folder]   (from anywhere; builds the release binary)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
chromium=${CHROMIUM:-/usr/bin/chromium}
if [ ! -x "$chromium" ] && [ "${NAV_INSTALL_CHROMIUM:-0}" = 1 ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "installing Debian's chromium"
  apt-get install -y -q chromium >/dev/null 2>&1 || { apt-get update -q >/dev/null && apt-get install -y -q chromium >/dev/null; } || true
fi
if [ ! -x "$chromium" ]; then
  echo "skipped: no Chromium at $chromium (apt-get install chromium, or set CHROMIUM)"
  exit 0
fi
venv="$root/.venv-browser"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install -q --disable-pip-version-check playwright
(cd "$root" && cargo build --release -q)
nav="$root/target/release/nav"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
shots=${1:-$work/shots}
cd "$work"
# A report with tables and figures (Figure 2's SVGs) from the smoke profile, seconds.
"$nav" -q --profile smoke compare --out results/compare >/dev/null
"$nav" -q --profile smoke convergence --out results/convergence >/dev/null
"$nav" -q report results >/dev/null
# Episode viewers: the committed policy (Q-values) in the warehouse, A* among the mall's crowd.
"$nav" -q render --policy "$root/policies/cnn-dqn.safetensors" --seed 401 --html --out dqn-warehouse.html
"$nav" -q render --method astar --scenario mall --seed 3 --html --out astar-mall.html
# A soft actor-critic's viewer (its action distribution instead of Q bars): a smoke training.
"$nav" -q --profile smoke --set train.agent=sac --set train.shield_margin_weight=0 train --out sac-smoke >/dev/null
"$nav" -q render --policy sac-smoke/best.safetensors --seed 401 --html --out sac-warehouse.html
"$venv/bin/python" "$root/scripts/browser_check.py" --chromium "$chromium" --shots "$shots" \
  results/report.html dqn-warehouse.html astar-mall.html sac-warehouse.html
