"""Adam on torch's fused CPU kernel, kept fused across checkpoint loads."""
from __future__ import annotations

import torch


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam with fused=True: one kernel over every tensor instead of torch's per-tensor Python
    loop (the teacher's 31 actor-critic tensors: 0.32 ms per step against 1.43 ms for the
    default, 0.94 ms for foreach; benchmarks/results/ppo_update.txt). The same update rule;
    the rounding of its floating-point operations differs (3e-8 after 10 steps)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def load_state(optimizer: torch.optim.Optimizer, state: dict) -> None:
    """optimizer.load_state_dict(state), keeping the optimizer's own kernel choice: a state
    saved by a plain Adam carries fused=None, and load_state_dict restores it with the rest."""
    kernels = [(g.get("fused"), g.get("foreach")) for g in optimizer.param_groups]
    optimizer.load_state_dict(state)
    for group, (fused, foreach) in zip(optimizer.param_groups, kernels):
        group["fused"], group["foreach"] = fused, foreach
