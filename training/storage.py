"""Rollout storage for dict observations, GAE with time-out bootstrapping, minibatches.

As in rsl_rl: a rollout is T steps of N envs, time-outs are bootstrapped by adding
gamma * V(s_t) to the reward of the step that timed out (the env auto-resets, so V(s_{t+1}) of
the cut episode is not available; V(s_t) is the standard approximation), then GAE runs with the
done mask cutting every episode boundary.
"""
from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import NamedTuple

import torch


def bootstrap_time_outs(rewards: torch.Tensor, values: torch.Tensor, time_outs: torch.Tensor,
                        gamma: float) -> torch.Tensor:
    """r_t + gamma * V(s_t) where the episode timed out, r_t elsewhere; all (N,)."""
    return rewards + gamma * values * time_outs.to(values.dtype)


def compute_gae(rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor,
                last_values: torch.Tensor, gamma: float, lam: float
                ) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalized advantage estimation over a (T, N) rollout.

    delta_t = r_t + gamma * (1 - d_t) * V_{t+1} - V_t,
    A_t = delta_t + gamma * lam * (1 - d_t) * A_{t+1},
    with V_T = last_values (N,). Returns (returns = A + V, advantages), both (T, N).
    """
    steps = rewards.shape[0]
    advantages = torch.zeros_like(values)
    next_advantage = torch.zeros_like(last_values)
    next_values = last_values
    for t in reversed(range(steps)):
        not_done = 1.0 - dones[t].to(values.dtype)
        delta = rewards[t] + gamma * not_done * next_values - values[t]
        next_advantage = delta + gamma * lam * not_done * next_advantage
        advantages[t] = next_advantage
        next_values = values[t]
    return advantages + values, advantages


class MiniBatch(NamedTuple):
    obs: dict[str, torch.Tensor]  # (B, size) per group, normalized
    actions: torch.Tensor  # (B, A)
    old_log_prob: torch.Tensor  # (B,)
    old_values: torch.Tensor  # (B,)
    returns: torch.Tensor  # (B,)
    advantages: torch.Tensor  # (B,)
    old_mean: torch.Tensor  # (B, A)
    old_std: torch.Tensor  # (B, A)
    overrides: dict[str, torch.Tensor]  # actor inputs used in the rollout ("priv", "z"), (B, size)
    extras: dict[str, torch.Tensor]  # per-sample tensors handed to mini_batches, (B, ...)


class RolloutStorage:
    """Preallocated (T, N, ...) buffers, written one step at a time by `add`.

    `override_sizes` names extra actor inputs that the rollout may have used in place of the
    true ones (the estimated "priv" and the adapted latent "z"); only those written since the
    last `clear` are handed to the update, so PPO evaluates the actor on exactly the inputs it
    acted on.
    """

    def __init__(self, num_envs: int, num_steps: int, obs_sizes: Mapping[str, int],
                 num_actions: int, override_sizes: Mapping[str, int] | None = None):
        self.num_envs, self.num_steps = num_envs, num_steps
        shape = (num_steps, num_envs)
        self.obs = {g: torch.zeros(*shape, int(n)) for g, n in obs_sizes.items()}
        self.overrides = {k: torch.zeros(*shape, int(n))
                          for k, n in (override_sizes or {}).items()}
        self.actions = torch.zeros(*shape, num_actions)
        self.log_probs = torch.zeros(shape)
        self.values = torch.zeros(shape)
        self.rewards = torch.zeros(shape)
        self.dones = torch.zeros(shape, dtype=torch.bool)
        self.means = torch.zeros(*shape, num_actions)
        self.stds = torch.zeros(*shape, num_actions)
        self.returns = torch.zeros(shape)
        self.advantages = torch.zeros(shape)
        self.step = 0
        self.active_overrides: set[str] = set()

    def clear(self) -> None:
        self.step = 0
        self.active_overrides.clear()

    def add(self, obs: Mapping[str, torch.Tensor], actions: torch.Tensor, log_prob: torch.Tensor,
            values: torch.Tensor, mean: torch.Tensor, std: torch.Tensor, rewards: torch.Tensor,
            dones: torch.Tensor, overrides: Mapping[str, torch.Tensor] | None = None) -> None:
        """Store one step; `rewards` already hold the time-out bootstrap."""
        if self.step >= self.num_steps:
            raise RuntimeError("rollout storage is full; call clear() first")
        t = self.step
        for g, buf in self.obs.items():
            buf[t].copy_(obs[g])
        for k, value in (overrides or {}).items():
            self.overrides[k][t].copy_(value)
            self.active_overrides.add(k)
        self.actions[t].copy_(actions)
        self.log_probs[t].copy_(log_prob)
        self.values[t].copy_(values)
        self.means[t].copy_(mean)
        self.stds[t].copy_(std)
        self.rewards[t].copy_(rewards)
        self.dones[t].copy_(dones)
        self.step += 1

    def compute_returns(self, last_values: torch.Tensor, gamma: float, lam: float) -> None:
        self.returns, self.advantages = compute_gae(self.rewards, self.values, self.dones,
                                                    last_values, gamma, lam)

    def flat_obs(self) -> dict[str, torch.Tensor]:
        """The rollout's observations as (T * N, size) views, in mini_batches' sample order."""
        total = self.num_steps * self.num_envs
        return {g: b.reshape(total, *b.shape[2:]) for g, b in self.obs.items()}

    def mini_batches(self, num_mini_batches: int, num_epochs: int,
                     extras: Mapping[str, torch.Tensor] | None = None) -> Iterator[MiniBatch]:
        """num_epochs passes over the rollout, each in num_mini_batches random minibatches.

        extras: (T * N, ...) tensors in flat_obs() order (say, something computed once from the
        whole rollout), sliced with each minibatch. The permutation comes from torch's global
        RNG, which the runner seeds and checkpoints.
        """
        total = self.num_steps * self.num_envs
        size = total // num_mini_batches
        flat = lambda x: x.reshape(total, *x.shape[2:])  # noqa: E731
        obs = {g: flat(b) for g, b in self.obs.items()}
        overrides = {k: flat(self.overrides[k]) for k in sorted(self.active_overrides)}
        fields = [flat(x) for x in (self.actions, self.log_probs, self.values, self.returns,
                                    self.advantages, self.means, self.stds)]
        for _ in range(num_epochs):
            perm = torch.randperm(total)
            for i in range(num_mini_batches):
                idx = perm[i * size:(i + 1) * size]
                actions, log_p, values, returns, adv, mean, std = (f[idx] for f in fields)
                yield MiniBatch({g: b[idx] for g, b in obs.items()}, actions, log_p, values,
                                returns, adv, mean, std,
                                {k: b[idx] for k, b in overrides.items()},
                                {k: b[idx] for k, b in (extras or {}).items()})
