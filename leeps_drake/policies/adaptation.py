"""Adaptation module phi: proprioceptive history -> z_hat, the estimate of the latent z_t.

ROA (anchor_facts 8c) trains phi to match the factor encoder's z_t = mu(e_t), so that a policy
without access to e_t can act on z_hat. The "conv" design is EP's history encoder (8b): a per-step
linear projection of each frame, a Conv1d stack over time, then a linear layer to the latent, all
ELU. The "mlp" design flattens the history into an MLP.
"""

from collections.abc import Mapping
from dataclasses import dataclass, field

import torch
from torch import nn

from leeps_drake.policies.encoders import group_size, make_activation, mlp


@dataclass
class AdaptationConfig:
    """History encoder sizes. The output size is the factor encoder's latent size."""

    input_group: str = "history"  # (N, history_length * frame) stacked frames, oldest first
    history_length: int = 10  # H, frames in the history group
    kind: str = "conv"  # "conv" (EP) or "mlp"
    step_hidden: int = 30  # conv: per-frame linear projection width (EP: 53 -> 30)
    conv_channels: list[int] = field(default_factory=lambda: [20, 10])  # EP
    conv_kernels: list[int] = field(default_factory=lambda: [4, 2])  # [frames]
    conv_strides: list[int] = field(default_factory=lambda: [2, 1])  # [frames]
    mlp_hidden: list[int] = field(default_factory=lambda: [256, 128])  # mlp kind only
    activation: str = "elu"
    output_activation: str = "elu"  # match the factor encoder's output (EP: ELU); "identity"


class AdaptationModule(nn.Module):
    """obs[input_group] (N, H * frame) -> z_hat (N, latent_size)."""

    def __init__(self, obs_sizes: Mapping[str, int], latent_size: int, cfg: AdaptationConfig):
        super().__init__()
        self.cfg = cfg
        in_size = group_size(obs_sizes, cfg.input_group, "adaptation module")
        if in_size % cfg.history_length:
            raise ValueError(f"group {cfg.input_group!r} has {in_size} values, not a multiple "
                             f"of history_length={cfg.history_length}")
        self.frame_size = in_size // cfg.history_length
        frame = obs_sizes.get("proprio")
        if cfg.input_group == "history" and frame and in_size % frame == 0 and \
                self.frame_size != frame:
            # The env stacks proprio frames: another H would cut its frames apart silently.
            raise ValueError(f"adaptation.history_length {cfg.history_length} does not match "
                             f"the env's history of {in_size // frame} proprio frames "
                             f"(env.history_length)")
        self.latent_size = latent_size
        if cfg.kind == "mlp":
            self.net = mlp(in_size, cfg.mlp_hidden, latent_size, cfg.activation,
                           cfg.output_activation)
        elif cfg.kind == "conv":
            self.step = nn.Sequential(nn.Linear(self.frame_size, cfg.step_hidden),
                                      make_activation(cfg.activation))
            if not len(cfg.conv_channels) == len(cfg.conv_kernels) == len(cfg.conv_strides):
                raise ValueError("conv_channels, conv_kernels and conv_strides differ in length")
            layers: list[nn.Module] = []
            channels, length = cfg.step_hidden, cfg.history_length
            for out_ch, k, s in zip(cfg.conv_channels, cfg.conv_kernels, cfg.conv_strides):
                layers += [nn.Conv1d(channels, out_ch, k, stride=s),
                           make_activation(cfg.activation)]
                channels, length = out_ch, (length - k) // s + 1
                if length < 1:
                    raise ValueError(f"the conv stack is too deep for history_length="
                                     f"{cfg.history_length}")
            self.conv = nn.Sequential(*layers)
            head: list[nn.Module] = [nn.Linear(channels * length, latent_size)]
            if cfg.output_activation != "identity":
                head.append(make_activation(cfg.output_activation))
            self.head = nn.Sequential(*head)
        else:
            raise ValueError(f"unknown adaptation kind {cfg.kind!r}; known: ['conv', 'mlp']")

    def forward(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        history = obs[self.cfg.input_group]
        if self.cfg.kind == "mlp":
            return self.net(history)
        frames = history.reshape(-1, self.cfg.history_length, self.frame_size)
        x = self.step(frames).transpose(1, 2)  # (N, step_hidden, H): Conv1d wants channels first
        return self.head(self.conv(x).flatten(1))
