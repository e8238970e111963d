#!/usr/bin/env bash
# Runs `nav compare` (smoke profile) through SLURM as docs/slurm/compare.sbatch describes (one
# training job, then a job array of four evaluation shards, then `nav merge`) and checks the
# merged result against a single-process run of the same units: every unit file identical once
# the wall-clock latencies are removed, and the table identical once its latency columns are.
# Skips (exit 0, with a notice) when SLURM is absent; scripts/slurm-local.sh starts a one-node
# cluster. Usage: scripts/slurm-check.sh   (from anywhere; builds the release binary first)
set -euo pipefail
if ! command -v sbatch >/dev/null; then
  echo "skipped: no SLURM here (sbatch not found; scripts/slurm-local.sh starts a local one)"
  exit 0
fi
if ! sinfo -h -o %T 2>/dev/null | grep -qE 'idle|mixed'; then
  echo "skipped: SLURM is installed but no controller answers with an idle node (scripts/slurm-local.sh)"
  exit 0
fi
root=$(cd "$(dirname "$0")/.." && pwd)
(cd "$root" && cargo build --release -q)
export PATH="$root/target/release:$PATH"
export PROFILE=${PROFILE:-smoke}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
t0=$(date +%s)
timeout 900 sbatch --wait --quiet --output=train.log "$root/docs/slurm/compare.sbatch" train
timeout 900 sbatch --wait --quiet --array=0-3 --output=shard-%a.log "$root/docs/slurm/compare.sbatch" shard
nav -q merge results/compare results/compare-shard-*
nav -q --profile "$PROFILE" compare --out results/compare > /dev/null
t1=$(date +%s)
nav -q --profile "$PROFILE" compare --out results/single > /dev/null
t2=$(date +%s)
python3 - results/compare results/single <<'PY'
import json, pathlib, sys
a, b = (pathlib.Path(p) for p in sys.argv[1:3])
def units(d):
    out = {}
    for p in sorted((d / "units").glob("*.json")):
        v = json.loads(p.read_text())
        v.pop("decision_us", None)
        for e in v["episodes"]:
            e.pop("pl_mean_ms", None)
            e.pop("pl_first_ms", None)
        out[p.name] = v
    return out
ua, ub = units(a), units(b)
assert ua.keys() == ub.keys(), f"unit sets differ: {sorted(ua.keys() ^ ub.keys())}"
bad = [k for k in ua if ua[k] != ub[k]]
assert not bad, f"units differ: {bad}"
def table(d):
    rows = []
    for line in (d / "table.md").read_text().splitlines():
        cells = line.split("|")
        # Table 1's rows: method, SR, APL, CR, PL, PL p99, PL first, ...: mask the latencies.
        if len(cells) > 8 and not line.startswith("|---"):
            cells[5:8] = ["PL"] * 3
        rows.append("|".join(cells))
    return rows
ta, tb = table(a), table(b)
diff = [(x, y) for x, y in zip(ta, tb) if x != y]
assert len(ta) == len(tb) and not diff, f"tables differ: {diff[:3]}"
print(f"slurm check: {len(ua)} units identical, table identical but for the latency columns")
PY
echo "slurm check: SLURM path (train job + 4-shard array + merge) $((t1 - t0)) s, single process $((t2 - t1)) s (profile $PROFILE)"
