"""The anchor from the field: Stable-Baselines3's DQN with our default Q-network, trained on the
Gymnasium package of our simulator (`nav_gym`) for as many environment steps as `nav train`
takes, then evaluated by `nav eval` exactly as our policy is (same 100 test layouts, same
safety filter, same metrics).

Not a test (it needs PyTorch). Run it in the venv of scripts/sb3-venv.sh:

    scripts/sb3-venv.sh
    cargo build --release
    .venv-sb3/bin/python scripts/sb3_anchor.py --reference-run runs/default-seed42 --out runs/sb3-seed42

What is the same as `nav train` with the embedded defaults: the environment (its observation,
the composite reward, terminated vs truncated), the network (the multi-scale CNN of
`configs/default.toml`: its layers are built here in PyTorch and the trained weights are
written back in our checkpoint format), the number of environment steps, Adam at 2.5e-4,
batch 32, gamma 0.99, a 100,000-transition buffer, 2,000 steps before learning, a gradient
step every 4 environment steps, a hard target copy every 1,000 gradient steps, epsilon from 1
to 0.05 over 100,000 steps, Huber loss, gradient norm clipped at 10. What SB3's DQN does its
own way: plain max targets (no Double DQN), 1-step targets (SB3 2.9's `n_steps` refuses Dict
observations),
PyTorch's default initialisation, uniform layout sampling, and uint8 local maps in the buffer
(x 255, rounded; SB3 divides by 255 again; a float32 buffer of 100,000 Dict observations
would take 13 GB). The checkpoint is chosen as ours is: every `--checkpoint-every` steps a
checkpoint is written, each is validated with `nav eval --split val -n 100`, the best one
(highest SR, then lowest CR, then the earliest) is tested on `--split test -n 100`.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from safetensors.numpy import save_file
from safetensors import safe_open
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

import nav_gym

ROOT = Path(__file__).resolve().parent.parent


class Uint8Map(gym.ObservationWrapper):
    """The local map as uint8 (0..255) so that the replay buffer fits in memory."""

    def __init__(self, env):
        super().__init__(env)
        m = env.observation_space["map"]
        self.observation_space = gym.spaces.Dict(
            {"map": gym.spaces.Box(0, 255, shape=m.shape, dtype=np.uint8), "state": env.observation_space["state"]}
        )

    def observation(self, obs):
        return {"map": np.rint(obs["map"] * 255.0).astype(np.uint8), "state": obs["state"]}


class MultiScale(BaseFeaturesExtractor):
    """Our default network up to the flatten: 3x3 and 5x5 stride-2 branches concatenated, ReLU,
    two 32-channel stride-2 3x3 convolutions with ReLU, flattened, the 5 state values appended."""

    def __init__(self, observation_space: gym.spaces.Dict):
        c, h, w = observation_space["map"].shape
        aux = observation_space["state"].shape[0]
        super().__init__(observation_space, features_dim=32 * (h // 8) * (w // 8) + aux)
        self.b3 = torch.nn.Conv2d(c, 8, 3, stride=2, padding=1)
        self.b5 = torch.nn.Conv2d(c, 8, 5, stride=2, padding=2)
        self.c2 = torch.nn.Conv2d(16, 32, 3, stride=2, padding=1)
        self.c4 = torch.nn.Conv2d(32, 32, 3, stride=2, padding=1)

    def forward(self, obs):
        x = obs["map"]
        x = torch.relu(torch.cat([self.b3(x), self.b5(x)], dim=1))
        x = torch.relu(self.c2(x))
        x = torch.relu(self.c4(x))
        return torch.cat([x.flatten(1), obs["state"]], dim=1)


def export(model: DQN, template: Path, out: Path) -> None:
    """Writes the online Q-network in our checkpoint format, with the template's metadata (the
    model description and the configuration `nav eval` checks the observation against)."""
    q = model.policy.q_net
    fe, head = q.features_extractor, q.q_net
    linears = [m for m in head if isinstance(m, torch.nn.Linear)]
    t = {
        "layers.0.branches.0": fe.b3,
        "layers.0.branches.1": fe.b5,
        "layers.2": fe.c2,
        "layers.4": fe.c4,
        "layers.7": linears[0],
        "layers.9": linears[1],
    }
    tensors = {}
    for name, m in t.items():
        tensors[f"{name}.weight"] = m.weight.detach().cpu().numpy().astype(np.float32).copy()
        tensors[f"{name}.bias"] = m.bias.detach().cpu().numpy().astype(np.float32).copy()
    with safe_open(str(template), framework="numpy") as f:
        meta = dict(f.metadata())
        for k in f.keys():
            if f.get_tensor(k).shape != tensors[k].shape:
                raise SystemExit(f"{k}: template shape {f.get_tensor(k).shape}, SB3 {tensors[k].shape}")
    meta["trainer"] = "stable-baselines3 DQN (scripts/sb3_anchor.py)"
    save_file(tensors, str(out), metadata=meta)


class Checkpoints(BaseCallback):
    """Every `every` environment steps: a checkpoint in our format (written by `export_fn`, this
    script's `export` unless given), and a line of progress."""

    def __init__(self, every: int, out: Path, template: Path, t0: float, export_fn=None):
        super().__init__()
        self.every, self.out, self.template, self.t0 = every, out, template, t0
        self.export_fn = export_fn or export
        self.episodes, self.successes = 0, []
        self.log = open(out / "progress.csv", "w", newline="")
        self.w = csv.writer(self.log)
        self.w.writerow(["env_steps", "episodes", "train_sr_last100", "wall_s", "checkpoint"])

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done:
                self.episodes += 1
                self.successes.append(info.get("event") == "success")
        n = self.num_timesteps
        if n % self.every == 0:
            path = self.out / f"sb3-{n:07d}.safetensors"
            self.export_fn(self.model, self.template, path)
            sr = float(np.mean(self.successes[-100:])) if self.successes else 0.0
            wall = time.time() - self.t0
            self.w.writerow([n, self.episodes, f"{sr:.3f}", f"{wall:.1f}", path.name])
            self.log.flush()
            print(f"{n} env steps, {self.episodes} episodes, train SR (last 100) {sr:.2f}, {wall:.0f} s", flush=True)
        return True


def nav_eval(nav: Path, policy: Path, split: str, out: Path, sets: list[str]) -> dict:
    """`nav eval` of a checkpoint; returns SR, CR (percent) over its episodes. Validation is
    `nav train`'s: the 50 validation layouts, then the same layouts with task variant 1 (100
    episodes); test is the 100 test layouts."""
    tasks = "2" if split == "val" else "1"
    n = "50" if split == "val" else "100"
    cmd = [str(nav), "-q", "eval", "--policy", str(policy), "--split", split, "-n", n, "--tasks", tasks,
           "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    n = len(rows)
    sr = 100.0 * sum(r["outcome"] == "success" for r in rows) / n
    cr = 100.0 * sum(r["outcome"] == "collision" for r in rows) / n
    return {"sr": sr, "cr": cr, "n": n}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reference-run", type=Path, default=ROOT / "runs/default-seed42",
                    help="a `nav train` run folder: its metrics.csv gives the environment steps and wall time")
    ap.add_argument("--steps", type=int, default=None, help="environment steps (default: the reference run's)")
    ap.add_argument("--seed", type=int, default=42)
    ap.add_argument("--threads", type=int, default=1, help="PyTorch threads")
    ap.add_argument("--checkpoint-every", type=int, default=10000)
    ap.add_argument("--out", type=Path, default=ROOT / "runs/sb3-seed42")
    ap.add_argument("--nav", type=Path, default=ROOT / "target/release/nav")
    ap.add_argument("--template", type=Path, default=ROOT / "policies/cnn-dqn.safetensors")
    ap.add_argument("--eval-only", action="store_true",
                    help="skip training: validate and test the checkpoints already in --out")
    args = ap.parse_args()

    ref_rows = list(csv.DictReader(open(args.reference_run / "metrics.csv")))
    ref_steps, ref_wall = int(ref_rows[-1]["env_steps"]), float(ref_rows[-1]["wall_s"])
    steps = args.steps or ref_steps
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    args.out.mkdir(parents=True, exist_ok=True)

    env = Uint8Map(nav_gym.NavEnv("warehouse", split="train"))
    kwargs = dict(
        learning_rate=2.5e-4, buffer_size=100_000, learning_starts=2000, batch_size=32, gamma=0.99,
        train_freq=4, gradient_steps=1, target_update_interval=4000,
        exploration_fraction=min(1.0, 100_000 / steps), exploration_initial_eps=1.0,
        exploration_final_eps=0.05, max_grad_norm=10.0, seed=args.seed, device="cpu", verbose=0,
        policy_kwargs=dict(features_extractor_class=MultiScale, net_arch=[128], normalize_images=True),
    )
    # SB3 2.9 has `n_steps`, but asserts it is 1 for Dict observations.
    final = args.out / "sb3-final.safetensors"
    if args.eval_only:
        prev = json.loads((args.out / "summary.json").read_text())
        wall = prev["sb3_wall_s"]
    else:
        model = DQN("MultiInputPolicy", env, **kwargs)
        t0 = time.time()
        cb = Checkpoints(args.checkpoint_every, args.out, args.template, t0)
        model.learn(total_timesteps=steps, callback=cb)
        wall = time.time() - t0
        export(model, args.template, final)

    val = []
    for ck in sorted(args.out.glob("sb3-0*.safetensors")) + [final]:
        r = nav_eval(args.nav, ck, "val", args.out / f"val-{ck.stem}", [])
        val.append((ck, r))
        print(f"val {ck.name}: SR {r['sr']:.0f} CR {r['cr']:.0f}", flush=True)
    best = max(val, key=lambda v: (v[1]["sr"], -v[1]["cr"], -val.index(v)))[0]
    no_filter = ["sim.shield.horizon=0", "sim.shield.stuck_time=0"]
    ref_policy = args.reference_run / "best.safetensors"
    res = {
        "sb3": nav_eval(args.nav, best, "test", args.out / "test-sb3", []),
        "sb3_no_filter": nav_eval(args.nav, best, "test", args.out / "test-sb3-nofilter", no_filter),
        "nav": nav_eval(args.nav, ref_policy, "test", args.out / "test-nav", []),
        "nav_no_filter": nav_eval(args.nav, ref_policy, "test", args.out / "test-nav-nofilter", no_filter),
    }
    summary = {
        "validation": {ck.name: r for ck, r in val},
        "env_steps": steps, "sb3_wall_s": round(wall, 1), "nav_wall_s": ref_wall, "best_checkpoint": best.name,
        "sb3_version": __import__("stable_baselines3").__version__, "torch_version": torch.__version__,
        "torch_threads": args.threads, "n_steps": kwargs.get("n_steps", 1), "results": res,
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    sys.exit(main())
