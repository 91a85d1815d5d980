"""Estimation module: proprioceptive history -> privileged state x^p_t (e.g. base velocity).

The LEEPS paper trains "the estimation module" with ROA but gives no design; EP's estimator
(anchor_facts 8b: MLP 53 -> 128 -> 64 -> 9, MSE, lr 1e-4) is the model. EP feeds it the current
proprio only; here the input group is configurable and defaults to the history, which holds the
information a velocity estimate needs.
"""

from collections.abc import Mapping
from dataclasses import dataclass, field

import torch
from torch import nn

from leeps_drake.policies.encoders import group_size, mlp


@dataclass
class EstimatorConfig:
    """MLP regressor from one observation group to another."""

    enabled: bool = True  # train one with the teacher (needs policy.priv_group)
    input_group: str = "history"  # what it reads (EP: "proprio")
    target_group: str = "priv"  # what it predicts; the actor's priv_group
    hidden: list[int] = field(default_factory=lambda: [128, 64])  # EP widths
    activation: str = "elu"


class Estimator(nn.Module):
    """obs[input_group] (N, in) -> estimate of obs[target_group] (N, out)."""

    def __init__(self, obs_sizes: Mapping[str, int], cfg: EstimatorConfig):
        super().__init__()
        self.cfg = cfg
        in_size = group_size(obs_sizes, cfg.input_group, "estimator")
        out_size = group_size(obs_sizes, cfg.target_group, "estimator")
        self.output_size = out_size
        self.net = mlp(in_size, cfg.hidden, out_size, cfg.activation)

    def forward(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return self.net(obs[self.cfg.input_group])

    def loss(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Mean squared error against the true (normalized) target group."""
        return (self(obs) - obs[self.cfg.target_group]).pow(2).mean()
