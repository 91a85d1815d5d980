"""The deployable student: acts from proprioception, its history and the depth image only.

a_t = actor'([x_t, x_hat^p_t], [y_hat_t, h_hat_t], z_hat_t) where
* actor' starts as a copy of the teacher's actor (EP, anchor_facts 8d);
* [y_hat_t, h_hat_t] comes from the recurrent depth backbone, replacing the scan and apex latents;
* x_hat^p_t = estimator(history) replaces the privileged state;
* z_hat_t = adaptation(history) replaces the environment latent.
The input layout is the teacher's (`compose_actor_input`), so the copied weights line up.
"""

import copy
from collections.abc import Mapping

import torch
from torch import nn

from leeps_drake.policies.actor_critic import TeacherActorCritic, compose_actor_input
from leeps_drake.policies.adaptation import AdaptationModule
from leeps_drake.policies.depth_backbone import DepthBackbone, DepthBackboneConfig
from leeps_drake.policies.estimator import Estimator

Obs = Mapping[str, torch.Tensor]


class StudentPolicy(nn.Module):
    """Deterministic recurrent policy; copies (does not share) the teacher's trained parts."""

    def __init__(self, teacher: TeacherActorCritic, obs_sizes: Mapping[str, int],
                 depth_cfg: DepthBackboneConfig, *, adaptation: AdaptationModule | None = None,
                 estimator: Estimator | None = None):
        super().__init__()
        self.state_groups = list(teacher.state_groups)
        self.priv_group = teacher.priv_group
        latent_sizes = teacher.latent_sizes()
        perception_size = latent_sizes.get("y", 0) + latent_sizes.get("h", 0)
        if perception_size == 0:
            raise ValueError("the teacher has no scan or apex latent for the depth backbone "
                             "to replace")
        if "z" in latent_sizes and adaptation is None:
            raise ValueError("the teacher reads a factor latent z_t: the student needs an "
                             "adaptation module")
        if self.priv_group is not None and (
                estimator is None or estimator.cfg.target_group != self.priv_group):
            raise ValueError(f"the teacher reads {self.priv_group!r}: the student needs an "
                             "estimator of it")
        self.actor = copy.deepcopy(teacher.actor)
        self.depth_backbone = DepthBackbone(obs_sizes, perception_size, depth_cfg)
        self.adaptation = copy.deepcopy(adaptation) if "z" in latent_sizes else None
        self.estimator = copy.deepcopy(estimator) if self.priv_group is not None else None

        groups = {g for g in self.state_groups if g != self.priv_group}
        groups |= {depth_cfg.depth_group, depth_cfg.proprio_group}
        if self.adaptation is not None:
            groups.add(self.adaptation.cfg.input_group)
        if self.estimator is not None:
            groups.add(self.estimator.cfg.input_group)
        self.input_groups = sorted(groups)  # what the student reads from the env
        missing = [g for g in self.input_groups if g not in obs_sizes]
        if missing:
            raise ValueError(f"the student needs observation groups {missing}; the env "
                             f"provides {sorted(obs_sizes)}")

    def initial_hidden(self, num_envs: int) -> torch.Tensor:
        return self.depth_backbone.initial_hidden(num_envs)

    def _act_from_perception(self, obs: Obs, perception: torch.Tensor) -> torch.Tensor:
        """Actions from non-recurrent inputs (N, .) and the backbone's latent (N, y + h)."""
        priv = self.estimator(obs) if self.estimator is not None else None
        latents = [perception]
        if self.adaptation is not None:
            latents.append(self.adaptation(obs))
        return self.actor(compose_actor_input(obs, self.state_groups, self.priv_group, priv,
                                              latents))

    def forward(self, obs: Obs, hidden: torch.Tensor, image_latent: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """One control step: (actions (N, A), next hidden (1, N, gru_hidden)). image_latent:
        the depth CNN's output on obs' frames when the caller has it (depth_backbone.HeldFrames).
        """
        perception, hidden = self.depth_backbone(obs, hidden, image_latent)
        return self._act_from_perception(obs, perception), hidden

    def forward_sequence(self, obs_seq: Obs, hidden: torch.Tensor, dones: torch.Tensor
                         ) -> tuple[torch.Tensor, torch.Tensor]:
        """A window of T steps (T, N, ...) -> actions (T, N, A), final hidden; BPTT-able.

        dones (T, N): episode ended at step t, so the GRU state is zeroed before step t + 1.
        """
        perception, hidden = self.depth_backbone.forward_sequence(obs_seq, hidden, dones)
        steps, n = perception.shape[:2]
        flat = {g: obs_seq[g].reshape(steps * n, -1) for g in self.input_groups}
        actions = self._act_from_perception(flat, perception.reshape(steps * n, -1))
        return actions.reshape(steps, n, -1), hidden
