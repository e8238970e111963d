#!/usr/bin/env python3
"""Paired comparison of two `nav eval` runs on the same seeds (their `episodes.csv`): success
rates, the APL ratio on the episodes both methods solve, and an exact two-sided McNemar test of
the success indicators (binomial test on the discordant pairs). Standard library only.

    python3 scripts/paired.py results/eval/dqn-warehouse-test/episodes.csv \
        results/eval/astar-warehouse-test/episodes.csv
"""

import csv
import math
import sys


def load(path):
    with open(path, newline="") as f:
        return {int(r["seed"]): r for r in csv.DictReader(f)}


def mcnemar_exact(b, c):
    """Two-sided exact p-value of b vs c discordant pairs under p = 1/2."""
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    a, b = load(sys.argv[1]), load(sys.argv[2])
    seeds = sorted(set(a) & set(b))
    if not seeds:
        sys.exit("no common seeds")
    sa = {s: a[s]["outcome"] == "success" for s in seeds}
    sb = {s: b[s]["outcome"] == "success" for s in seeds}
    ca = sum(a[s]["outcome"] == "collision" for s in seeds)
    cb = sum(b[s]["outcome"] == "collision" for s in seeds)
    n = len(seeds)
    both = [s for s in seeds if sa[s] and sb[s]]
    only_a = sum(sa[s] and not sb[s] for s in seeds)
    only_b = sum(sb[s] and not sa[s] for s in seeds)
    print(f"seeds in common: {n}")
    print(f"A = {sys.argv[1]}: SR {100 * sum(sa.values()) / n:.1f} %, CR {100 * ca / n:.1f} %")
    print(f"B = {sys.argv[2]}: SR {100 * sum(sb.values()) / n:.1f} %, CR {100 * cb / n:.1f} %")
    if both:
        pa = sum(float(a[s]["path_length"]) for s in both) / len(both)
        pb = sum(float(b[s]["path_length"]) for s in both) / len(both)
        print(f"both succeed on {len(both)}: APL A {pa:.2f} m, B {pb:.2f} m, A/B = {pa / pb:.3f}")
    print(
        f"only A succeeds: {only_a}, only B: {only_b}; exact McNemar p = {mcnemar_exact(only_a, only_b):.4f}"
    )
    # Smoothness (paper §4.2): MAVV, (rad/s)², and mean |Δω|, rad/s, per episode, averaged over
    # the episodes both solve (a failed episode's motion is not a comparable path).
    if both and "mavv" in a[both[0]] and "mavv" in b[both[0]]:
        for col, unit in (("mavv", "(rad/s)²"), ("mean_abs_domega", "rad/s")):
            ma = sum(float(a[s][col]) for s in both) / len(both)
            mb = sum(float(b[s][col]) for s in both) / len(both)
            print(f"both succeed: {col} A {ma:.4f}, B {mb:.4f} {unit}")


if __name__ == "__main__":
    main()
