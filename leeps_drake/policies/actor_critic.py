"""The LEEPS teacher: a Gaussian actor a_t = MLP(s_t, y_t, h_t, z_t) (paper eq. 1) and a critic.

s_t = [x_t, x^p_t] is the full robot state (proprioception and privileged state), y_t, h_t and z_t
are the scan, apex and environment latents of `encoders.py`. The critic reads the raw groups in
`PolicyConfig.critic_groups` (the asymmetric critic sees everything, unencoded, as EP's does).

For ROA (anchor_facts 8c) and for EP's `train_with_estimated_states`, every actor entry point takes
optional `priv` (an estimate of x^p_t that replaces obs[priv_group]) and `z` (an adapted latent
z_hat that replaces the factor encoder's z_t). All inputs are normalized observation groups,
dict name -> float32 tensor (N, size).
"""

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import torch
from torch import nn
from torch.distributions import Normal

from leeps_drake.checks import check_number
from leeps_drake.policies.encoders import (
    EncoderConfig, GroupEncoder, apex_encoder_config, factor_encoder_config, group_size, mlp,
    scan_encoder_config)

Obs = Mapping[str, torch.Tensor]


@dataclass
class PolicyConfig:
    """Teacher actor-critic sizes and which observation groups feed which network."""

    # s_t: groups fed raw to the actor, in this order (paper: proprio x_t, privileged x^p_t).
    state_groups: list[str] = field(default_factory=lambda: ["proprio", "priv"])
    # The member of state_groups that an estimator may replace; if it is not in state_groups,
    # the actor reads no privileged state and no estimator is trained.
    priv_group: str = "priv"
    scan_encoder: EncoderConfig = field(default_factory=scan_encoder_config)  # m_t -> y_t
    apex_encoder: EncoderConfig = field(default_factory=apex_encoder_config)  # n_t -> h_t
    factor_encoder: EncoderConfig = field(default_factory=factor_encoder_config)  # e_t -> z_t
    # Groups the critic reads raw, concatenated in this order.
    critic_groups: list[str] = field(
        default_factory=lambda: ["proprio", "priv", "scan", "apex", "factors"])
    actor_hidden: list[int] = field(default_factory=lambda: [512, 256, 128])  # EP/LG widths
    critic_hidden: list[int] = field(default_factory=lambda: [512, 256, 128])
    activation: str = "elu"
    init_noise_std: float = 1.0  # initial action std [action units] (LG/EP: 1.0)
    # > 0: the action std never falls below this [action units]: the forward pass clamps the
    # learnable log-std to it, and PPO raises log_std back to it after every step (so the std
    # moves freely above the floor); 0: no floor (LG/EP).
    min_noise_std: float = 0.0

    def validate(self):
        for name in ("actor_hidden", "critic_hidden"):
            for width in getattr(self, name):
                check_number(f"policy.{name}", width, low=1, integer=True)
        check_number("policy.init_noise_std", self.init_noise_std, low=0.0, low_open=True)
        check_number("policy.min_noise_std", self.min_noise_std, low=0.0)


class Evaluation(NamedTuple):
    """What PPO needs from the current policy on stored (obs, actions)."""

    log_prob: torch.Tensor  # (N,) sum over action dims
    entropy: torch.Tensor  # (N,) sum over action dims
    value: torch.Tensor  # (N,)
    mean: torch.Tensor  # (N, A)
    std: torch.Tensor  # (N, A)


def compose_actor_input(obs: Obs, state_groups: Sequence[str], priv_group: str | None,
                        priv: torch.Tensor | None, latents: Sequence[torch.Tensor]) -> torch.Tensor:
    """[s_t, latents...] with obs[priv_group] replaced by `priv` when given.

    The teacher and the student share this layout, so the student's actor copy sees the same
    input order as the teacher's actor.
    """
    parts = []
    for name in state_groups:
        parts.append(priv if (name == priv_group and priv is not None) else obs[name])
    return torch.cat([*parts, *latents], dim=-1)


class TeacherActorCritic(nn.Module):
    """Gaussian policy with learnable state-independent log-std, and a value function."""

    def __init__(self, obs_sizes: Mapping[str, int], num_actions: int, cfg: PolicyConfig):
        super().__init__()
        self.cfg = cfg
        self.num_actions = num_actions
        self.state_groups = list(cfg.state_groups)
        # None when the actor reads no privileged state.
        self.priv_group = cfg.priv_group if cfg.priv_group in self.state_groups else None
        state_size = sum(group_size(obs_sizes, g, "actor") for g in self.state_groups)

        def encoder(enc_cfg: EncoderConfig) -> GroupEncoder | None:
            if not enc_cfg.enabled:
                return None
            return GroupEncoder(obs_sizes, enc_cfg, activation=cfg.activation)

        self.scan_encoder = encoder(cfg.scan_encoder)
        self.apex_encoder = encoder(cfg.apex_encoder)
        self.factor_encoder = encoder(cfg.factor_encoder)
        self.actor_input_size = state_size + sum(self.latent_sizes().values())
        self.actor = mlp(self.actor_input_size, cfg.actor_hidden, num_actions, cfg.activation)

        self.critic_groups = list(cfg.critic_groups)
        critic_size = sum(group_size(obs_sizes, g, "critic") for g in self.critic_groups)
        self.critic = mlp(critic_size, cfg.critic_hidden, 1, cfg.activation)
        self.log_std = nn.Parameter(torch.full((num_actions,), math.log(cfg.init_noise_std)))
        if cfg.min_noise_std < 0:
            raise ValueError(f"policy.min_noise_std must be >= 0, got {cfg.min_noise_std}")
        self._min_log_std = math.log(cfg.min_noise_std) if cfg.min_noise_std > 0 else None

    # ----------------------------------------------------------------------------- actor inputs
    def latent_sizes(self) -> dict[str, int]:
        """Sizes of the latents the actor reads, in actor-input order ("y", "h", "z")."""
        sizes = {}
        for key, enc in (("y", self.scan_encoder), ("h", self.apex_encoder),
                         ("z", self.factor_encoder)):
            if enc is not None:
                sizes[key] = enc.latent_size
        return sizes

    def input_groups(self) -> list[str]:
        """The observation groups the actor reads: s_t's, then the encoders' (unique)."""
        groups = list(self.state_groups)
        for enc in (self.scan_encoder, self.apex_encoder, self.factor_encoder):
            if enc is not None and enc.group not in groups:
                groups.append(enc.group)
        return groups

    def encode_factors(self, obs: Obs) -> torch.Tensor:
        """z_t = mu(e_t), the environment latent that ROA regularizes."""
        if self.factor_encoder is None:
            raise ValueError("this policy has no factor encoder (factor_encoder.enabled is off)")
        return self.factor_encoder(obs)

    def encode_perception(self, obs: Obs) -> torch.Tensor:
        """[y_t, h_t] from the scan and apex groups: the latent the depth student must replace."""
        parts = [enc(obs) for enc in (self.scan_encoder, self.apex_encoder) if enc is not None]
        if not parts:
            raise ValueError("this policy has neither a scan nor an apex encoder")
        return torch.cat(parts, dim=-1)

    def actor_input(self, obs: Obs, priv: torch.Tensor | None = None,
                    z: torch.Tensor | None = None) -> torch.Tensor:
        """[s_t, y_t, h_t, z_t] (eq. 1), using the estimate `priv` and the adapted `z` if given."""
        latents = [enc(obs) for enc in (self.scan_encoder, self.apex_encoder) if enc is not None]
        if self.factor_encoder is not None:
            latents.append(self.factor_encoder(obs) if z is None else z)
        return compose_actor_input(obs, self.state_groups, self.priv_group, priv, latents)

    # ------------------------------------------------------------------------------- policy API
    def action_std(self) -> torch.Tensor:
        """(A,) the action std: exp(log_std), at least min_noise_std."""
        if self._min_log_std is None:
            return self.log_std.exp()
        return self.log_std.clamp(min=self._min_log_std).exp()

    @torch.no_grad()
    def floor_log_std_(self) -> None:
        """Raise log_std to the floor in place (after an optimizer step), so the std can
        move freely above min_noise_std and never sits frozen below it."""
        if self._min_log_std is not None:
            self.log_std.clamp_(min=self._min_log_std)

    def distribution(self, obs: Obs, priv: torch.Tensor | None = None,
                     z: torch.Tensor | None = None) -> Normal:
        mean = self.actor(self.actor_input(obs, priv, z))
        std = self.action_std().expand_as(mean)
        return Normal(mean, std, validate_args=False)

    def act(self, obs: Obs, priv: torch.Tensor | None = None, z: torch.Tensor | None = None
            ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sample a_t ~ pi(.|obs): (actions (N, A), log_prob (N,), mean (N, A), std (N, A))."""
        dist = self.distribution(obs, priv, z)
        actions = dist.sample()
        return actions, dist.log_prob(actions).sum(-1), dist.mean, dist.stddev

    def act_inference(self, obs: Obs, priv: torch.Tensor | None = None,
                      z: torch.Tensor | None = None) -> torch.Tensor:
        """The deterministic action (the Gaussian mean), (N, A)."""
        return self.actor(self.actor_input(obs, priv, z))

    def value(self, obs: Obs) -> torch.Tensor:
        """V(s), (N,)."""
        return self.critic(torch.cat([obs[g] for g in self.critic_groups], dim=-1)).squeeze(-1)

    def evaluate(self, obs: Obs, actions: torch.Tensor, priv: torch.Tensor | None = None,
                 z: torch.Tensor | None = None) -> Evaluation:
        """Log-probability and entropy of `actions` under the current policy, and V(s)."""
        dist = self.distribution(obs, priv, z)
        return Evaluation(log_prob=dist.log_prob(actions).sum(-1),
                          entropy=dist.entropy().sum(-1), value=self.value(obs),
                          mean=dist.mean, std=dist.stddev)
