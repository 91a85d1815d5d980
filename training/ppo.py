"""PPO for the teacher, with ROA (regularized online adaptation) and the estimator's MSE update.

The PPO part is rsl_rl v1's: clipped surrogate, clipped value loss, entropy bonus, adaptive-KL
learning rate, gradient-norm clipping, epochs of random minibatches. ROA follows EP/DWBC
(anchor_facts 8c):

* the actor-critic loss gets lambda(t) * mean_i ||z_priv,i - sg(z_hist,i)||_2 (a plain L2 norm),
  pulling the factor encoder mu toward what the adaptation module phi can infer;
* every `adaptation_update_every` iterations the rollout acts on z_hist (so phi trains on its own
  state distribution) and phi is then fit to sg(z_priv) with its own Adam optimizer.

The estimator regresses the privileged group from the history with MSE, one step per PPO
minibatch on its own optimizer, as EP does.
"""

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from leeps_drake.checks import check, check_number
from leeps_drake.policies.actor_critic import TeacherActorCritic
from leeps_drake.policies.adaptation import AdaptationModule
from leeps_drake.policies.estimator import Estimator
from training.mirror import ObservationMirror
from training.optim import adam, load_state
from training.storage import RolloutStorage


@dataclass
class RoaConfig:
    """Regularized online adaptation (anchor_facts 8c)."""

    enabled: bool = True  # needs the policy's factor encoder; builds an adaptation module
    # lambda(t) = l0 + (l1 - l0) * clip((t - t_start) / t_len, 0, 1): [l0, l1, t_start, t_len]
    # with t in iterations. EP: [0, 0.1, 2000, 3000]; DWBC: [0, 0.1, 3000, 7000].
    reg_coef_schedule: list[float] = field(default_factory=lambda: [0.0, 0.1, 2000.0, 3000.0])
    adaptation_update_every: int = 20  # [iterations] EP/DWBC dagger_update_freq
    adaptation_learning_rate: float = 1e-3  # Adam; EP uses the PPO learning rate
    adaptation_epochs: int = 5
    adaptation_mini_batches: int = 4

    def validate(self):
        check(isinstance(self.reg_coef_schedule, list) and len(self.reg_coef_schedule) == 4,
              f"ppo.roa.reg_coef_schedule must be [l0, l1, t_start, t_len], got "
              f"{self.reg_coef_schedule!r}")
        for name in ("adaptation_update_every", "adaptation_epochs", "adaptation_mini_batches"):
            check_number(f"ppo.roa.{name}", getattr(self, name), low=1, integer=True)
        check_number("ppo.roa.adaptation_learning_rate", self.adaptation_learning_rate,
                     low=0.0, low_open=True)


@dataclass
class PPOConfig:
    """PPO hyper-parameters; defaults are LG/rsl_rl's (anchor_facts 8a)."""

    num_steps_per_env: int = 24  # rollout length T per iteration [policy steps]
    num_learning_epochs: int = 5  # passes over each rollout
    num_mini_batches: int = 4  # minibatches per pass
    clip_param: float = 0.2  # epsilon of the clipped surrogate and the value clipping
    gamma: float = 0.99  # discount per policy step
    lam: float = 0.95  # GAE lambda
    value_loss_coef: float = 1.0
    use_clipped_value_loss: bool = True
    entropy_coef: float = 0.01
    learning_rate: float = 1e-3  # initial Adam lr (EP: 2e-4)
    schedule: str = "adaptive"  # "adaptive" (KL rule below) or "fixed"
    # With "fixed": [[iteration, rate], ...], the rate from each listed iteration on
    # (learning_rate before the first); empty: learning_rate throughout.
    learning_rate_steps: list[list[float]] = field(default_factory=list)
    desired_kl: float = 0.01  # KL > 2x target: lr / 1.5; KL < target / 2: lr * 1.5
    min_learning_rate: float = 1e-5
    max_learning_rate: float = 1e-2
    max_grad_norm: float = 1.0
    # > 0: add coef * mean_batch sum_j (excess of the mean action beyond the env's action_bounds)^2
    # to the loss (rl_games' bounds loss). A mean beyond the bounds acts like the bound itself,
    # so no noise sample there changes anything and the surrogate has no gradient to bring it
    # back; this term does. Needs an env with action_bounds (interface.BatchedEnv).
    bounds_loss_coef: float = 0.0
    # > 0: add coef * mean over batch and action dims of (mu(mirror(o)) - mirror(sg(mu(o))))^2,
    # rsl_rl's symmetry ("mirror") loss: the mean action in the left-right mirrored state should
    # be the mirrored mean action. Needs an env with a mirror (interface.BatchedEnv).
    mirror_loss_coef: float = 0.0
    # (0, 1]: the mirror loss on this share of each minibatch (its first rows: the minibatches
    # are random, so a random subset), an unbiased estimate of the whole minibatch's at a share of
    # the cost (on the teacher config the mirror loss was 31% of the update's time at 1).
    mirror_loss_fraction: float = 1.0
    normalize_advantages: bool = True  # over the whole rollout (rsl_rl v1)
    estimator_learning_rate: float = 1e-4  # Adam, EP
    # Act on the estimator's x^p_t instead of the true one during rollouts (EP's
    # train_with_estimated_states); PPO evaluates the actor on the same inputs.
    use_estimated_priv: bool = False
    roa: RoaConfig = field(default_factory=RoaConfig)

    def validate(self):
        for name in ("num_steps_per_env", "num_learning_epochs", "num_mini_batches"):
            check_number(f"ppo.{name}", getattr(self, name), low=1, integer=True)
        check_number("ppo.gamma", self.gamma, low=0.0, high=1.0, low_open=True)
        check_number("ppo.lam", self.lam, low=0.0, high=1.0)
        check_number("ppo.clip_param", self.clip_param, low=0.0, low_open=True)
        for name in ("learning_rate", "min_learning_rate", "max_learning_rate", "desired_kl",
                     "max_grad_norm", "estimator_learning_rate"):
            check_number(f"ppo.{name}", getattr(self, name), low=0.0, low_open=True)
        for name in ("value_loss_coef", "entropy_coef", "bounds_loss_coef", "mirror_loss_coef"):
            check_number(f"ppo.{name}", getattr(self, name), low=0.0)
        check_number("ppo.mirror_loss_fraction", self.mirror_loss_fraction, low=0.0, high=1.0,
                     low_open=True)


def adaptive_learning_rate(lr: float, kl: float, desired_kl: float, min_lr: float = 1e-5,
                           max_lr: float = 1e-2) -> float:
    """rsl_rl's rule: lr / 1.5 (>= min_lr) if kl > 2 * desired, lr * 1.5 (<= max_lr) if kl <
    desired / 2, else unchanged."""
    if kl > 2.0 * desired_kl:
        return max(min_lr, lr / 1.5)
    if kl < desired_kl / 2.0:
        return min(max_lr, lr * 1.5)
    return lr


def gaussian_kl(mean_old: torch.Tensor, std_old: torch.Tensor, mean_new: torch.Tensor,
                std_new: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of KL(old || new) between diagonal Gaussians (summed over dims)."""
    kl = (torch.log(std_new / std_old + 1e-5)
          + (std_old.square() + (mean_old - mean_new).square()) / (2.0 * std_new.square()) - 0.5)
    return kl.sum(-1).mean()


def roa_coefficient(iteration: int, schedule: list[float]) -> float:
    """lambda(t) of the linear schedule [l0, l1, t_start, t_len]."""
    l0, l1, t_start, t_len = schedule
    progress = min(max((iteration - t_start) / max(t_len, 1e-9), 0.0), 1.0)
    return l0 + (l1 - l0) * progress


def roa_regularization(z_priv: torch.Tensor, z_hist: torch.Tensor) -> torch.Tensor:
    """mean_i ||z_priv,i - sg(z_hist,i)||_2 (not squared); the gradient flows to z_priv only."""
    return torch.linalg.vector_norm(z_priv - z_hist.detach(), dim=-1).mean()


def env_mirror(env, cfg: PPOConfig):
    """The env's mirror (interface.BatchedEnv.mirror) when the mirror loss is on, else None: an
    env is asked for it only then, so a config without one still trains."""
    return getattr(env, "mirror", None) if cfg.mirror_loss_coef > 0 else None


def bounds_loss(mean: torch.Tensor, bounds: torch.Tensor) -> torch.Tensor:
    """mean over the batch of sum_j (how far mean_j lies outside [bounds[0, j], bounds[1, j]])^2."""
    excess = (mean - bounds[1]).clamp(min=0.0) + (bounds[0] - mean).clamp(min=0.0)
    return excess.square().sum(-1).mean()


class PPO:
    """Owns the optimizers; `act` for rollouts, `update` once per iteration."""

    def __init__(self, actor_critic: TeacherActorCritic, cfg: PPOConfig, *,
                 estimator: Estimator | None = None,
                 adaptation: AdaptationModule | None = None,
                 action_bounds=None, mirror=None, obs_sizes=None):
        self.cfg = cfg
        self.actor_critic = actor_critic
        self.estimator = estimator
        self.adaptation = adaptation
        if cfg.roa.enabled and (adaptation is None or actor_critic.factor_encoder is None):
            raise ValueError("roa.enabled needs a factor encoder in the policy and an adaptation "
                             "module")
        if cfg.use_estimated_priv and (estimator is None or actor_critic.priv_group is None):
            raise ValueError("use_estimated_priv needs an estimator and policy.priv_group")
        if cfg.schedule not in ("adaptive", "fixed"):
            raise ValueError(f"unknown schedule {cfg.schedule!r}; known: ['adaptive', 'fixed']")
        steps = [tuple(e) for e in cfg.learning_rate_steps]
        if (any(len(e) != 2 or e[0] < 0 or not e[1] > 0 for e in steps)
                or [e[0] for e in steps] != sorted(e[0] for e in steps)):
            raise ValueError(f"ppo.learning_rate_steps must be [iteration >= 0, rate > 0] pairs "
                             f"in increasing iteration order; got {cfg.learning_rate_steps}")
        if steps and cfg.schedule != "fixed":
            raise ValueError("ppo.learning_rate_steps needs schedule: fixed")
        if cfg.bounds_loss_coef < 0:
            raise ValueError(f"ppo.bounds_loss_coef must be >= 0, got {cfg.bounds_loss_coef}")
        self.action_bounds = None
        if cfg.bounds_loss_coef > 0:
            if action_bounds is None:
                raise ValueError("ppo.bounds_loss_coef > 0 needs an env with action_bounds "
                                 "(training/interface.py)")
            self.action_bounds = torch.as_tensor(np.asarray(action_bounds), dtype=torch.float32)
            if self.action_bounds.shape != (2, actor_critic.num_actions):
                raise ValueError(f"action_bounds must be (2, {actor_critic.num_actions}), got "
                                 f"{tuple(self.action_bounds.shape)}")
        if cfg.mirror_loss_coef < 0:
            raise ValueError(f"ppo.mirror_loss_coef must be >= 0, got {cfg.mirror_loss_coef}")
        if not 0.0 < cfg.mirror_loss_fraction <= 1.0:
            raise ValueError(f"ppo.mirror_loss_fraction must lie in (0, 1], got "
                             f"{cfg.mirror_loss_fraction}")
        self.mirror = None
        if cfg.mirror_loss_coef > 0:
            if mirror is None or obs_sizes is None:
                raise ValueError("ppo.mirror_loss_coef > 0 needs an env with a mirror "
                                 "(training/interface.py)")
            self.mirror = ObservationMirror(mirror, obs_sizes, actor_critic.input_groups(),
                                            actor_critic.num_actions)
        self.learning_rate = cfg.learning_rate
        self.optimizer = adam(actor_critic.parameters(), cfg.learning_rate)
        self.estimator_optimizer = (adam(estimator.parameters(), cfg.estimator_learning_rate)
                                    if estimator is not None else None)
        self.adaptation_optimizer = (adam(adaptation.parameters(),
                                          cfg.roa.adaptation_learning_rate)
                                     if cfg.roa.enabled else None)

    def override_sizes(self) -> dict[str, int]:
        """Sizes of the actor inputs a rollout may replace, for the storage."""
        sizes = {}
        if self.cfg.use_estimated_priv:
            sizes["priv"] = self.estimator.output_size
        if self.cfg.roa.enabled:
            sizes["z"] = self.adaptation.latent_size
        return sizes

    def uses_adapted_latent(self, iteration: int) -> bool:
        """Whether this iteration's rollout acts on z_hist and ends with an adaptation update."""
        return self.cfg.roa.enabled and iteration % self.cfg.roa.adaptation_update_every == 0

    def act(self, obs: dict[str, torch.Tensor], iteration: int):
        """Rollout step: (actions, log_prob, mean, std, values, overrides used by the actor)."""
        overrides = {}
        if self.cfg.use_estimated_priv:
            overrides["priv"] = self.estimator(obs)
        if self.uses_adapted_latent(iteration):
            overrides["z"] = self.adaptation(obs)
        actions, log_prob, mean, std = self.actor_critic.act(obs, **overrides)
        return actions, log_prob, mean, std, self.actor_critic.value(obs), overrides

    def fixed_rate(self, iteration: int) -> float:
        """The fixed schedule's rate at `iteration` (learning_rate_steps, else learning_rate)."""
        rate = self.cfg.learning_rate
        for start, step_rate in self.cfg.learning_rate_steps:
            if iteration >= start:
                rate = float(step_rate)
        return rate

    def update(self, storage: RolloutStorage, iteration: int) -> dict[str, float]:
        """PPO epochs (+ ROA term, estimator steps); then phi's update when it is due."""
        cfg = self.cfg
        if cfg.schedule == "fixed":
            self.learning_rate = self.fixed_rate(iteration)
            for group in self.optimizer.param_groups:
                group["lr"] = self.learning_rate
        advantages = storage.advantages
        if cfg.normalize_advantages:
            storage.advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        roa_coef = (roa_coefficient(iteration, cfg.roa.reg_coef_schedule)
                    if cfg.roa.enabled else 0.0)
        sums: dict[str, float] = {}
        num_batches = 0
        extras = {}
        if cfg.roa.enabled:
            # phi does not change during the PPO epochs (update_adaptation runs after them):
            # its latent for the whole rollout once, not per minibatch and epoch.
            with torch.no_grad():
                extras["z_hist"] = self.adaptation(storage.flat_obs())
        for batch in storage.mini_batches(cfg.num_mini_batches, cfg.num_learning_epochs,
                                          extras):
            ev = self.actor_critic.evaluate(batch.obs, batch.actions, **batch.overrides)
            with torch.no_grad():
                kl = gaussian_kl(batch.old_mean, batch.old_std, ev.mean, ev.std).item()
            if cfg.schedule == "adaptive" and cfg.desired_kl > 0:
                self.learning_rate = adaptive_learning_rate(
                    self.learning_rate, kl, cfg.desired_kl, cfg.min_learning_rate,
                    cfg.max_learning_rate)
                for group in self.optimizer.param_groups:
                    group["lr"] = self.learning_rate

            ratio = torch.exp(ev.log_prob - batch.old_log_prob)
            surrogate = -batch.advantages * ratio
            surrogate_clipped = -batch.advantages * ratio.clamp(1.0 - cfg.clip_param,
                                                                1.0 + cfg.clip_param)
            surrogate_loss = torch.max(surrogate, surrogate_clipped).mean()
            if cfg.use_clipped_value_loss:
                value_clipped = batch.old_values + (ev.value - batch.old_values).clamp(
                    -cfg.clip_param, cfg.clip_param)
                value_loss = torch.max((ev.value - batch.returns).square(),
                                       (value_clipped - batch.returns).square()).mean()
            else:
                value_loss = (ev.value - batch.returns).square().mean()
            entropy = ev.entropy.mean()
            loss = surrogate_loss + cfg.value_loss_coef * value_loss - cfg.entropy_coef * entropy
            metrics = {"surrogate_loss": surrogate_loss.item(), "value_loss": value_loss.item(),
                       "entropy": entropy.item(), "kl": kl}
            if self.action_bounds is not None:
                bounds = bounds_loss(ev.mean, self.action_bounds)
                loss = loss + cfg.bounds_loss_coef * bounds
                metrics["bounds_loss"] = bounds.item()
            if self.mirror is not None:
                mirrored = self.mirror_loss(batch.obs, None if batch.overrides else ev.mean)
                loss = loss + cfg.mirror_loss_coef * mirrored
                metrics["mirror_loss"] = mirrored.item()
            if cfg.roa.enabled:
                reg = roa_regularization(self.actor_critic.encode_factors(batch.obs),
                                         batch.extras["z_hist"])
                loss = loss + roa_coef * reg
                metrics["roa_reg"] = reg.item()
            self._step(self.optimizer, self.actor_critic, loss)
            self.actor_critic.floor_log_std_()  # a projected step: log_std >= the floor

            if self.estimator is not None:
                estimator_loss = self.estimator.loss(batch.obs)
                self._step(self.estimator_optimizer, self.estimator, estimator_loss)
                metrics["estimator_loss"] = estimator_loss.item()
            for k, v in metrics.items():
                sums[k] = sums.get(k, 0.0) + v
            num_batches += 1

        result = {k: v / num_batches for k, v in sums.items()}
        result["learning_rate"] = self.learning_rate
        result["action_std"] = self.actor_critic.action_std().mean().item()
        if cfg.roa.enabled:
            result["roa_coef"] = roa_coef
        if self.uses_adapted_latent(iteration):
            result["adaptation_loss"] = self.update_adaptation(storage)
        return result

    def mirror_loss_rows(self, minibatch_size: int) -> int:
        """How many rows of a minibatch the mirror loss reads (ppo.mirror_loss_fraction)."""
        return math.ceil(round(self.cfg.mirror_loss_fraction * minibatch_size, 6))

    def mirror_loss(self, obs, mean: torch.Tensor | None = None) -> torch.Tensor:
        """mean (mu(mirror(obs)) - mirror(sg(mu(obs))))^2 over the first mirror_loss_rows rows of
        the minibatch obs; `mean` = mu(obs) if already known.

        Both sides read the actor's own inputs (no estimator or adapted-latent override: the
        mirror of a latent is unknown)."""
        n = self.mirror_loss_rows(len(next(iter(obs.values()))))
        obs = {g: o[:n] for g, o in obs.items()}
        mean = None if mean is None else mean[:n]
        with torch.no_grad():
            target = self.mirror.actions(self.actor_critic.act_inference(obs) if mean is None
                                         else mean)
        mirrored = self.actor_critic.act_inference({**obs, **self.mirror.observations(obs)})
        return (mirrored - target).square().mean()

    def set_normalization(self, normalizer) -> None:
        """The observation normalization of the next rollout (for the mirror loss)."""
        if self.mirror is not None and normalizer is not None:
            self.mirror.set_normalization(*normalizer.affine(), normalizer.clip)

    def update_adaptation(self, storage: RolloutStorage) -> float:
        """Fit phi to sg(z_priv) on this rollout: mean ||sg(z_priv) - z_hist||_2."""
        roa = self.cfg.roa
        total, count = 0.0, 0
        for batch in storage.mini_batches(roa.adaptation_mini_batches, roa.adaptation_epochs):
            with torch.no_grad():
                z_priv = self.actor_critic.encode_factors(batch.obs)
            loss = roa_regularization(self.adaptation(batch.obs), z_priv)
            self._step(self.adaptation_optimizer, self.adaptation, loss)
            total, count = total + loss.item(), count + 1
        return total / count

    def _step(self, optimizer: torch.optim.Optimizer, module: nn.Module, loss: torch.Tensor):
        optimizer.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(module.parameters(), self.cfg.max_grad_norm)
        optimizer.step()

    def state_dict(self) -> dict:
        state = {"learning_rate": self.learning_rate, "optimizer": self.optimizer.state_dict()}
        if self.estimator_optimizer is not None:
            state["estimator_optimizer"] = self.estimator_optimizer.state_dict()
        if self.adaptation_optimizer is not None:
            state["adaptation_optimizer"] = self.adaptation_optimizer.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        """Restores the optimizers and the adapted learning rate (not the config's initial one);
        with a fixed schedule the config's rate applies, so a resume can change it."""
        load_state(self.optimizer, state["optimizer"])
        self.learning_rate = (float(state["learning_rate"]) if self.cfg.schedule == "adaptive"
                              else self.cfg.learning_rate)
        for group in self.optimizer.param_groups:
            group["lr"] = self.learning_rate
        if self.estimator_optimizer is not None:
            load_state(self.estimator_optimizer, state["estimator_optimizer"])
        if self.adaptation_optimizer is not None:
            load_state(self.adaptation_optimizer, state["adaptation_optimizer"])
