"""A toy `BatchedEnv` for tests: N point masses in the plane that must reach a target.

Each env has a position p, velocity v, target g and an actuator gain k (the "environment
factor"). Per step of dt: v <- damping * v + k * accel * clip(a, -1, 1) * dt, p <- p + v * dt.
Reward exp(-||g - p||) per step, minus 1 on leaving the arena (a terminal); an episode times out
after `episode_length` steps. Groups:

* proprio (4): g - p [m], previous action;
* priv (2): v [m/s] (the "privileged state", like a base velocity);
* factors (1, optional): k - 1;
* history (H * 4, optional): the last H proprio frames, oldest first, the newest is the current;
* scan and depth (grid * grid each, optional): a blob at g - p on a grid of +-2 m, standing in
  for a terrain scan and a depth image.
"""
from dataclasses import dataclass

import numpy as np

from leeps_drake.policies.actor_critic import PolicyConfig
from leeps_drake.policies.adaptation import AdaptationConfig
from leeps_drake.policies.encoders import EncoderConfig
from leeps_drake.policies.estimator import EstimatorConfig
from training.ppo import PPOConfig, RoaConfig
from training.train_config import RunnerConfig, TeacherTrainConfig


@dataclass
class ToyEnvConfig:
    num_envs: int = 64
    episode_length: int = 50  # [steps]
    dt: float = 0.1  # [s]
    accel: float = 2.0  # [m/s^2] per unit action
    damping: float = 0.9  # velocity kept per step
    start_radius: float = 1.5  # [m] starts uniform in this disk
    target_radius: float = 1.0  # [m] targets uniform in this disk
    arena_radius: float = 3.0  # [m] leaving it ends the episode (not a time-out)
    history_length: int = 0  # H; 0 = no history group
    with_factors: bool = False  # add the factors group and randomize k in [0.5, 1.5]
    perception_grid: int = 0  # side of the scan/depth grids; 0 = no such groups
    seed: int = 0


class ToyPointMassEnv:
    """Vectorized numpy point masses; follows training.interface.BatchedEnv."""

    num_actions = 2

    def __init__(self, cfg: ToyEnvConfig):
        self.cfg = cfg
        self.num_envs = n = cfg.num_envs
        self.obs_sizes = {"proprio": 4, "priv": 2}
        if cfg.with_factors:
            self.obs_sizes["factors"] = 1
        if cfg.history_length > 0:
            self.obs_sizes["history"] = 4 * cfg.history_length
        if cfg.perception_grid > 0:
            self.obs_sizes["scan"] = self.obs_sizes["depth"] = cfg.perception_grid ** 2
            ticks = np.linspace(-2.0, 2.0, cfg.perception_grid)
            gx, gy = np.meshgrid(ticks, ticks, indexing="ij")
            self._cells = np.stack([gx.ravel(), gy.ravel()], axis=-1)  # (G, 2)
        self.rng = np.random.default_rng(cfg.seed)
        self.p = np.zeros((n, 2))
        self.v = np.zeros((n, 2))
        self.g = np.zeros((n, 2))
        self.k = np.ones(n)
        self.t = np.zeros(n, dtype=np.int64)
        self.last_action = np.zeros((n, 2))
        self.history = np.zeros((n, max(cfg.history_length, 1), 4))

    def _disk(self, count: int, radius: float) -> np.ndarray:
        r = radius * np.sqrt(self.rng.uniform(size=count))
        phi = self.rng.uniform(0.0, 2.0 * np.pi, size=count)
        return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)

    def _reset_envs(self, ids: np.ndarray) -> None:
        self.p[ids] = self._disk(len(ids), self.cfg.start_radius)
        self.g[ids] = self._disk(len(ids), self.cfg.target_radius)
        self.v[ids] = 0.0
        self.k[ids] = self.rng.uniform(0.5, 1.5, size=len(ids)) if self.cfg.with_factors else 1.0
        self.t[ids] = 0
        self.last_action[ids] = 0.0
        # EP fills a fresh history with copies of the first frame.
        self.history[ids] = self._proprio()[ids, None, :]

    def _proprio(self) -> np.ndarray:
        return np.concatenate([self.g - self.p, self.last_action], axis=-1)

    def _observations(self) -> dict[str, np.ndarray]:
        obs = {"proprio": self._proprio(), "priv": self.v.copy()}
        if self.cfg.with_factors:
            obs["factors"] = (self.k - 1.0)[:, None]
        if self.cfg.history_length > 0:
            obs["history"] = self.history.reshape(self.num_envs, -1).copy()
        if self.cfg.perception_grid > 0:
            d2 = np.square(self._cells[None] - (self.g - self.p)[:, None]).sum(-1)
            obs["scan"] = np.exp(-d2 / 0.5)
            obs["depth"] = obs["scan"].copy()
        return {name: x.astype(np.float32) for name, x in obs.items()}

    def reset(self) -> dict[str, np.ndarray]:
        self._reset_envs(np.arange(self.num_envs))
        return self._observations()

    def step(self, actions: np.ndarray):
        cfg = self.cfg
        a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        self.v = cfg.damping * self.v + (self.k[:, None] * cfg.accel * cfg.dt) * a
        self.p = self.p + self.v * cfg.dt
        self.last_action = a
        self.t += 1
        distance = np.linalg.norm(self.g - self.p, axis=-1)
        left = np.linalg.norm(self.p, axis=-1) > cfg.arena_radius
        rewards = np.exp(-distance) - left.astype(np.float64)
        time_outs = (self.t >= cfg.episode_length) & ~left
        dones = left | time_outs
        episode = {}
        ended = np.flatnonzero(dones)
        if len(ended):
            episode = {"final_distance": float(distance[ended].mean()),
                       "success": float((distance[ended] < 0.2).mean())}
        self.history = np.roll(self.history, -1, axis=1)
        self.history[:, -1] = self._proprio()
        if len(ended):
            self._reset_envs(ended)
        infos = {"time_outs": time_outs, "episode": episode,
                 "log": {"mean_distance": float(distance.mean())}}
        return self._observations(), rewards.astype(np.float32), dones, infos

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state, "p": self.p.copy(), "v": self.v.copy(),
                "g": self.g.copy(), "k": self.k.copy(), "t": self.t.copy(),
                "last_action": self.last_action.copy(), "history": self.history.copy()}

    def load_state_dict(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]
        for name in ("p", "v", "g", "k", "t", "last_action", "history"):
            setattr(self, name, np.array(state[name]))


def toy_teacher_config(env_cfg: ToyEnvConfig, *, seed: int = 1, hidden: int = 64,
                       num_steps_per_env: int = 24, adaptation_update_every: int = 5,
                       use_estimated_priv: bool = False, save_every: int = 50
                       ) -> TeacherTrainConfig:
    """A small teacher config matching the toy env's groups (ROA iff it has factors, the
    estimator iff it has a history)."""
    has_history = env_cfg.history_length > 0
    roa = env_cfg.with_factors and has_history
    off = lambda: EncoderConfig(enabled=False)  # noqa: E731
    scan = (EncoderConfig(group="scan", hidden=[32], latent=8, output_activation="tanh")
            if env_cfg.perception_grid > 0 else off())
    factors = (EncoderConfig(group="factors", hidden=[16], latent=4, output_activation="elu")
               if env_cfg.with_factors else off())
    critic = ["proprio", "priv"] + (["factors"] if env_cfg.with_factors else [])
    policy = PolicyConfig(scan_encoder=scan, apex_encoder=off(), factor_encoder=factors,
                          critic_groups=critic, actor_hidden=[hidden, hidden],
                          critic_hidden=[hidden, hidden])
    h = max(env_cfg.history_length, 1)
    adaptation = AdaptationConfig(history_length=h, step_hidden=8, conv_channels=[8],
                                  conv_kernels=[min(2, h)], conv_strides=[1])
    ppo = PPOConfig(num_steps_per_env=num_steps_per_env, use_estimated_priv=use_estimated_priv,
                    roa=RoaConfig(enabled=roa, adaptation_update_every=adaptation_update_every,
                                  reg_coef_schedule=[0.0, 0.1, 0.0, 10.0]))
    return TeacherTrainConfig(
        runner=RunnerConfig(seed=seed, save_every=save_every, tensorboard=False),
        policy=policy, estimator=EstimatorConfig(enabled=has_history, hidden=[32]),
        adaptation=adaptation, ppo=ppo)
