"""Gymnasium environments of the nav toolkit's 2D navigation simulator.

``gymnasium.make("nav/Warehouse-v0")`` (also ``Office``, ``Factory``, ``Mall``, and ``nav/Map-v0``
with ``map="path/to/map.yaml"``) gives the environment ``nav train`` trains on and ``nav eval``
evaluates on: the observation is a ``Dict`` of the ``C x 64 x 64`` local map and the
low-dimensional state (both ``float32``), the actions are the configuration's ``Discrete(15)``
(v, omega) pairs, the reward is the composite one, and ``terminated`` (success, collision) is kept
apart from ``truncated`` (timeout). ``reset(seed=..., options={"split": "test", "index": k})``
reaches layout ``k`` of the split in ``nav eval``'s order; ``options={"layout": s}`` layout seed
``s`` itself. Configuration overrides are ``--set``-style strings: ``sets=["sim.reward.mu=0.05"]``.

With ``continuous=True`` the actions are a ``Box(-1, 1, (2,))`` instead, the convention of
``nav train --agent sac``: ``a = (a_v, a_omega)`` commands ``v = (a_v + 1) / 2 * v_max`` and
``omega = a_omega * omega_max`` for one control period (the robot does not reverse; values
outside the box are clipped), as ``nav eval`` steps a planner that emits commands.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._nav import Env as _RustEnv
from ._nav import VecEnv as _RustVecEnv

__all__ = ["NavEnv", "NavVectorEnv"]


class NavEnv(gym.Env):
    """One scenario family (or map file) of the simulator as a Gymnasium environment."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenarios: str = "warehouse",
        split: str = "train",
        sets: list[str] | None = None,
        config: str | None = None,
        profile: str | None = None,
        render_mode: str | None = None,
        pixels_per_metre: float = 20.0,
        continuous: bool = False,
    ) -> None:
        super().__init__()
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
        self.render_mode = render_mode
        self._ppm = float(pixels_per_metre)
        self._env = _RustEnv(scenarios, list(sets or []), config, profile)
        # Real time: one frame per control period.
        self.metadata = dict(self.metadata, render_fps=round(1.0 / self._env.dt))
        self._split = split
        self._seeds = {s: self._env.seeds(s) for s in ("train", "val", "test")}
        if not self._seeds[split]:
            raise ValueError(f"{scenarios}: split `{split}` has no layouts")
        c, h, w = self._env.map_shape
        if self._env.state_len != 5:
            raise ValueError(f"state of {self._env.state_len} values: this package knows the 5 of AUX_LEN")
        self.observation_space = spaces.Dict(
            {
                "map": spaces.Box(0.0, 1.0, shape=(c, h, w), dtype=np.float32),
                # Goal distance / 10 m, cos and sin of the goal (or waypoint) bearing, v / v_max
                # (the robot does not reverse), previous commanded omega / omega_max.
                "state": spaces.Box(
                    np.array([0.0, -1.0, -1.0, 0.0, -1.0], dtype=np.float32),
                    np.array([1.0e3, 1.0, 1.0, 1.0, 1.0], dtype=np.float32),
                    dtype=np.float32,
                ),
            }
        )
        self.continuous = bool(continuous)
        if self.continuous:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        else:
            self.action_space = spaces.Discrete(self._env.num_actions)
        self.layout: int | None = None

    def command(self, action) -> tuple[float, float]:
        """The (v, omega) command, m/s and rad/s, of a continuous action in ``[-1, 1]^2``
        (clipped to it)."""
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
        if a.shape != (2,):
            raise ValueError(f"continuous action of shape {np.shape(action)}: expected (2,)")
        if not np.isfinite(a).all():
            raise ValueError(f"continuous action {action!r}: non-finite")
        return float((a[0] + 1.0) * 0.5 * self._env.v_max), float(a[1] * self._env.omega_max)

    def _obs(self) -> dict[str, np.ndarray]:
        c, h, w = self._env.map_shape
        m = np.frombuffer(self._env.obs_map(), dtype="<f4").reshape(c, h, w).astype(np.float32)
        s = np.frombuffer(self._env.obs_state(), dtype="<f4").astype(np.float32)
        return {"map": m, "state": s}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        split = options.get("split", self._split)
        if split not in self._seeds:
            raise ValueError(f"split `{split}`: expected train, val or test")
        seeds = self._seeds[split]
        if "layout" in options:
            layout = int(options["layout"])
        elif "index" in options:
            layout = seeds[int(options["index"]) % len(seeds)]
        else:
            layout = seeds[int(self.np_random.integers(len(seeds)))]
        self._env.reset(layout)
        self.layout = layout
        return self._obs(), {"layout": layout, "split": split}

    def step(self, action):
        if self.continuous:
            reward, terminated, truncated, info = self._env.step_command(*self.command(action))
        else:
            reward, terminated, truncated, info = self._env.step(int(action))
        return self._obs(), float(reward), bool(terminated), bool(truncated), info

    def render(self):
        """With ``render_mode="rgb_array"``: the scene as a ``(H, W, 3)`` uint8 array, top-down
        at ``pixels_per_metre`` (the picture of ``nav scenario render``, the robot at its
        current pose). Without a render mode: None."""
        if self.render_mode != "rgb_array":
            return None
        h, w, rgb = self._env.render_rgb(self._ppm)
        return np.frombuffer(rgb, dtype=np.uint8).reshape(h, w, 3).copy()

    def actions(self) -> list[tuple[float, float]]:
        """The (v, omega) command of each discrete action, m/s and rad/s."""
        return self._env.actions()


class NavVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` environments of one family stepped together in Rust threads (the GIL
    released), returning stacked NumPy arrays: Gymnasium's ``VectorEnv`` API with the
    next-step autoreset (an environment that ended is reset by the following ``step``, which
    returns its first observation with reward 0)."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, scenarios: str = "warehouse", split: str = "train", sets=None, config=None, profile=None, continuous: bool = False):
        self._single = NavEnv(scenarios, split, sets, config, profile, continuous=continuous)
        self._venv = _RustVecEnv(num_envs, scenarios, list(sets or []), config, profile)
        self.num_envs = num_envs
        self.single_observation_space = self._single.observation_space
        self.single_action_space = self._single.action_space
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self._seeds = self._single._seeds[split]
        self._ended = np.zeros(num_envs, dtype=bool)
        self._np_random = None

    def _draw(self) -> int:
        return int(self._seeds[int(self.np_random.integers(len(self._seeds)))])

    def _stack(self, maps: bytes, states: bytes) -> dict[str, np.ndarray]:
        c, h, w = self._single._env.map_shape
        return {
            "map": np.frombuffer(maps, dtype="<f4").reshape(self.num_envs, c, h, w).astype(np.float32),
            "state": np.frombuffer(states, dtype="<f4").reshape(self.num_envs, -1).astype(np.float32),
        }

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._np_random, _ = gym.utils.seeding.np_random(seed)
        layouts = [self._draw() for _ in range(self.num_envs)]
        out = self._venv.step_or_reset([0] * self.num_envs, layouts)
        self._ended[:] = False
        return self._stack(out[0], out[1]), {"layout": np.array(layouts)}

    def step(self, actions):
        resets = [self._draw() if e else None for e in self._ended]
        if self._single.continuous:
            a = np.asarray(actions).reshape(self.num_envs, 2)
            commands = [self._single.command(row) for row in a]
            out = self._venv.step_or_reset([0] * self.num_envs, resets, commands)
        else:
            actions = [int(a) for a in np.asarray(actions).reshape(-1)]
            out = self._venv.step_or_reset(actions, resets)
        maps, states, rewards, term, trunc, events = out
        term, trunc = np.array(term, dtype=bool), np.array(trunc, dtype=bool)
        self._ended = term | trunc
        info = {"event": np.array([e or "" for e in events])}
        return self._stack(maps, states), np.array(rewards, dtype=np.float64), term, trunc, info


for _name, _family in [("Warehouse", "warehouse"), ("Office", "office"), ("Factory", "factory"), ("Mall", "mall")]:
    gym.register(id=f"nav/{_name}-v0", entry_point="nav_gym:NavEnv", kwargs={"scenarios": _family}, max_episode_steps=None)


def _map_env(map: str, **kwargs):
    """A ROS (``.yaml``) or Moving AI (``.map``) map file as a static layout with movers."""
    return NavEnv(scenarios=map, **kwargs)


gym.register(id="nav/Map-v0", entry_point="nav_gym:_map_env")
