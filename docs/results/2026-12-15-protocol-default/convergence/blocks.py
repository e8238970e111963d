"""The CNN-DQN's training returns in 50-episode blocks, mean over the convergence seeds, and
the first 50-episode window at 95 % of the steady level (the last 200 episodes): the check of
the paper's "dip around episode 300" and "plateau at approximately 800 episodes". The proposed
method trains on the composite reward, the reference reward of the convergence table, so its
logged `return` is the reference return.

    python3 docs/results/2026-12-15-protocol-default/convergence/blocks.py runs/cnn-dqn-seed42-6b45fbe804 runs/cnn-dqn-seed43-f0eb4bb95a
"""

import csv
import sys

runs = [[float(r["return"]) for r in csv.DictReader(open(d + "/metrics.csv"))] for d in sys.argv[1:]]
n = min(len(r) for r in runs)
mean = [sum(r[i] for r in runs) / len(runs) for i in range(n)]
print("| episodes | " + " | ".join(d.split("/")[-1] for d in sys.argv[1:]) + " | mean |")
print("|---|" + "---|" * (len(runs) + 1))
for i in range(0, n, 50):
    cells = [sum(r[i : i + 50]) / 50 for r in runs] + [sum(mean[i : i + 50]) / 50]
    print(f"| {i + 1}-{i + 50} | " + " | ".join(f"{c:.0f}" for c in cells) + " |")
steady = sum(mean[n - 200 :]) / 200
first = next(i for i in range(n - 49) if sum(mean[i : i + 50]) / 50 >= 0.95 * steady)
print(f"\nsteady level (mean of the last 200 episodes): {steady:.1f}; the first 50-episode window at >= 95 % of it starts at episode {first + 1}")
