"""Steps per second of NavVectorEnv (Rust threads, GIL released) against Gymnasium's
SyncVectorEnv over the single NavEnv, for N = 1, 8, 32, random actions, same process.

Usage: .venv-py/bin/python crates/python/bench_vector.py [seconds per measurement, default 3]
"""
import sys
import time

import gymnasium as gym
import numpy as np

import nav_gym


def rate(venv, seconds: float) -> float:
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    n, steps, t0 = venv.num_envs, 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        venv.step(rng.integers(15, size=n))
        steps += n
    return steps / (time.perf_counter() - t0)


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 3.0
    print("| N | NavVectorEnv (env steps/s) | SyncVectorEnv (env steps/s) | ratio |")
    print("|---|---|---|---|")
    for n in (1, 8, 32):
        ours = rate(nav_gym.NavVectorEnv(n, "warehouse"), seconds)
        sync = rate(gym.vector.SyncVectorEnv([lambda: nav_gym.NavEnv("warehouse") for _ in range(n)], autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP), seconds)
        print(f"| {n} | {ours:.0f} | {sync:.0f} | {ours / sync:.2f} |")


if __name__ == "__main__":
    main()
