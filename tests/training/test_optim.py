"""training/optim.py: fused Adam, and a plain Adam's saved state loaded into it."""
import copy

import torch

from training.optim import adam, load_state


def _params(seed=0):
    g = torch.Generator().manual_seed(seed)
    return [torch.nn.Parameter(torch.randn(s, generator=g)) for s in [(8, 5), (5,), (3, 8)]]


def _steps(opt, params, n, seed=1):
    g = torch.Generator().manual_seed(seed)
    for _ in range(n):
        for p in params:
            p.grad = torch.randn(p.shape, generator=g)
        opt.step()


def test_a_plain_adam_state_loads_into_fused_adam_and_steps_alike():
    """A plain Adam steps 3 times and saves its state; a fused Adam loads it (and stays
    fused: load_state_dict alone would restore fused=None) and steps 5 more times as the
    plain one does, to float rounding."""
    plain_p = _params()
    plain = torch.optim.Adam(plain_p, lr=1e-2)
    _steps(plain, plain_p, 3)
    fused_p = [torch.nn.Parameter(p.detach().clone()) for p in plain_p]
    fused = adam(fused_p, 1e-2)
    load_state(fused, copy.deepcopy(plain.state_dict()))
    assert all(g["fused"] is True for g in fused.param_groups)
    _steps(plain, plain_p, 5, seed=2)
    _steps(fused, fused_p, 5, seed=2)
    for a, b in zip(plain_p, fused_p):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-6)
    assert max((a - p).abs().max().item() for a, p in zip(plain_p, _params())) > 1e-2  # moved
