#!/usr/bin/env python3
"""The checkpoint each `train.best_by` rule picks from a run's own eval.csv.

`nav train` keeps one `best.safetensors`, by the rule its configuration names. The other rules
need no new evaluation when the run's validation passes already hold their columns (`sr`,
`sr_off` with `train.unshielded_validation`, `sr_crowd` with `train.crowd_validation`): this
script applies each rule to the rows as `nav train` does (a pass replaces the best when its
score is greater, or equal with a higher mean return) and prints the episode and the
checkpoint it points at. With `--check` it fails unless the rule of the run's own
configuration picks the row the run marked `best`. Standard library only.

    python3 scripts/picks.py runs/default-seed42 [RUN ...] [--check]
"""

import argparse
import csv
import os
import sys

RULES = {
    # (primary, secondary) of one eval.csv row; None when the row lacks the columns.
    "shielded": lambda r: (r["sr"], 0.0),
    "unshielded": lambda r: (r["sr_off"], r["sr"]) if "sr_off" in r else None,
    "unshielded_and_crowd": lambda r: (
        (min(r["sr_off"], r["sr_crowd"]), r["sr_off"] + r["sr_crowd"])
        if "sr_off" in r and "sr_crowd" in r
        else None
    ),
}


def rows_of(run):
    with open(os.path.join(run, "eval.csv"), newline="") as f:
        rows = []
        for raw in csv.DictReader(f):
            r = {k: float(v) for k, v in raw.items() if k != "best" and v != ""}
            r["best"] = raw["best"] == "true"
            rows.append(r)
    if not rows:
        raise SystemExit(f"{run}/eval.csv has no rows")
    return rows


def pick(rows, rule):
    best, best_key = None, None
    for r in rows:
        score = RULES[rule](r)
        if score is None:
            return None
        key = (score, r["mean_return"])
        # nav train: score > best, or score == best and a higher mean return.
        if best is None or score > best_key[0] or (score == best_key[0] and key[1] > best_key[1]):
            best, best_key = r, key
    return best


def own_rule(run):
    """train.best_by of the run's config.toml (absent: shielded)."""
    section = None
    with open(os.path.join(run, "config.toml")) as f:
        for line in f:
            line = line.split("#", 1)[0].strip()
            if line.startswith("[") and line.endswith("]"):
                section = line[1:-1].strip()
            elif section == "train" and line.startswith("best_by"):
                return line.split("=", 1)[1].strip().strip('"')
    return "shielded"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="run folders of `nav train`")
    ap.add_argument("--check", action="store_true", help="the run's own rule must pick its best row")
    a = ap.parse_args()
    print("run,rule,episode,sr,sr_off,sr_crowd,checkpoint")
    for run in a.runs:
        rows = rows_of(run)
        for rule in RULES:
            r = pick(rows, rule)
            if r is None:
                continue
            ep = int(r["episode"])
            ck = os.path.join(run, "checkpoints", f"ep{ep:05d}.safetensors")
            print(f"{run},{rule},{ep},{r['sr']:.2f},{r.get('sr_off', float('nan')):.2f},"
                  f"{r.get('sr_crowd', float('nan')):.2f},{ck}")
            if a.check and rule == own_rule(run):
                marked = [int(x["episode"]) for x in rows if x["best"]]
                if not marked or marked[-1] != ep:
                    raise SystemExit(f"{run}: rule {rule} picks episode {ep}, the run marked {marked}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
