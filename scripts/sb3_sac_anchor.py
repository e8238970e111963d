"""The anchor from the field for the soft actor-critic: Stable-Baselines3's SAC with our network
on the Gymnasium package of our simulator (`nav_gym`, ``continuous=True``) for as many
environment steps as a `nav train --profile sac` run takes, then evaluated by `nav eval` exactly
as our actor is (same validation and test episodes, same metrics, with and without the shield).

Not a test (it needs PyTorch). Run it in the venv of scripts/sb3-venv.sh:

    scripts/sb3-venv.sh
    cargo build --release
    .venv-sb3/bin/python scripts/sb3_sac_anchor.py --reference-run runs/sac-seed42 --out runs/sb3-sac-seed42

What is the same as `nav train --profile sac`: the environment (observation, the composite
reward, terminated vs truncated, the continuous commands of `Box(-1, 1, (2,))` scaled to
the robot's limits as our `ActionScale` does), the network (the multi-scale CNN up to the
flatten as the features of the actor and of each critic, not shared, as ours; then the
128-unit hidden layer; the critics take the action beside the features, as ours take it
beside the low-dimensional state; the actor's means and log standard deviations, which
our checkpoint stores as one 4-output layer), twin critics with Polyak targets (τ 0.005),
the automatic temperature from α = 1 with target entropy −2, Adam at 3e-4, batch 32, γ
0.99, one-step targets, a 100,000-transition buffer, 2,000 uniformly random steps before
learning, a gradient step every 4 environment steps, log-std bounds [−20, 2]. What SB3 does
its own way: PyTorch's default initialisation, uniform layout sampling, uint8 local maps in
the buffer (as the DQN anchor), and the order of the updates within a step (SB3 steps the
temperature first, then the critics, then the actor; ours uses the temperature before the
step throughout). The checkpoint is chosen as ours is: every `--checkpoint-every` steps
the actor is written in our format, each is validated with `nav eval --split val` and the
shield off (the network on its own, as our SAC validation), the best (highest SR, then
lowest CR, then the earliest) is tested on `--split test -n 100` with the shield on and off.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from safetensors import safe_open
from safetensors.numpy import save_file
from stable_baselines3 import SAC

import nav_gym

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sb3_anchor import ROOT, Checkpoints, MultiScale, Uint8Map, nav_eval  # noqa: E402

NO_SHIELD = ["sim.shield.horizon=0", "sim.shield.stuck_time=0"]


def export(model: SAC, template: Path, out: Path) -> None:
    """Writes SB3's actor in our checkpoint format with the template's metadata (a
    `nav train --profile sac` actor: the model description, the configuration `nav eval` checks
    the observation and the robot limits against, `agent = "sac"`)."""
    actor = model.policy.actor
    fe = actor.features_extractor
    hidden = [m for m in actor.latent_pi if isinstance(m, torch.nn.Linear)]
    if len(hidden) != 1:
        raise SystemExit(f"expected one hidden layer in SB3's actor, found {len(hidden)}")
    tensors = {}
    for name, m in {
        "layers.0.branches.0": fe.b3,
        "layers.0.branches.1": fe.b5,
        "layers.2": fe.c2,
        "layers.4": fe.c4,
        "layers.7": hidden[0],
    }.items():
        tensors[f"{name}.weight"] = m.weight.detach().cpu().numpy().astype(np.float32).copy()
        tensors[f"{name}.bias"] = m.bias.detach().cpu().numpy().astype(np.float32).copy()
    # Our actor's last layer: the 2 means, then the 2 log standard deviations.
    w = torch.cat([actor.mu.weight, actor.log_std.weight], dim=0)
    b = torch.cat([actor.mu.bias, actor.log_std.bias], dim=0)
    tensors["layers.9.weight"] = w.detach().cpu().numpy().astype(np.float32).copy()
    tensors["layers.9.bias"] = b.detach().cpu().numpy().astype(np.float32).copy()
    with safe_open(str(template), framework="numpy") as f:
        meta = dict(f.metadata())
        if meta.get("agent") != "sac":
            raise SystemExit(f"{template}: not a soft actor-critic's actor (metadata agent = sac)")
        for k in f.keys():
            if f.get_tensor(k).shape != tensors[k].shape:
                raise SystemExit(f"{k}: template shape {f.get_tensor(k).shape}, SB3 {tensors[k].shape}")
    meta["trainer"] = "stable-baselines3 SAC (scripts/sb3_sac_anchor.py)"
    save_file(tensors, str(out), metadata=meta)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reference-run", type=Path, default=ROOT / "runs/sac-seed42",
                    help="a `nav train --profile sac` run folder: its metrics.csv gives the environment "
                    "steps and wall time, its best.safetensors the export template and our side of the test")
    ap.add_argument("--steps", type=int, default=None, help="environment steps (default: the reference run's)")
    ap.add_argument("--seed", type=int, default=42)
    ap.add_argument("--threads", type=int, default=1, help="PyTorch threads")
    ap.add_argument("--checkpoint-every", type=int, default=10000)
    ap.add_argument("--out", type=Path, default=ROOT / "runs/sb3-sac-seed42")
    ap.add_argument("--nav", type=Path, default=ROOT / "target/release/nav")
    ap.add_argument("--eval-only", action="store_true",
                    help="skip training: validate and test the checkpoints already in --out")
    args = ap.parse_args()

    ref_rows = list(csv.DictReader(open(args.reference_run / "metrics.csv")))
    ref_steps, ref_wall = int(ref_rows[-1]["env_steps"]), float(ref_rows[-1]["wall_s"])
    template = args.reference_run / "best.safetensors"
    steps = args.steps or ref_steps
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    args.out.mkdir(parents=True, exist_ok=True)

    env = Uint8Map(nav_gym.NavEnv("warehouse", split="train", continuous=True))
    kwargs = dict(
        learning_rate=3e-4, buffer_size=100_000, learning_starts=2000, batch_size=32, tau=0.005,
        gamma=0.99, train_freq=4, gradient_steps=1, ent_coef="auto_1.0", target_entropy=-2.0,
        seed=args.seed, device="cpu", verbose=0,
        policy_kwargs=dict(features_extractor_class=MultiScale, net_arch=[128], normalize_images=True,
                           share_features_extractor=False),
    )
    final = args.out / "sb3-final.safetensors"
    if args.eval_only:
        wall = json.loads((args.out / "summary.json").read_text())["sb3_wall_s"]
    else:
        model = SAC("MultiInputPolicy", env, **kwargs)
        t0 = time.time()
        cb = Checkpoints(args.checkpoint_every, args.out, template, t0, export_fn=export)
        model.learn(total_timesteps=steps, callback=cb)
        wall = time.time() - t0
        export(model, template, final)

    val = []
    for ck in sorted(args.out.glob("sb3-0*.safetensors")) + [final]:
        r = nav_eval(args.nav, ck, "val", args.out / f"val-{ck.stem}", NO_SHIELD)
        val.append((ck, r))
        print(f"val {ck.name} (no shield): SR {r['sr']:.0f} CR {r['cr']:.0f}", flush=True)
    best = max(val, key=lambda v: (v[1]["sr"], -v[1]["cr"], -val.index(v)))[0]
    res = {
        "sb3": nav_eval(args.nav, best, "test", args.out / "test-sb3", []),
        "sb3_no_shield": nav_eval(args.nav, best, "test", args.out / "test-sb3-noshield", NO_SHIELD),
        "nav": nav_eval(args.nav, template, "test", args.out / "test-nav", []),
        "nav_no_shield": nav_eval(args.nav, template, "test", args.out / "test-nav-noshield", NO_SHIELD),
    }
    summary = {
        "validation": {ck.name: r for ck, r in val},
        "env_steps": steps, "sb3_wall_s": round(wall, 1), "nav_wall_s": ref_wall, "best_checkpoint": best.name,
        "sb3_version": __import__("stable_baselines3").__version__, "torch_version": torch.__version__,
        "torch_threads": args.threads, "results": res,
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    sys.exit(main())
