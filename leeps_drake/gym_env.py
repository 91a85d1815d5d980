"""A Gymnasium-style single env around a one-env LeepsEnv, for tools that expect `gymnasium.Env`.

    env = LeepsGymEnv(EnvConfig(curriculum=CurriculumConfig(kinds=["flat"])))
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

terminated: the episode ended by a failure (fall, trunk contact unless
`termination.trunk_contact` is false, off course) or at the 8 s time limit, which the
observations show (time_left: part of the task); truncated: a broken simulation (a solver
failure or a non-finite state: not the policy's doing), whose last observation has its
non-finite entries replaced within the observation space, and the time limit too with
`termination.bootstrap_time_outs`. Unlike the
batched LeepsEnv, which resets a finished env inside `step`, this wrapper returns the episode's
last observation and waits for `reset()`, as Gymnasium requires. The step that ends an episode
has `info["leeps_episode"]`, the episode's summary (success, traversed, per-term reward sums,
end/<reason>); `info["episode"]` is left to Gymnasium's RecordEpisodeStatistics and
Stable-Baselines3's Monitor. `reset(seed=s)` rebuilds the env from seed s; a first reset without
a seed draws one from entropy (Gymnasium's rule), so unseeded copies differ. Training uses the
batched env; this is for checkers and tools.

gymnasium is an optional dependency (`pip install leeps_drake[gym]`).
"""
from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from leeps_drake.env import CurriculumConfig, EnvConfig, LeepsEnv
from leeps_drake.observations import FACTOR, OBS_CLIP
from leeps_drake.terrain.curriculum import kinds_without_envs

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError:  # the optional extra is absent; LeepsGymEnv() says how to install it
    gym = spaces = None

OBS_GROUPS = ("proprio", "priv", "scan", "apex", "factors", "history")


class _WaitForResetEnv(LeepsEnv):
    """A LeepsEnv whose `step` leaves a finished env in its last state until `reset()`."""

    _stepping = False

    def step(self, actions):
        self._stepping = True
        try:
            return super().step(actions)
        finally:
            self._stepping = False

    def _reset_envs(self, ids) -> None:
        if not self._stepping:
            super()._reset_envs(ids)

    def _observe(self, reset_mask) -> None:
        # In step, nothing was reset: keep the history of the finished episode.
        super()._observe(np.zeros_like(reset_mask) if self._stepping else reset_mask)


def _group_bounds(config: EnvConfig, group: str, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of one observation group, from its clip limits or the randomization ranges."""
    sc, rc = config.scan, config.randomization
    if group == "scan":
        return np.full(size, sc.terrain_min), np.full(size, sc.terrain_max)
    if group == "apex":
        return np.full(size, sc.apex_min), np.full(size, sc.apex_max)
    if group == "factors":  # observations.write_factors' encoding of the ranges
        lo, hi = np.empty(size), np.empty(size)
        for name, (a, b) in (("added_mass", np.divide(rc.added_mass, 3.0)),
                             ("motor_strength", np.subtract(rc.motor_strength, 1.0)),
                             ("friction", np.subtract(rc.friction, 1.0)),
                             ("latency", rc.latency_steps)):
            lo[FACTOR[name]], hi[FACTOR[name]] = a, b
        return lo, hi
    return np.full(size, -OBS_CLIP), np.full(size, OBS_CLIP)  # proprio, priv, history


_Base = gym.Env if gym is not None else object


class LeepsGymEnv(_Base):
    """One LEEPS env as a `gymnasium.Env`.

    config: the env config (its num_envs is replaced by 1, so its curriculum must name one kind
        of weight > 0: a ValueError otherwise); None uses EnvConfig's defaults on flat ground.
    obs_groups: observation groups returned, in this order (see observations.py for layouts).
    flatten: return one float32 vector (groups concatenated in obs_groups order) and a Box
        observation space, instead of a dict and a Dict space.
    Actions: (12,) residual joint targets in action units, policy order, within +-action_clip.
    """

    metadata = {"render_modes": []}

    def __init__(self, config: EnvConfig | None = None,
                 obs_groups: Sequence[str] = ("proprio", "priv", "scan", "apex", "factors"),
                 flatten: bool = False):
        if gym is None:
            raise ImportError("LeepsGymEnv needs gymnasium: pip install gymnasium "
                              "(or pip install leeps_drake[gym])")
        unknown = [g for g in obs_groups if g not in OBS_GROUPS]
        if unknown or not obs_groups:
            raise ValueError(f"unknown observation group(s) {unknown} (or none given); known: "
                             f"{', '.join(OBS_GROUPS)}")
        if config is None:  # one env trains one kind: the default's first
            config = EnvConfig(curriculum=CurriculumConfig(kinds=["flat"]))
        self._config = dataclasses.replace(config, num_envs=1)
        c = self._config.curriculum
        unused = kinds_without_envs(c.kinds, [1], c.weights())
        if unused:
            raise ValueError(f"LeepsGymEnv holds one env, which trains one terrain kind: "
                             f"curriculum.kinds {list(c.kinds)} would leave {', '.join(unused)} "
                             f"unused; name one kind")
        self.obs_groups = tuple(obs_groups)
        self.flatten = flatten
        self.render_mode = None
        self.env = _WaitForResetEnv(self._config)
        sizes = self.env.obs_sizes
        f32 = np.float32
        boxes = {}
        for g in self.obs_groups:
            lo, hi = _group_bounds(self._config, g, sizes[g])
            boxes[g] = spaces.Box(lo.astype(f32), hi.astype(f32), dtype=f32)
        self._bounds = {g: (b.low, b.high) for g, b in boxes.items()}
        if flatten:
            self.observation_space = spaces.Box(
                np.concatenate([b.low for b in boxes.values()]),
                np.concatenate([b.high for b in boxes.values()]), dtype=f32)
        else:
            self.observation_space = spaces.Dict(boxes)
        c = self._config.scene.pd.action_clip
        self.action_space = spaces.Box(-c, c, (LeepsEnv.num_actions,), dtype=f32)
        self._needs_reset = True
        self._seeded = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new episode. A seed rebuilds the env (rng, curriculum, tiles) from that seed, so the
        same seed gives the same episode; without one the env's rng runs on, and a first reset
        without one draws its seed from entropy. options: unused."""
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(2**31 - 1))  # entropy-seeded by gym.Env.reset
        if seed is not None:
            self.env = _WaitForResetEnv(dataclasses.replace(self._config, seed=int(seed)))
            self._seeded = True
        self.env.reset()
        self._needs_reset = False
        return self._obs(), {}

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (first step, or after the episode "
                               "terminated or was truncated)")
        a = np.asarray(action, dtype=float).reshape(1, LeepsEnv.num_actions)
        _, reward, done, infos = self.env.step(a)
        truncated = bool(infos["time_outs"][0])
        terminated = bool(done[0]) and not truncated
        self._needs_reset = bool(done[0])
        info = {}
        if done[0]:  # the episode's summary, without the batch's weights (interface.py)
            info["leeps_episode"] = {k: v for k, v in infos["episode"].items()
                                     if not k.startswith("n/")}
        return self._obs(), float(reward[0]), terminated, truncated, info

    def _obs(self):
        # LeepsEnv reuses its arrays every step: copy.
        obs = {g: self.env.obs[g][0].copy() for g in self.obs_groups}
        for g, x in obs.items():
            if not np.isfinite(x).all():  # a broken simulation's last state
                lo, hi = self._bounds[g]
                np.clip(np.nan_to_num(x, nan=0.0), lo, hi, out=x)
        return np.concatenate(list(obs.values())) if self.flatten else obs

    def close(self):
        pass
