"""Game-inspired terrain curriculum (paper II-C): a grid of levels x terrain kinds, a cell per env.

Rows are difficulty levels, ``difficulty(level) = level / (num_levels - 1)``; columns are terrain
kinds. An env keeps its kind for the whole run (legged_gym assigns it by env index, in blocks)
and moves between levels at each reset:

* promoted one level if it traversed more than ``promote_fraction`` (paper: 60 %) of the course;
* otherwise demoted one level if it *failed*. The paper does not define failure; here it is
  "terminated early (fall, base contact, ...) or traversed less than ``fail_fraction``" (0.5:
  on every single-obstacle tile the obstacle starts before half way, so a robot stuck in front of
  it is demoted, and one that fell after passing 60 % is still promoted, as legged_gym
  demotes only when not promoted);
* levels clamp at 0; a robot promoted past the top level goes to a uniformly random level
  (legged_gym's rule, which keeps the top level from absorbing every robot).

Pure bookkeeping on numpy arrays; `state_dict`/`load_state_dict` resume levels and the rng exactly.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from leeps_drake.terrain.tile import Tile


@dataclass(frozen=True)
class CurriculumThresholds:
    promote_fraction: float = 0.6  # [-] promote when traversed fraction > this (paper)
    fail_fraction: float = 0.5  # [-] traversed fraction < this counts as a failure


class TerrainCurriculum:
    """Each env's (kind, level) on the terrain grid; `update` moves levels after episodes."""

    def __init__(self, kinds: Sequence[str], num_levels: int, max_init_level: int,
                 rng: np.random.Generator, *, num_envs: int,
                 thresholds: CurriculumThresholds = CurriculumThresholds()):
        if len(kinds) == 0 or num_levels < 1 or num_envs < 1:
            raise ValueError("need at least one kind, one level and one env")
        if not 0 <= max_init_level < num_levels:
            raise ValueError(f"max_init_level must lie in [0, {num_levels - 1}], "
                             f"got {max_init_level}")
        self.kinds = tuple(kinds)
        self.num_levels = int(num_levels)
        self.thresholds = thresholds
        self._rng = rng
        # Blocks of envs per kind, as legged_gym's terrain columns.
        self.kind_index = (np.arange(num_envs) * len(self.kinds)) // num_envs
        self.levels = rng.integers(0, max_init_level + 1, size=num_envs)

    @property
    def num_envs(self) -> int:
        return len(self.levels)

    def difficulty(self, level) -> np.ndarray | float:
        """Difficulty in [0, 1] of a level (or an array of levels)."""
        return np.asarray(level) / max(self.num_levels - 1, 1)

    def kind_of(self, env_id: int) -> str:
        return self.kinds[self.kind_index[env_id]]

    def assignment(self, env_id: int) -> tuple[str, float]:
        """(kind, difficulty) for the env's next tile."""
        return self.kind_of(env_id), float(self.difficulty(self.levels[env_id]))

    def update(self, env_ids, traversed_fraction, failed) -> None:
        """Moves the levels of ``env_ids`` after their episodes (arrays of equal length).

        traversed_fraction: progress toward the target in [0, 1] (see `traversed_fraction`).
        failed: the episode terminated early (before its time limit).
        """
        env_ids = np.asarray(env_ids, dtype=np.intp)
        frac = np.asarray(traversed_fraction, dtype=float)
        promote = frac > self.thresholds.promote_fraction
        demote = ~promote & (np.asarray(failed, dtype=bool)
                             | (frac < self.thresholds.fail_fraction))
        new = self.levels[env_ids] + promote.astype(int) - demote.astype(int)
        past_top = new >= self.num_levels
        new[past_top] = self._rng.integers(0, self.num_levels, size=int(past_top.sum()))
        self.levels[env_ids] = np.maximum(new, 0)

    def mean_level_per_kind(self) -> dict[str, float]:
        """Mean level of the envs of each kind (NaN for a kind with no env), for logging."""
        return {k: float(self.levels[self.kind_index == i].mean())
                if np.any(self.kind_index == i) else float("nan")
                for i, k in enumerate(self.kinds)}

    def state_dict(self) -> dict:
        return {"kinds": list(self.kinds), "num_levels": self.num_levels,
                "kind_index": self.kind_index.copy(), "levels": self.levels.copy(),
                "rng_state": self._rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        if list(state["kinds"]) != list(self.kinds) or state["num_levels"] != self.num_levels:
            raise ValueError(f"curriculum mismatch: saved kinds {state['kinds']} x "
                             f"{state['num_levels']} levels, this one {list(self.kinds)} x "
                             f"{self.num_levels}")
        if len(state["levels"]) != self.num_envs:
            raise ValueError(f"saved {len(state['levels'])} envs, this curriculum has "
                             f"{self.num_envs}")
        self.kind_index = np.array(state["kind_index"], dtype=int)
        self.levels = np.array(state["levels"], dtype=int)
        self._rng.bit_generator.state = state["rng_state"]


def traversed_fraction(tile: Tile, start_xy, final_xy) -> np.ndarray | float:
    """Progress along start -> target over the start-target distance, clipped to [0, 1].

    start_xy, final_xy: (2,) or (N, 2) base positions [m]; the start is where the episode began.
    """
    start = np.asarray(start_xy, dtype=float)
    direction = tile.target[:2] - start
    distance = np.linalg.norm(direction, axis=-1)
    progress = np.sum((np.asarray(final_xy, dtype=float) - start) * direction, axis=-1) / distance
    return np.clip(progress / distance, 0.0, 1.0)
