#!/usr/bin/env python3
"""Re-runs a training run's checkpoint selection under another evaluation-time setting.

`nav train` validates every `train.eval_every` episodes on the validation units (the
validation layouts, then the same layouts with task variants 1, 2, ...) and keeps the best by
success rate (ties: higher mean return). Settings that only act at evaluation (`sim.shield.*`)
do not change training, so the checkpoints the run saved at those episodes can be re-validated
with `nav eval --split val --tasks K` and the same rule applied: the result is the
`best.safetensors` a fresh run with the new setting would have chosen (the script checks one
row against the run's own eval.csv when no override is given). Standard library only.

    python3 scripts/reselect.py runs/default-seed42 --set sim.shield.stuck_time=3 \
        [--nav target/release/nav] [--copy-best runs/default-seed42/best-reselected.safetensors]

Prints the validation table (episode, SR, CR, timeout, mean return) and the chosen episode.
"""

import argparse
import csv
import os
import shutil
import subprocess
import sys
import tempfile


def toml_int(config_path, section, key):
    """A top-level integer of one [section] of the run's resolved config.toml."""
    current = None
    with open(config_path) as f:
        for line in f:
            line = line.split("#", 1)[0].strip()
            if line.startswith("[") and line.endswith("]"):
                current = line[1:-1].strip()
            elif current == section and "=" in line:
                k, v = (x.strip() for x in line.split("=", 1))
                if k == key:
                    return int(v.replace("_", ""))
    raise SystemExit(f"{config_path}: no [{section}] {key}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="run folder of `nav train`")
    ap.add_argument("--set", action="append", default=[], help="override for nav eval")
    ap.add_argument("--nav", default="target/release/nav")
    ap.add_argument("--copy-best", help="copy the chosen checkpoint here")
    a = ap.parse_args()

    cfg = os.path.join(a.run, "config.toml")
    every = toml_int(cfg, "train", "eval_every")
    n = toml_int(cfg, "train", "eval_episodes")
    with open(os.path.join(a.run, "eval.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{a.run}/eval.csv has no rows")
    layouts = 50  # the warehouse validation split; nav eval -n caps at the split's size
    tasks = -(-n // layouts)
    if n % layouts:
        raise SystemExit(f"eval_episodes = {n} is not a multiple of {layouts}")
    sets = [x for s in a.set for x in ("--set", s)]
    best = None
    print("episode,sr,cr,timeout,mean_return,run_sr")
    with tempfile.TemporaryDirectory() as tmp:
        for r in rows:
            ep = int(r["episode"])
            ck = os.path.join(a.run, "checkpoints", f"ep{ep:05d}.safetensors")
            if not os.path.exists(ck):
                raise SystemExit(f"{ck} missing (checkpoints pruned?)")
            out = os.path.join(tmp, str(ep))
            cmd = [a.nav, "-q", "--config", cfg, *sets, "eval", "--policy", ck, "--split",
                   "val", "-n", str(layouts), "--tasks", str(tasks), "--threads", "1",
                   "--out", out]
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            with open(os.path.join(out, "episodes.csv"), newline="") as f:
                eps = list(csv.DictReader(f))
            k = len(eps)
            sr = sum(e["outcome"] == "success" for e in eps) / k
            cr = sum(e["outcome"] == "collision" for e in eps) / k
            to = sum(e["outcome"] == "timeout" for e in eps) / k
            ret = sum(float(e["return"]) for e in eps) / k
            print(f"{ep},{sr:.4f},{cr:.4f},{to:.4f},{ret:.6f},{r['sr']}", flush=True)
            if not a.set and abs(sr - float(r["sr"])) > 1e-9:
                raise SystemExit(f"episode {ep}: SR {sr} differs from the run's {r['sr']}")
            if best is None or sr > best[1] or (sr == best[1] and ret > best[2]):
                best = (ep, sr, ret, ck)
    print(f"best: episode {best[0]}, SR {best[1]:.4f}, mean return {best[2]:.6f}")
    if a.copy_best:
        shutil.copyfile(best[3], a.copy_best)
        print(f"copied {best[3]} -> {a.copy_best}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
