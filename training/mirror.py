"""An env's left-right mirror on normalized torch observations, for PPO's mirror loss.

The env gives the mirror of its raw groups as signed permutations (interface.BatchedEnv.mirror:
name -> (index, sign), plus "actions"). PPO sees normalized groups, x_n = (x - shift) * scale,
so the mirror of a normalized group is affine: with raw x_i' = s_i x_{p_i},

    x_n'[i] = s_i (scale_i / scale_{p_i}) x_n[p_i] + (s_i shift_{p_i} - shift_i) scale_i,

clipped like the normalizer's output. The normalization is the one the stored rollout was
normalized with (`set_normalization`, taken before each rollout): exact with the chunked rollout
workers, which act on statistics frozen for the rollout; in a serial rollout the statistics move
a little every step, so the map is that of the rollout's first step (the drift shrinks as the
statistics settle). A value the normalizer clipped is mirrored from its clipped value.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
import torch


def check_mirror(name: str, index: np.ndarray, sign: np.ndarray, size: int) -> None:
    """ValueError unless (index, sign) is a signed permutation of `size` values that undoes
    itself (mirroring twice is the identity)."""
    index, sign = np.asarray(index), np.asarray(sign)
    if index.shape != (size,) or sign.shape != (size,):
        raise ValueError(f"mirror of {name!r} must hold {size} indices and signs, got "
                         f"{index.shape} and {sign.shape}")
    if sorted(index.tolist()) != list(range(size)):
        raise ValueError(f"mirror of {name!r} is not a permutation of its {size} values")
    if not np.all(np.abs(sign) == 1.0):
        raise ValueError(f"mirror of {name!r} has signs other than +-1")
    if not (np.array_equal(index[index], np.arange(size)) and np.all(sign * sign[index] == 1.0)):
        raise ValueError(f"mirror of {name!r} does not undo itself")


class ObservationMirror:
    """Mirrors normalized observation groups and actions (torch, batched on axis 0)."""

    def __init__(self, spec: Mapping[str, tuple], obs_sizes: Mapping[str, int],
                 groups: Iterable[str], num_actions: int):
        groups = list(groups)
        missing = [g for g in [*groups, "actions"] if g not in spec]
        if missing:
            raise ValueError(f"the env's mirror has no {', '.join(missing)}; it mirrors "
                             f"{', '.join(sorted(spec))}")
        for g in groups:
            check_mirror(g, *spec[g], int(obs_sizes[g]))
        check_mirror("actions", *spec["actions"], num_actions)
        self.groups = groups
        self._index = {g: torch.as_tensor(np.asarray(spec[g][0]), dtype=torch.long)
                       for g in [*groups, "actions"]}
        self._sign = {g: torch.as_tensor(np.asarray(spec[g][1]), dtype=torch.float32)
                      for g in [*groups, "actions"]}
        self._gain = {g: self._sign[g] for g in groups}
        self._offset: dict[str, torch.Tensor] = {}
        self._clip: float | None = None

    def set_normalization(self, shift: Mapping[str, np.ndarray],
                          scale: Mapping[str, np.ndarray], clip: float) -> None:
        """The normalizer's affine map per group (groups it lacks pass through raw)."""
        self._clip = float(clip)
        self._gain, self._offset = {}, {}
        for g in self.groups:
            p, s = self._index[g], self._sign[g]
            if g not in shift:
                self._gain[g] = s
                continue
            mu = torch.as_tensor(np.asarray(shift[g], dtype=np.float32))
            k = torch.as_tensor(np.asarray(scale[g], dtype=np.float32))
            self._gain[g] = s * k / k[p]
            self._offset[g] = (s * mu[p] - mu) * k

    def observations(self, obs: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The mirror image of the groups in self.groups (others are left out)."""
        out = {}
        for g in self.groups:
            x = obs[g][..., self._index[g]] * self._gain[g]
            if g in self._offset:
                x = (x + self._offset[g]).clamp(-self._clip, self._clip)
            out[g] = x
        return out

    def actions(self, actions: torch.Tensor) -> torch.Tensor:
        return actions[..., self._index["actions"]] * self._sign["actions"]
