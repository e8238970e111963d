"""Checks scripts/sb3_anchor.py's export: an SB3 Q-network (random weights) written in our
checkpoint format, exported by `nav export` to ONNX, must give in ONNX Runtime the Q-values
PyTorch gives on the same observation (so the tensor names, layouts and the flatten order of
the conversion are right). Two venvs: .venv-sb3 (torch) writes, .venv-onnx (ONNX Runtime) reads.

    .venv-sb3/bin/python scripts/sb3_export_check.py write /tmp/sb3-check
    target/release/nav export --policy /tmp/sb3-check/q.safetensors --out /tmp/sb3-check/q.onnx
    .venv-onnx/bin/python scripts/sb3_export_check.py read /tmp/sb3-check

The same for scripts/sb3_sac_anchor.py's export of an SB3 SAC actor (random weights; the
template is any `nav train --profile sac` actor): SB3's deterministic action, scaled to (v, ω)
by `nav_gym`'s `command`, against the `command` output of our ONNX export.

    .venv-sb3/bin/python scripts/sb3_export_check.py write-sac /tmp/sb3-check RUN/best.safetensors
    target/release/nav export --policy /tmp/sb3-check/actor.safetensors --out /tmp/sb3-check/actor.onnx
    .venv-onnx/bin/python scripts/sb3_export_check.py read-sac /tmp/sb3-check
"""

import sys
from pathlib import Path

import numpy as np


def write(d: Path) -> None:
    import torch
    from stable_baselines3 import DQN

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import nav_gym
    import sb3_anchor as a

    env = a.Uint8Map(nav_gym.NavEnv("warehouse", split="test"))
    m = DQN("MultiInputPolicy", env, buffer_size=100, learning_starts=10, seed=1, device="cpu",
            policy_kwargs=dict(features_extractor_class=a.MultiScale, net_arch=[128], normalize_images=True))
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(12)
    d.mkdir(parents=True, exist_ok=True)
    a.export(m, a.ROOT / "policies/cnn-dqn.safetensors", d / "q.safetensors")
    with torch.no_grad():
        q = m.policy.q_net({"map": torch.tensor(obs["map"][None]), "state": torch.tensor(obs["state"][None])}).numpy()
    # What the network saw after SB3's /255, as float32.
    np.save(d / "map.npy", (obs["map"][None] / 255.0).astype(np.float32))
    np.save(d / "state.npy", obs["state"][None])
    np.save(d / "q.npy", q)


def read(d: Path) -> None:
    import onnxruntime as ort

    s = ort.InferenceSession(str(d / "q.onnx"))
    q = s.run(["q"], {"map": np.load(d / "map.npy"), "state": np.load(d / "state.npy")})[0]
    t = np.load(d / "q.npy")
    diff = float(np.abs(q - t).max())
    print(f"max |q_onnx - q_torch| = {diff:.3g} over {q.size} values (max |q| {np.abs(t).max():.3g})")
    if diff > 1e-5 * max(1.0, float(np.abs(t).max())):
        raise SystemExit("the export does not match")


def write_sac(d: Path, template: Path) -> None:
    import torch
    from stable_baselines3 import SAC

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import nav_gym
    import sb3_anchor as a
    import sb3_sac_anchor as s

    raw = nav_gym.NavEnv("warehouse", split="test", continuous=True)
    env = a.Uint8Map(raw)
    m = SAC("MultiInputPolicy", env, buffer_size=100, learning_starts=10, seed=1, device="cpu",
            policy_kwargs=dict(features_extractor_class=a.MultiScale, net_arch=[128], normalize_images=True,
                               share_features_extractor=False))
    # Means away from zero, so the squash and the scale are exercised.
    with torch.no_grad():
        m.policy.actor.mu.weight.mul_(20.0)
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(np.array([0.5, 0.2], dtype=np.float32))
    d.mkdir(parents=True, exist_ok=True)
    s.export(m, template, d / "actor.safetensors")
    with torch.no_grad():
        t = {"map": torch.tensor(obs["map"][None]), "state": torch.tensor(obs["state"][None])}
        y = m.policy.actor(t, deterministic=True).numpy()[0]
    np.save(d / "map.npy", (obs["map"][None] / 255.0).astype(np.float32))
    np.save(d / "state.npy", obs["state"][None])
    np.save(d / "command.npy", np.array([raw.command(y)], dtype=np.float64))
    print(f"SB3 action {y}, command {raw.command(y)}")


def read_sac(d: Path) -> None:
    import onnxruntime as ort

    s = ort.InferenceSession(str(d / "actor.onnx"))
    c = s.run(["command"], {"map": np.load(d / "map.npy"), "state": np.load(d / "state.npy")})[0]
    t = np.load(d / "command.npy")
    diff = float(np.abs(c - t).max())
    print(f"max |command_onnx - command_torch| = {diff:.3g} (commands {c.ravel()} against {t.ravel()})")
    if diff > 1e-5:
        raise SystemExit("the export does not match")


if __name__ == "__main__":
    mode, d = sys.argv[1], Path(sys.argv[2])
    if mode == "write-sac":
        write_sac(d, Path(sys.argv[3]))
    else:
        {"write": write, "read": read, "read-sac": read_sac}[mode](d)
