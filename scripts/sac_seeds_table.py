#!/usr/bin/env python3
"""One Markdown table from several outputs of scripts/sac-eval.sh (one SAC seed each, the same
DQN policy in every one): per cell the DQN's SR / CR, each seed's SAC SR / CR with its exact
McNemar p against the DQN (only-SAC / only-DQN counts), the SAC seeds' mean SR, and the
range over seeds of the SAC/DQN ratios of MAVV and mean |dω| on the episodes both solve.
Standard library only.

    python3 scripts/sac_seeds_table.py s42.md:42 s43.md:43 s44.md:44

Each argument is FILE or FILE:LABEL (the column's name; the file's name without .md by
default). The DQN columns come from the first file; a file whose DQN figures differ is an error.
"""

import re
import sys


def parse(path):
    cells, order, cur = {}, [], None
    with open(path, encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            m = re.match(r"## (.+?) \((\d+) episodes", line)
            if m:
                cur = m.group(1)
                order.append(cur)
                cells[cur] = {"n": int(m.group(2))}
                continue
            if cur is None:
                continue
            c = cells[cur]
            m = re.match(r"([AB]) = .*: SR ([\d.]+) %, CR ([\d.]+) %", line)
            if m:
                c[m.group(1)] = (float(m.group(2)), float(m.group(3)))
            m = re.match(r"only A succeeds: (\d+), only B: (\d+); exact McNemar p = ([\d.]+)", line)
            if m:
                c["only"] = (int(m.group(1)), int(m.group(2)), float(m.group(3)))
            m = re.match(r"both succeed: (mavv|mean_abs_domega) A ([\d.]+), B ([\d.]+)", line)
            if m:
                c[m.group(1)] = float(m.group(2)) / float(m.group(3))
    return order, cells


def p_text(p):
    return "p < 1e-4" if p < 1e-4 else f"p {p:.4f}"


def main(argv):
    if not argv:
        sys.exit(__doc__)
    runs = []
    for a in argv:
        path, _, label = a.partition(":")
        label = label or re.sub(r"\.md$", "", path.rsplit("/", 1)[-1])
        runs.append((label, *parse(path)))
    order = runs[0][1]
    head = ["cell", "DQN SR / CR"]
    head += [f"SAC {label} SR / CR (only SAC / only DQN, McNemar)" for label, _, _ in runs]
    head += ["SAC mean SR", "MAVV SAC/DQN", "mean abs(Δω) SAC/DQN"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for cell in order:
        base = runs[0][2][cell]
        row = [f"{cell} ({base['n']})", "%.0f / %.0f" % base["B"]]
        srs, mavv, dw = [], [], []
        for label, _, cells in runs:
            c = cells.get(cell)
            if c is None:
                row.append("–")
                continue
            if c["B"] != base["B"]:
                sys.exit(f"{cell}: the DQN's figures differ between files ({label})")
            a, b, p = c["only"]
            row.append("%.0f / %.0f (%d / %d, %s)" % (*c["A"], a, b, p_text(p)))
            srs.append(c["A"][0])
            mavv.append(c["mavv"])
            dw.append(c["mean_abs_domega"])
        row.append("%.1f" % (sum(srs) / len(srs)) if srs else "–")
        row.append("%.2f-%.2f" % (min(mavv), max(mavv)) if mavv else "–")
        row.append("%.2f-%.2f" % (min(dw), max(dw)) if dw else "–")
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
