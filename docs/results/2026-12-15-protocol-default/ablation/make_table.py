#!/usr/bin/env python3
"""How ablation/table.md was assembled (2026-12-15, binary c9e4ebf): run from the repository root
after the trainings and `nav eval` runs named in docs/results/ablation.md."""
import csv, json, subprocess, sys, os
rows = [
 ("Model A (MLP, composite reward)", "mlp", "runs/mlp-dqn-ae80a47f22"),
 ("Model B (CNN, no R_smooth)", "nosmooth", "runs/cnn-dqn-nosmooth-fa4d121e24"),
 ("Full framework (the default)", "full", None),
 ("3x3-only CNN", "3x3", "runs/cnn3x3-dqn-bb12e2d37d"),
 ("5x5-only CNN", "5x5", "runs/cnn5x5-dqn-daeb79b0af"),
 ("No static-map guidance", "noguidance", "runs/cnn-dqn-noguidance-c1c277a66f"),
]
def pct(x): return f"{100*x:.1f}"
print("| variant | best validation SR (%, episode) | env steps | training wall (s) | test SR (%) | CR (%) | timeout (%) | APL (m) | MAVV ((rad/s)²) | mean abs(Δω) (rad/s) | PL (ms) | vs full: only full / only variant, McNemar p |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for label, key, run in rows:
    sp = f"results/abl-eval/{key}/summary.json"
    if not os.path.exists(sp):
        print(f"| {label} | not finished |"); continue
    s = json.load(open(sp))
    if run:
        ev = list(csv.DictReader(open(f"{run}/eval.csv")))
        b = max(ev, key=lambda r: (float(r['sr']), float(r['mean_return'])))
        best = [r for r in ev if r['best']=='true'][-1]
        m = list(csv.DictReader(open(f"{run}/metrics.csv")))[-1]
        val = f"{100*float(best['sr']):.0f} (ep. {best['episode']})"
        steps = f"{int(m['env_steps']):,}"; wall = f"{float(m['wall_s']):,.0f}"
    else:
        val, steps, wall = "97 (ep. 1050)¹", "231,305¹", "838¹"
    if key == "full":
        vs = "–"
    else:
        out = subprocess.run(["python3","scripts/paired.py","results/abl-eval/full/episodes.csv",sp.replace("summary.json","episodes.csv")],capture_output=True,text=True).stdout
        line = [l for l in out.splitlines() if l.startswith("only A")][0]
        a = line.split("only A succeeds: ")[1].split(",")[0]; bb = line.split("only B: ")[1].split(";")[0]; p = line.split("p = ")[1]
        vs = f"{a} / {bb}, p = {float(p):.2f}"
    print(f"| {label} | {val} | {steps} | {wall} | {pct(s['sr']['mean'])} ± {pct(s['sr']['ci95'])} | {pct(s['cr']['mean'])} | {pct(s['timeout']['mean'])} | {s['apl']['mean']:.2f} | {s['mavv']['mean']:.3f} | {s['mean_abs_domega']['mean']:.3f} | {s['pl_ms']['mean']:.3f} | {vs} |")
