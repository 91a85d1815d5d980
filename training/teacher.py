"""Build the teacher's modules from configs, and load a trained teacher from a checkpoint."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from leeps_drake.policies.actor_critic import PolicyConfig, TeacherActorCritic
from leeps_drake.policies.adaptation import AdaptationConfig, AdaptationModule
from leeps_drake.policies.estimator import Estimator, EstimatorConfig
from training.checkpoint import dataclass_from_dict, load_checkpoint
from training.normalizer import ObservationNormalizer
from training.train_config import TeacherTrainConfig


def build_teacher(obs_sizes: Mapping[str, int], num_actions: int, policy: PolicyConfig,
                  estimator: EstimatorConfig, adaptation: AdaptationConfig, use_adaptation: bool
                  ) -> tuple[TeacherActorCritic, Estimator | None, AdaptationModule | None]:
    """The actor-critic, its estimator (if enabled and the policy has a priv_group) and its
    adaptation module (if ROA is on; its latent is the factor encoder's)."""
    actor_critic = TeacherActorCritic(obs_sizes, num_actions, policy)
    est = None
    if estimator.enabled and actor_critic.priv_group is not None:
        if estimator.target_group != actor_critic.priv_group:
            raise ValueError(f"the estimator predicts {estimator.target_group!r} but the actor's "
                             f"priv_group is {actor_critic.priv_group!r}")
        est = Estimator(obs_sizes, estimator)
    adapt = None
    if use_adaptation:
        if actor_critic.factor_encoder is None:
            raise ValueError("ROA needs the policy's factor encoder (factor_encoder.enabled)")
        adapt = AdaptationModule(obs_sizes, actor_critic.factor_encoder.latent_size, adaptation)
    return actor_critic, est, adapt


def required_groups(actor_critic: TeacherActorCritic, estimator: Estimator | None,
                    adaptation: AdaptationModule | None) -> list[str]:
    """Observation groups the teacher's modules read, sorted."""
    groups = set(actor_critic.state_groups) | set(actor_critic.critic_groups)
    for enc in (actor_critic.scan_encoder, actor_critic.apex_encoder, actor_critic.factor_encoder):
        if enc is not None:
            groups.add(enc.group)
    if estimator is not None:
        groups |= {estimator.cfg.input_group, estimator.cfg.target_group}
    if adaptation is not None:
        groups.add(adaptation.cfg.input_group)
    return sorted(groups)


@dataclass
class Teacher:
    """A trained teacher, for evaluation, `simulate` and DAgger labels."""

    actor_critic: TeacherActorCritic
    estimator: Estimator | None
    adaptation: AdaptationModule | None
    normalizer: ObservationNormalizer | None
    config: TeacherTrainConfig
    obs_sizes: dict[str, int]
    num_actions: int

    def normalize(self, obs: Mapping[str, np.ndarray]) -> dict[str, torch.Tensor]:
        """Raw env groups -> normalized tensors (statistics frozen)."""
        if self.normalizer is not None:
            obs = self.normalizer.normalize(obs)  # groups without statistics pass through
        return {g: torch.as_tensor(x, dtype=torch.float32) for g, x in obs.items()}

    @torch.no_grad()
    def act(self, obs: Mapping[str, torch.Tensor], *, estimated_priv: bool = True,
            adapted_latent: bool = True) -> torch.Tensor:
        """Deterministic action on normalized obs, optionally with the estimator's x^p_t and the
        adaptation module's z_hat (how the teacher labels DAgger data, EP-style)."""
        priv = self.estimator(obs) if estimated_priv and self.estimator is not None else None
        z = self.adaptation(obs) if adapted_latent and self.adaptation is not None else None
        return self.actor_critic.act_inference(obs, priv=priv, z=z)

    def act_on_env(self, raw_obs: Mapping[str, np.ndarray],
                   noise: torch.Generator | None = None) -> torch.Tensor:
        """The actor's action on raw env observations with the true x^p_t and z_t (as a
        training rollout acts unless ppo.use_estimated_priv, or on ROA's iterations that act on
        the adapted latent); with `noise`, plus the policy's Gaussian noise drawn from it."""
        a = self.act(self.normalize({g: raw_obs[g] for g in self.obs_sizes}),
                     estimated_priv=False, adapted_latent=False)
        if noise is not None:
            a = a + self.actor_critic.action_std().detach() * torch.randn(a.shape,
                                                                          generator=noise)
        return a


def load_teacher(path: str | Path) -> Teacher:
    """Rebuild a teacher from its checkpoint alone (config and obs sizes are embedded)."""
    payload = load_checkpoint(path, "teacher")
    cfg = dataclass_from_dict(TeacherTrainConfig, payload["config"])
    obs_sizes, num_actions = dict(payload["obs_sizes"]), int(payload["num_actions"])
    actor_critic, estimator, adaptation = build_teacher(
        obs_sizes, num_actions, cfg.policy, cfg.estimator, cfg.adaptation, cfg.ppo.roa.enabled)
    model = payload["model"]
    actor_critic.load_state_dict(model["actor_critic"])
    if estimator is not None:
        estimator.load_state_dict(model["estimator"])
    if adaptation is not None:
        adaptation.load_state_dict(model["adaptation"])
    normalizer = None
    if payload["normalizer"] is not None:
        groups = required_groups(actor_critic, estimator, adaptation)
        normalizer = ObservationNormalizer({g: obs_sizes[g] for g in groups})
        normalizer.load_state_dict(payload["normalizer"])
    for module in (actor_critic, estimator, adaptation):
        if module is not None:
            module.eval()
    return Teacher(actor_critic, estimator, adaptation, normalizer, cfg, obs_sizes, num_actions)
