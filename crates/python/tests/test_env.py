"""The Gymnasium environment: the checker, the layouts and episodes of `nav eval`, errors."""

import csv
import os
import pathlib
import subprocess
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import nav_gym

ROOT = pathlib.Path(__file__).resolve().parents[3]
NAV = os.environ.get("NAV_BIN", str(ROOT / "target" / "release" / "nav"))


def test_every_family_passes_the_gymnasium_checker_without_warnings():
    for name in ["Warehouse", "Office", "Factory", "Mall"]:
        env = gym.make(f"nav/{name}-v0", split="test" if name != "Warehouse" else "train", render_mode="rgb_array")
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped, skip_render_check=False)
        obs, info = env.reset(seed=3)
        assert obs["map"].shape == (4, 64, 64) and obs["map"].dtype == np.float32
        assert obs["state"].shape == (5,) and obs["state"].dtype == np.float32
        assert env.action_space.n == 15


def _read_ppm(path):
    data = pathlib.Path(path).read_bytes()
    magic, w, h, maxval, rest = data.split(maxsplit=4)
    assert magic == b"P6" and maxval == b"255"
    return np.frombuffer(rest, dtype=np.uint8).reshape(int(h), int(w), 3)


def test_rgb_array_is_nav_scenario_render_and_follows_the_robot(tmp_path):
    env = nav_gym.NavEnv("warehouse", render_mode="rgb_array")
    env.reset(options={"layout": 4})
    first = env.render()
    ppm = tmp_path / "scene.ppm"
    subprocess.run([NAV, "-q", "scenario", "render", "warehouse", "--seed", "4", "--out", str(ppm)], check=True)
    assert first.shape == (400, 600, 3) and first.dtype == np.uint8
    assert np.array_equal(first, _read_ppm(ppm))
    green = lambda img: np.argwhere((img[:, :, 0] == 20) & (img[:, :, 1] == 170) & (img[:, :, 2] == 60)).mean(axis=0)
    for _ in range(20):
        env.step(12)  # full speed ahead
    moved = np.abs(green(env.render()) - green(first)).max()
    assert moved > 10, f"the robot's disc moved {moved} pixels in 2 s at 0.8 m/s"
    assert nav_gym.NavEnv("warehouse").render() is None
    with pytest.raises(ValueError, match="render_mode"):
        nav_gym.NavEnv("warehouse", render_mode="human")


def test_test_split_layouts_are_nav_evals_and_seeding_is_deterministic():
    env = nav_gym.NavEnv("warehouse")
    _, info = env.reset(options={"split": "test", "index": 0})
    assert info["layout"] == 400
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    assert np.array_equal(a["map"], b["map"]) and np.array_equal(a["state"], b["state"])


def test_an_episode_matches_nav_eval_step_for_step():
    # `nav eval --method stand` always takes the action nearest to (0, 0): replay it here on
    # the same mall test layouts and compare outcome, length and return with episodes.csv.
    out = ROOT / "target" / "tmp" / "pytest-nav-eval"
    subprocess.run([NAV, "-q", "eval", "--method", "stand", "--scenarios", "mall", "--split", "test",
                    "-n", "6", "--threads", "1", "--out", str(out)], check=True, capture_output=True)
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    env = nav_gym.NavEnv("mall", split="test")
    acts = env.actions()
    stand = min(range(len(acts)), key=lambda a: abs(acts[a][0]) + abs(acts[a][1]))
    for k, row in enumerate(rows):
        _, info = env.reset(options={"index": k})
        assert info["layout"] == int(row["seed"])
        total, steps = 0.0, 0
        while True:
            _, r, term, trunc, step_info = env.step(stand)
            total += r
            steps += 1
            assert "r_dist" in step_info and "d_obs" in step_info
            if term or trunc:
                break
        assert steps == int(row["steps"]), (k, steps, row)
        assert step_info["event"] == row["outcome"], (k, step_info, row)
        assert abs(total - float(row["return"])) < 1e-3, (k, total, row["return"])


def test_the_robot_side_of_the_simulator_matches_nav_eval_command_for_command():
    # What a robot publishes (scan, odometry, goal, the static map) and `step_command`, which
    # the ROS 2 check drives: A* on a warehouse layout, replayed from `nav eval --commands`.
    import nav_gym._nav as nav

    out = ROOT / "target" / "tmp" / "pytest-nav-eval-commands"
    subprocess.run([NAV, "-q", "eval", "--method", "astar", "--scenarios", "warehouse", "-n", "1",
                    "--threads", "1", "--commands", "--out", str(out)], check=True, capture_output=True)
    cmds = [(float(r["v"]), float(r["omega"])) for r in csv.DictReader(open(out / "commands.csv"))]
    row = next(csv.DictReader(open(out / "episodes.csv")))
    env = nav.Env("warehouse")
    env.reset(int(row["seed"]))
    w, h, res, cells = env.static_map()
    assert (w, h, res) == (300, 200, 0.1) and len(cells) == w * h and 0 < sum(cells) < w * h
    ranges, a0, inc, rmax = env.scan()
    assert len(ranges) == 360 and rmax == 8.0 and abs(a0 + np.pi) < 1e-6
    gx, gy = env.goal()
    assert env.goal_radius() == 0.3 and env.time() == 0.0
    people, vehicles = env.movers()
    assert len(vehicles) > 0 and all(r > 0 for _, _, r in people)
    for k, (v, om) in enumerate(cmds):
        _, term, trunc, info = env.step_command(v, om)
        assert info["command"] == [v, om]
        if term or trunc:
            break
    assert k == len(cmds) - 1 and info["event"] == row["outcome"]
    x, y, _, _, _ = env.robot()
    assert info["pose"][:2] == [x, y]
    with pytest.raises(ValueError, match="call reset"):
        env.step_command(0.1, 0.0)
    with pytest.raises(ValueError, match="non-finite"):
        env.reset(int(row["seed"]))
        env.step_command(float("nan"), 0.0)


def test_terminated_and_truncated_are_apart():
    env = nav_gym.NavEnv("office", split="test", sets=["sim.episode.timeout=1.0"])
    env.reset(options={"index": 0})
    acts = env.actions()
    stand = min(range(len(acts)), key=lambda a: abs(acts[a][0]) + abs(acts[a][1]))
    for _ in range(10):
        _, _, term, trunc, info = env.step(stand)
    assert trunc and not term and info["event"] == "timeout"


def test_bad_input_is_a_value_error_naming_the_file_or_key():
    with pytest.raises(ValueError, match="sim.robot.radius"):
        nav_gym.NavEnv("warehouse", sets=["sim.robot.radius=-1"])
    with pytest.raises(ValueError, match="nope"):
        nav_gym.NavEnv("warehouse", sets=["nope=1"])
    with pytest.raises(ValueError, match="missing-map.yaml"):
        gym.make("nav/Map-v0", map="missing-map.yaml")
    env = nav_gym.NavEnv("warehouse")
    with pytest.raises(ValueError, match="before reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="out of"):
        env._env.step(99)
    # After the end of an episode: an error, not a panic.
    short = nav_gym.NavEnv("office", split="test", sets=["sim.episode.timeout=0.2"])
    short.reset(options={"index": 0})
    short.step(0)
    short.step(0)
    with pytest.raises(ValueError, match="episode ended"):
        short.step(0)


def test_a_real_ros_map_hosts_the_task():
    maps = ROOT.parent / "shared" / "data" / "rosmaps"
    yaml = next(iter(sorted(maps.glob("**/*.yaml"))), None) if maps.is_dir() else None
    if yaml is None:
        pytest.skip("no ../shared/data/rosmaps")
    env = gym.make("nav/Map-v0", map=str(maps / "nav2_depot" / "depot.yaml"), split="test")
    obs, _ = env.reset(seed=1)
    assert obs["map"].shape == (4, 64, 64)


def test_the_vector_env_steps_like_single_envs_and_autoresets_next_step():
    n = 3
    venv = nav_gym.NavVectorEnv(n, "warehouse")
    obs, info = venv.reset(seed=5)
    assert obs["map"].shape == (n, 4, 64, 64) and obs["state"].shape == (n, 5)
    assert venv.observation_space.contains(obs)
    singles = [nav_gym.NavEnv("warehouse") for _ in range(n)]
    for env, layout in zip(singles, info["layout"]):
        env.reset(options={"layout": int(layout)})
    rng = np.random.default_rng(0)
    ended_once = False
    for _ in range(601):  # the 60 s time limit ends every episode within 600 steps
        acts = rng.integers(15, size=n)
        if venv._ended.any():
            ended_once = True
            break
        vobs, vr, vterm, vtrunc, _ = venv.step(acts)
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(int(acts[i]))
            assert np.array_equal(o["map"], vobs["map"][i]) and r == vr[i]
            assert (te, tr) == (vterm[i], vtrunc[i])
    assert ended_once
    if ended_once:
        # The step after an end resets that environment: reward 0, not terminated.
        done = venv._ended.copy()
        _, r, te, tr, _ = venv.step(np.zeros(n, dtype=int))
        assert (r[done] == 0).all() and not te[done].any() and not tr[done].any()


def test_continuous_actions_are_a_box_of_commands_scaled_to_the_robot():
    made = gym.make("nav/Warehouse-v0", continuous=True, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(made.unwrapped, skip_render_check=False)
    env = nav_gym.NavEnv("warehouse", continuous=True)
    assert env.action_space.shape == (2,) and env.action_space.dtype == np.float32
    # The convention of `nav train --agent sac` (ActionScale): v in [0, v_max], omega in +-omega_max.
    assert env.command([1.0, 0.0]) == (0.8, 0.0)
    assert env.command([-1.0, -1.0]) == (0.0, -1.0)
    assert env.command([0.0, 0.5]) == (0.4, 0.5)
    assert env.command([7.0, -3.0]) == (0.8, -1.0)
    with pytest.raises(ValueError, match="non-finite"):
        env.command([float("nan"), 0.0])
    with pytest.raises(ValueError, match="shape"):
        env.command([0.0, 0.0, 0.0])
    # Step for step what the simulator's continuous step gives for the same commands.
    import nav_gym._nav as nav

    raw = nav.Env("warehouse")
    obs, info = env.reset(seed=4)
    raw.reset(info["layout"])
    rng = np.random.default_rng(1)
    for _ in range(200):
        a = rng.uniform(-1, 1, size=2).astype(np.float32)
        o, r, te, tr, inf = env.step(a)
        r2, te2, tr2, inf2 = raw.step_command(*env.command(a))
        m2 = np.frombuffer(raw.obs_map(), dtype="<f4")
        assert np.array_equal(o["map"].reshape(-1), m2) and r == r2 and (te, tr) == (te2, tr2)
        assert inf["command"] == inf2["command"]
        if te or tr:
            break
    # The vector env takes a (num_envs, 2) batch of them.
    n = 2
    venv = nav_gym.NavVectorEnv(n, "warehouse", continuous=True)
    assert venv.action_space.shape == (n, 2)
    vobs, vinfo = venv.reset(seed=8)
    singles = [nav_gym.NavEnv("warehouse", continuous=True) for _ in range(n)]
    for s, layout in zip(singles, vinfo["layout"]):
        s.reset(options={"layout": int(layout)})
    for _ in range(50):
        acts = rng.uniform(-1, 1, size=(n, 2)).astype(np.float32)
        vobs, vr, vte, vtr, _ = venv.step(acts)
        for i, s in enumerate(singles):
            o, r, te, tr, _ = s.step(acts[i])
            assert np.array_equal(o["map"], vobs["map"][i]) and r == vr[i]
        if venv._ended.any():
            break
