"""Running mean / std normalization of observation groups.

Statistics are float64 and merged batch by batch with Chan et al.'s parallel form of Welford's
algorithm, so they match numpy's mean/var over everything seen so far. Normalized values are
clipped to +-clip (keeps a rare outlier, e.g. an unbounded scan value, from blowing up the
networks; anchor_facts 12.6).
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np


class RunningMeanStd:
    """Per-feature count, mean and M2 (sum of squared deviations) of one group, float64."""

    def __init__(self, size: int):
        self.count = 0
        self.mean = np.zeros(size, dtype=np.float64)
        self.m2 = np.zeros(size, dtype=np.float64)
        self._scratch: np.ndarray | None = None

    @property
    def var(self) -> np.ndarray:
        """Population variance (numpy's default ddof=0); 1 before any data."""
        return self.m2 / self.count if self.count > 0 else np.ones_like(self.m2)

    def update(self, x: np.ndarray) -> None:
        """Merge a batch x (B, size)."""
        b = x.shape[0]
        if b == 0:
            return
        if self._scratch is None or self._scratch.shape != x.shape:
            self._scratch = np.empty(x.shape, dtype=np.float64)
        batch_mean = x.mean(axis=0, dtype=np.float64)
        np.subtract(x, batch_mean, out=self._scratch)
        np.square(self._scratch, out=self._scratch)
        batch_m2 = self._scratch.sum(axis=0)
        total = self.count + b
        delta = batch_mean - self.mean
        self.mean += delta * (b / total)
        self.m2 += batch_m2 + delta ** 2 * (self.count * b / total)
        self.count = total


class ObservationNormalizer:
    """(obs - mean) / sqrt(var + eps), clipped, for the named groups; other groups pass through.

    `normalize(obs, out)` writes into preallocated float32 arrays, so the rollout loop allocates
    nothing per step.
    """

    def __init__(self, obs_sizes: Mapping[str, int], groups: Iterable[str] | None = None, *,
                 clip: float = 10.0, epsilon: float = 1e-2):
        groups = list(obs_sizes) if groups is None else list(groups)
        unknown = [g for g in groups if g not in obs_sizes]
        if unknown:
            raise ValueError(f"cannot normalize unknown groups {unknown}; known: "
                             f"{sorted(obs_sizes)}")
        self.clip = clip
        self.epsilon = epsilon
        self.stats = {g: RunningMeanStd(int(obs_sizes[g])) for g in groups}
        self._refresh()

    def _refresh(self) -> None:
        # float32 copies of the affine map, recomputed after each update.
        self._shift = {g: s.mean.astype(np.float32) for g, s in self.stats.items()}
        self._scale = {g: (1.0 / np.sqrt(s.var + self.epsilon)).astype(np.float32)
                       for g, s in self.stats.items()}

    def affine(self) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """(shift, scale) per normalized group: normalize(x) = clip((x - shift) * scale)."""
        return dict(self._shift), dict(self._scale)

    def update(self, obs: Mapping[str, np.ndarray]) -> None:
        for g, s in self.stats.items():
            s.update(obs[g])
        self._refresh()

    def normalize(self, obs: Mapping[str, np.ndarray],
                  out: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Normalized float32 copies of every group in `obs` (into `out` when given)."""
        result = {}
        for g, x in obs.items():
            dst = out[g] if out is not None else np.empty(x.shape, dtype=np.float32)
            if g in self.stats:
                np.subtract(x, self._shift[g], out=dst)
                np.multiply(dst, self._scale[g], out=dst)
                np.clip(dst, -self.clip, self.clip, out=dst)
            else:
                np.copyto(dst, x)
            result[g] = dst
        return result

    def state_dict(self) -> dict:
        return {"clip": self.clip, "epsilon": self.epsilon,
                "stats": {g: {"count": s.count, "mean": s.mean.copy(), "m2": s.m2.copy()}
                          for g, s in self.stats.items()}}

    def load_state_dict(self, state: Mapping) -> None:
        if set(state["stats"]) != set(self.stats):
            raise ValueError(f"normalizer groups differ: checkpoint {sorted(state['stats'])}, "
                             f"here {sorted(self.stats)}")
        self.clip, self.epsilon = float(state["clip"]), float(state["epsilon"])
        for g, s in state["stats"].items():
            st = self.stats[g]
            st.count = int(s["count"])
            st.mean[:] = np.asarray(s["mean"], dtype=np.float64)
            st.m2[:] = np.asarray(s["m2"], dtype=np.float64)
        self._refresh()
