#!/usr/bin/env python3
"""Learning curves of `nav train` runs as one SVG: validation success rate (eval.csv) against
environment steps and against wall time (both read from metrics.csv at the validation's
episode), one line per run. Standard library only.

    python3 scripts/learning_curves.py --out curves.svg runs/default-seed42 runs/default-seed43 ...

`--column sr_off` plots the network on its own (runs validated with and without the shield, and
a soft actor-critic's runs, whose validation is the network alone).
"""

import argparse
import csv
import os
import sys

COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]


def load(run, column="sr"):
    with open(os.path.join(run, "metrics.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    at = {int(r["episode"]) + 1: (int(r["env_steps"]), float(r["wall_s"])) for r in rows}
    with open(os.path.join(run, "eval.csv"), newline="") as f:
        evals = list(csv.DictReader(f))
    pts = []
    for e in evals:
        ep = int(e["episode"])
        if ep in at:
            steps, wall = at[ep]
            pts.append((steps, wall / 60.0, 100.0 * float(e[column])))
    return pts


def panel(x0, title, xlabel, series, xi, xmax):
    w, h = 420, 300
    left, top = x0 + 50, 40
    pw, ph = w - 70, h - 90
    out = [f'<text x="{x0 + w / 2}" y="22" text-anchor="middle" font-size="14">{title}</text>']
    out.append(f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="#888"/>')
    for k in range(0, 101, 20):
        y = top + ph - ph * k / 100
        out.append(f'<line x1="{left}" y1="{y}" x2="{left + pw}" y2="{y}" stroke="#eee"/>')
        out.append(f'<text x="{left - 6}" y="{y + 4}" text-anchor="end" font-size="10">{k}</text>')
    for k in range(6):
        xv = xmax * k / 5
        x = left + pw * k / 5
        lab = f"{xv / 1000:.0f}k" if xi == 0 else f"{xv:.0f}"
        out.append(f'<text x="{x}" y="{top + ph + 14}" text-anchor="middle" font-size="10">{lab}</text>')
    out.append(f'<text x="{left + pw / 2}" y="{top + ph + 32}" text-anchor="middle" font-size="11">{xlabel}</text>')
    out.append(f'<text x="{x0 + 14}" y="{top + ph / 2}" font-size="11" transform="rotate(-90 {x0 + 14} {top + ph / 2})" text-anchor="middle">validation SR (%)</text>')
    for i, (name, pts) in enumerate(series):
        c = COLOURS[i % len(COLOURS)]
        path = " ".join(
            f"{left + pw * p[xi] / xmax:.1f},{top + ph - ph * p[2] / 100:.1f}" for p in pts
        )
        out.append(f'<polyline points="{path}" fill="none" stroke="{c}" stroke-width="1.6"/>')
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="nav train: validation success rate")
    ap.add_argument(
        "--column",
        default="sr",
        choices=["sr", "sr_off", "sr_crowd"],
        help="eval.csv column: sr (with the shield), sr_off (the network alone) or sr_crowd "
        "(among train.crowd_validation people, with the shield)",
    )
    ap.add_argument("runs", nargs="+")
    a = ap.parse_args()
    series = []
    for r in a.runs:
        try:
            series.append((os.path.basename(os.path.normpath(r)), load(r, a.column)))
        except (OSError, KeyError, ValueError) as e:
            sys.exit(f"{r}: {e}")
    smax = max((p[0] for _, pts in series for p in pts), default=1)
    wmax = max((p[1] for _, pts in series for p in pts), default=1)
    body = [f'<text x="430" y="290" text-anchor="middle" font-size="12">{a.title}</text>']
    body += panel(0, "against environment steps", "environment steps", series, 0, smax)
    body += panel(430, "against wall time", "wall time (min)", series, 1, wmax)
    for i, (name, _) in enumerate(series):
        c = COLOURS[i % len(COLOURS)]
        y = 310 + 16 * i
        body.append(f'<line x1="300" y1="{y}" x2="330" y2="{y}" stroke="{c}" stroke-width="2"/>')
        body.append(f'<text x="336" y="{y + 4}" font-size="11">{name}</text>')
    height = 320 + 16 * len(series)
    svg = (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="860" height="{height}" '
        f'font-family="sans-serif"><rect width="100%" height="100%" fill="white"/>'
        + "".join(body)
        + "</svg>\n"
    )
    with open(a.out, "w") as f:
        f.write(svg)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
