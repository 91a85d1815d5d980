"""Recurrent depth backbone of the student: (depth image I_t, proprio x_t) -> [y_hat_t, h_hat_t].

The design is EP's (anchor_facts 8b): a small CNN on the depth frame, an MLP fusing the image
latent with proprioception, a GRU, and a linear tanh head. The output replaces the teacher's scan
and apex latents, so the head's size is the teacher's y_t + h_t size. EP's sizes (channels 32/64,
stride 1, GRU 512) are reachable from the config; the defaults are smaller for CPU training
(strided first convolution, GRU 128).

The depth group is a flat float32 array (N, image_height * image_width), row-major, as the env
delivers it; the backbone reshapes it.

The convolutions hold their weights channels-last and see the images so (NHWC): on CPU oneDNN
runs them and the max-pool faster that way (outputs the same to float rounding). In a BPTT
window the CNN sees each distinct frame once (`forward_sequence`); step by step, `HeldFrames`
reruns it only for the envs whose frame is new. A DAgger update of 120 x 20 steps took
1.43-1.68 s with neither, 1.26-1.33 channels-last, 0.30-0.35 with both (1 thread); a step of
20 envs 3.6-4.2 ms before, 1.7-2.6 channels-last, 0.85-0.99 through HeldFrames
(benchmarks/dagger_update.py, benchmarks/results/dagger_update.txt).
"""

from collections.abc import Mapping
from dataclasses import dataclass, field

import torch
from torch import nn

from leeps_drake.policies.encoders import group_size, make_activation, mlp


@dataclass
class DepthBackboneConfig:
    """Depth CNN + GRU sizes."""

    depth_group: str = "depth"  # (N, image_height * image_width) depth image, row-major
    proprio_group: str = "proprio"  # x_t, fused with the image latent
    image_height: int = 58  # [pixels] (EP: 58 x 87 after cropping)
    image_width: int = 87  # [pixels]
    conv_channels: list[int] = field(default_factory=lambda: [16, 32])  # EP: [32, 64]
    conv_kernels: list[int] = field(default_factory=lambda: [5, 3])  # [pixels], EP
    conv_strides: list[int] = field(default_factory=lambda: [2, 1])  # EP: [1, 1]
    pool_after_first: int = 2  # max-pool size after the first convolution (EP: 2; 1 = none)
    image_hidden: list[int] = field(default_factory=lambda: [128])  # flatten -> these (EP)
    image_latent: int = 32  # CNN output size (EP)
    fuse_hidden: list[int] = field(default_factory=lambda: [128])  # [image, proprio] MLP (EP)
    fuse_latent: int = 32  # GRU input size (EP)
    gru_hidden: int = 128  # GRU state size (EP: 512)
    activation: str = "elu"


def mask_hidden(hidden: torch.Tensor, dones: torch.Tensor) -> torch.Tensor:
    """Zero the GRU state (layers, N, H) of envs whose episode just ended (dones (N,) bool)."""
    return hidden * (~dones.bool()).to(hidden.dtype).view(1, -1, 1)


class DepthBackbone(nn.Module):
    """Per step: obs[depth], obs[proprio], hidden (1, N, gru_hidden) -> latent (N, out), hidden."""

    def __init__(self, obs_sizes: Mapping[str, int], output_size: int, cfg: DepthBackboneConfig):
        super().__init__()
        self.cfg = cfg
        self.output_size = output_size
        pixels = group_size(obs_sizes, cfg.depth_group, "depth backbone")
        if pixels != cfg.image_height * cfg.image_width:
            raise ValueError(f"group {cfg.depth_group!r} has {pixels} values, but the depth "
                             f"backbone expects {cfg.image_height} x {cfg.image_width} pixels")
        proprio_size = group_size(obs_sizes, cfg.proprio_group, "depth backbone")
        if not len(cfg.conv_channels) == len(cfg.conv_kernels) == len(cfg.conv_strides):
            raise ValueError("conv_channels, conv_kernels and conv_strides differ in length")

        layers: list[nn.Module] = []
        in_ch = 1
        for i, (out_ch, k, s) in enumerate(zip(cfg.conv_channels, cfg.conv_kernels,
                                               cfg.conv_strides)):
            layers.append(nn.Conv2d(in_ch, out_ch, k, stride=s))
            if i == 0 and cfg.pool_after_first > 1:
                layers.append(nn.MaxPool2d(cfg.pool_after_first))
            layers.append(make_activation(cfg.activation))
            in_ch = out_ch
        layers.append(nn.Flatten())
        # Channels-last (NHWC) weights and images: faster on CPU (module docstring).
        conv = nn.Sequential(*layers).to(memory_format=torch.channels_last)
        with torch.no_grad():
            flat = conv(torch.zeros(1, 1, cfg.image_height, cfg.image_width)).shape[1]
        self.cnn = nn.Sequential(conv, mlp(flat, cfg.image_hidden, cfg.image_latent,
                                           cfg.activation, cfg.activation))
        self.fuse = mlp(cfg.image_latent + proprio_size, cfg.fuse_hidden, cfg.fuse_latent,
                        cfg.activation)
        self.gru = nn.GRU(cfg.fuse_latent, cfg.gru_hidden, num_layers=1)
        self.head = nn.Sequential(nn.Linear(cfg.gru_hidden, output_size), nn.Tanh())

    def initial_hidden(self, num_envs: int) -> torch.Tensor:
        return torch.zeros(1, num_envs, self.cfg.gru_hidden)

    def image_latents(self, depth: torch.Tensor) -> torch.Tensor:
        """The CNN on a batch of frames (B, pixels) -> (B, image_latent)."""
        images = depth.reshape(-1, 1, self.cfg.image_height, self.cfg.image_width)
        return self.cnn(images.contiguous(memory_format=torch.channels_last))

    def forward(self, obs: Mapping[str, torch.Tensor], hidden: torch.Tensor,
                image_latent: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """image_latent: the CNN's output on obs[depth] when the caller has it (HeldFrames)."""
        if image_latent is None:
            image_latent = self.image_latents(obs[self.cfg.depth_group])
        x = self.fuse(torch.cat([image_latent, obs[self.cfg.proprio_group]], dim=-1))
        out, hidden = self.gru(x.unsqueeze(0), hidden)
        return self.head(out.squeeze(0)), hidden

    def forward_sequence(self, obs_seq: Mapping[str, torch.Tensor], hidden: torch.Tensor,
                         dones: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A window (T, N, ...) -> latents (T, N, out), final hidden, for BPTT.

        dones[t] (T, N) marks an episode that ended at step t: the state is zeroed before t + 1.
        The CNN runs at once on every distinct frame: an env holds its frame between renders
        (10 Hz against 50 Hz steps), so a frame equal to its env's one step before reuses that
        step's image latent (the same value, and its gradient the sum over the steps that hold
        it); only the GRU steps through time.
        """
        depth, proprio = obs_seq[self.cfg.depth_group], obs_seq[self.cfg.proprio_group]
        steps, n = depth.shape[:2]
        fresh = torch.ones(steps, n, dtype=torch.bool)  # (T, N) a frame unlike the step before
        fresh[1:] = (depth[1:] != depth[:-1]).any(-1)
        step_of = torch.arange(steps).unsqueeze(1).expand(steps, n)
        held = torch.where(fresh, step_of, -1).cummax(0).values  # the step whose frame t holds
        fresh = fresh.reshape(-1)
        rank = fresh.cumsum(0) - 1  # a fresh frame's row among the fresh ones
        source = (held * n + torch.arange(n)).reshape(-1)
        image = self.image_latents(depth.reshape(steps * n, -1)[fresh])[rank[source]]
        x = self.fuse(torch.cat([image, proprio.reshape(steps * n, -1)], dim=-1))
        outputs = []
        # unbind, not x[t:t + 1]: a slice's backward fills a zero gradient of all of x per step
        for t, x_t in enumerate(x.reshape(steps, n, -1).unbind(0)):
            out, hidden = self.gru(x_t.unsqueeze(0), hidden)
            outputs.append(out[0])
            hidden = mask_hidden(hidden, dones[t])
        return self.head(torch.stack(outputs)), hidden


class HeldFrames:
    """The image latents of N envs' current depth frames, step by step, without gradients: the
    CNN reruns only for the envs whose frame changed since the last call (an env holds its frame
    for 5 steps between renders). A new instance starts from a full batch."""

    def __init__(self, backbone: DepthBackbone):
        self.backbone = backbone
        self._frames: torch.Tensor | None = None
        self._latents: torch.Tensor | None = None

    @torch.no_grad()
    def __call__(self, depth: torch.Tensor) -> torch.Tensor:
        """depth (N, pixels) -> latents (N, image_latent); valid until the next call."""
        if self._frames is None or self._frames.shape != depth.shape:
            self._frames, self._latents = depth.clone(), self.backbone.image_latents(depth)
            return self._latents
        rows = (depth != self._frames).any(-1).nonzero()[:, 0]
        if len(rows):
            self._latents[rows] = self.backbone.image_latents(depth[rows])
            self._frames[rows] = depth[rows]
        return self._latents
