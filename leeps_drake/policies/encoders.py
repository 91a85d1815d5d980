"""MLP building block and the three teacher encoders of the LEEPS paper (Sec. II-A).

* scan encoder:      terrain scan dots m_t  -> terrain scan latent y_t
* apex encoder:      apex scan dots n_t     -> apex scan latent h_t
* factor encoder:    environment factors e_t -> environment latent z_t (ROA's mu)

Default sizes follow extreme-parkour (anchor_facts 8b): scan 132 -> 128 -> 64 -> 32 with tanh on
the latent, privileged encoder 29 -> 64 -> 20. The apex encoder has no anchor; it is a smaller copy
of the scan encoder because the apex grids are much coarser (33 dots: 27 ahead, 6 behind).
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import torch
from torch import nn

_ACTIVATIONS = {
    "elu": nn.ELU,
    "relu": nn.ReLU,
    "leaky_relu": nn.LeakyReLU,
    "tanh": nn.Tanh,
    "sigmoid": nn.Sigmoid,
    "identity": nn.Identity,
}


def make_activation(name: str) -> nn.Module:
    """A fresh activation module from its name; an unknown name lists the known ones."""
    try:
        return _ACTIVATIONS[name]()
    except KeyError:
        raise ValueError(f"unknown activation {name!r}; known: {sorted(_ACTIVATIONS)}") from None


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int, activation: str = "elu",
        output_activation: str | None = None) -> nn.Sequential:
    """Linear layers in_dim -> hidden... -> out_dim, `activation` between them.

    `output_activation` (None or "identity" = linear output) follows the last layer.
    """
    layers: list[nn.Module] = []
    dims = [in_dim, *hidden]
    for d_in, d_out in zip(dims[:-1], dims[1:]):
        layers += [nn.Linear(d_in, d_out), make_activation(activation)]
    layers.append(nn.Linear(dims[-1], out_dim))
    if output_activation not in (None, "identity"):
        layers.append(make_activation(output_activation))
    return nn.Sequential(*layers)


def group_size(obs_sizes: Mapping[str, int], group: str, who: str) -> int:
    """Size of observation group `group`, with an error naming `who` wanted it."""
    if group not in obs_sizes:
        raise ValueError(f"{who} needs observation group {group!r}; the env provides "
                         f"{sorted(obs_sizes)}")
    return int(obs_sizes[group])


@dataclass
class EncoderConfig:
    """An observation-group encoder: MLP from one group to a latent."""

    enabled: bool = True  # False: the actor reads no such latent
    group: str = "scan"  # observation group it reads
    hidden: list[int] = field(default_factory=lambda: [128, 64])  # hidden layer widths
    latent: int = 32  # latent size (y_t, h_t or z_t)
    output_activation: str = "tanh"  # on the latent; "identity" = linear


def scan_encoder_config() -> EncoderConfig:
    """m_t -> y_t, EP's scan encoder sizes (132 -> 128 -> 64 -> 32, tanh)."""
    return EncoderConfig(group="scan", hidden=[128, 64], latent=32, output_activation="tanh")


def apex_encoder_config() -> EncoderConfig:
    """n_t -> h_t; no anchor: a smaller scan encoder for the coarse apex grid."""
    return EncoderConfig(group="apex", hidden=[64], latent=16, output_activation="tanh")


def factor_encoder_config() -> EncoderConfig:
    """e_t -> z_t, EP's privileged encoder (29 -> 64 -> 20, ELU on every layer)."""
    return EncoderConfig(group="factors", hidden=[64], latent=20, output_activation="elu")


class GroupEncoder(nn.Module):
    """MLP encoder of one observation group, obs[group] (N, size) -> latent (N, cfg.latent)."""

    def __init__(self, obs_sizes: Mapping[str, int], cfg: EncoderConfig, *,
                 activation: str = "elu"):
        super().__init__()
        if not cfg.enabled:
            raise ValueError(f"the encoder of group {cfg.group!r} is disabled")
        self.group = cfg.group
        self.latent_size = cfg.latent
        self.net = mlp(group_size(obs_sizes, cfg.group, "encoder"), cfg.hidden, cfg.latent,
                       activation, cfg.output_activation)

    def forward(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return self.net(obs[self.group])
