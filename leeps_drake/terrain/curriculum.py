"""Game-inspired terrain curriculum (paper II-C): a grid of levels x terrain kinds, a cell per env.

Rows are difficulty levels, ``difficulty(level) = level / (num_levels - 1)``; columns are terrain
kinds. An env keeps its kind for the whole run (legged_gym assigns it by env index, in blocks)
and moves between levels at each reset:

* promoted one level if it traversed more than ``promote_fraction`` (paper: 60 %) of the course;
* otherwise demoted one level if it *failed*. The paper does not define failure; here it is
  "terminated early (fall, base contact, ...) or traversed less than ``fail_fraction``" (0.5:
  on every single-obstacle tile the obstacle starts before half way, so a robot stuck in front of
  it is demoted). By default one that fell after passing 60 % is still promoted, as legged_gym
  demotes only when not promoted; with ``promote_failed=False`` an early termination is never a
  promotion (it demotes), so a robot that tumbles down the far side of the stairs does not
  climb the levels;
* levels clamp at 0; a robot promoted past the top level goes to a uniformly random level
  (legged_gym's rule, which keeps the top level from absorbing every robot).

``level_jitter`` (default 0) spreads the tiles of a level: `tile_difficulty` draws a new tile's
difficulty uniformly from a band ``level_jitter`` levels wide centred on the level's own (clipped
to [0, 1]), as extreme-parkour draws its hurdle heights from a range at each difficulty. With a
jitter of 1 the bands of adjacent levels touch, so a kind whose critical dimension moves far per
level (the barrier: 7.8 cm) trains on every height between them, not on 0.178 m and 0.256 m only.

``weights`` (one per kind, default equal) sizes the blocks: a kind gets a share of the envs in
proportion to its weight (largest remainders; every kind with a weight > 0 gets at least one env
when there are enough envs).

Pure bookkeeping on numpy arrays; `state_dict`/`load_state_dict` resume levels and the rng exactly.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from leeps_drake.terrain.heightmap import sample_nearest
from leeps_drake.terrain.tile import Tile


@dataclass(frozen=True)
class CurriculumThresholds:
    promote_fraction: float = 0.6  # [-] promote when traversed fraction > this (paper)
    fail_fraction: float = 0.5  # [-] traversed fraction < this counts as a failure
    promote_failed: bool = True  # an early termination past promote_fraction still promotes


class TerrainCurriculum:
    """Each env's (kind, level) on the terrain grid; `update` moves levels after episodes."""

    def __init__(self, kinds: Sequence[str], num_levels: int, max_init_level: int,
                 rng: np.random.Generator, *, num_envs: int,
                 thresholds: CurriculumThresholds = CurriculumThresholds(),
                 weights: Sequence[float] | None = None, level_jitter: float = 0.0):
        if not 0.0 <= level_jitter < float("inf"):
            raise ValueError(f"level_jitter must be finite and >= 0, got {level_jitter!r}")
        if len(kinds) == 0 or num_levels < 1 or num_envs < 1:
            raise ValueError("need at least one kind, one level and one env")
        if not 0 <= max_init_level < num_levels:
            raise ValueError(f"max_init_level must lie in [0, {num_levels - 1}], "
                             f"got {max_init_level}")
        self.kinds = tuple(kinds)
        self.num_levels = int(num_levels)
        self.thresholds = thresholds
        self.level_jitter = float(level_jitter)
        self._rng = rng
        # Blocks of envs per kind, as legged_gym's terrain columns.
        self.kind_index = kind_blocks(num_envs, len(self.kinds), weights)
        self.levels = rng.integers(0, max_init_level + 1, size=num_envs)

    @property
    def num_envs(self) -> int:
        return len(self.levels)

    def difficulty(self, level) -> np.ndarray | float:
        """Difficulty in [0, 1] of a level (or an array of levels)."""
        return np.asarray(level) / max(self.num_levels - 1, 1)

    def kind_of(self, env_id: int) -> str:
        return self.kinds[self.kind_index[env_id]]

    def tile_difficulty(self, env_id: int) -> float:
        """Difficulty of the env's next tile: its level's, or with `level_jitter` > 0 (and more
        than one level) a draw from the band around it, from this curriculum's rng (which
        `state_dict` saves). Clipping puts a share of the draws at the bottom and top levels
        exactly at 0 and 1 (half of them for a jitter of 1)."""
        level = float(self.levels[env_id])
        if self.level_jitter > 0.0 and self.num_levels > 1:
            level += self.level_jitter * (self._rng.random() - 0.5)
        return float(np.clip(self.difficulty(level), 0.0, 1.0))

    def update(self, env_ids, traversed_fraction, failed) -> None:
        """Moves the levels of ``env_ids`` after their episodes (arrays of equal length).

        traversed_fraction: progress toward the target in [0, 1] (see `traversed_fraction`).
        failed: the episode terminated early (before its time limit).
        """
        env_ids = np.asarray(env_ids, dtype=np.intp)
        frac = np.asarray(traversed_fraction, dtype=float)
        failed = np.asarray(failed, dtype=bool)
        promote = frac > self.thresholds.promote_fraction
        if not self.thresholds.promote_failed:
            promote &= ~failed
        demote = ~promote & (failed | (frac < self.thresholds.fail_fraction))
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
        saved_kind = np.array(state["kind_index"], dtype=int)
        saved = np.array(state["levels"], dtype=int)
        if saved.ndim != 1 or saved.shape != saved_kind.shape or len(saved) < 1:
            raise ValueError(f"curriculum state holds {saved.size} levels and "
                             f"{saved_kind.size} kind indices; they must be two equal, "
                             f"non-empty lists")
        # Resuming with other kind weights or another number of envs (the blocks of a kind
        # move and change size): the j-th env of a kind gets the level of the kind's j-th saved
        # env; envs past the kind's saved count start at the (rounded down) mean saved level of
        # the kind, or at 0 if no saved env had it. With the same layout every env keeps its
        # level.
        levels = np.zeros(self.num_envs, dtype=int)
        for k in np.unique(self.kind_index):
            mine = np.flatnonzero(self.kind_index == k)
            theirs = saved[saved_kind == k]
            n = min(len(mine), len(theirs))
            levels[mine[:n]] = theirs[:n]
            levels[mine[n:]] = int(theirs.mean()) if len(theirs) else 0
        self.levels = levels
        self._rng.bit_generator.state = state["rng_state"]


def repartition(saved: Sequence[dict], current: Sequence[dict]) -> list[dict]:
    """Saved curriculum states of one run's parts (one per worker process) dealt over other
    parts: the states of `current` (the new parts' own, fresh) with their levels from `saved`.

    For each kind the saved levels are pooled in part order and dealt in order over the new
    parts' envs of that kind (the j-th such env gets the j-th saved level; envs past the saved
    count get the kind's rounded-down mean, 0 if no saved env had the kind). Each new part
    keeps its own kind layout and random state, so a run resumed on another number of
    workers keeps its levels but not its exact random stream, as far as the new layout has room:
    each part rounds its own kind counts and gives every kind at least one env, so with 3 or 4
    parts a kind's env count can change (56 envs on 4 workers: flat 4 and stepping stones 4
    instead of 2 and 6), and its levels past the new count are dropped. ValueError if the kinds
    or the number of levels differ."""
    if not saved or not current:
        raise ValueError("repartition needs saved and current curriculum states")
    kinds, num_levels = list(current[0]["kinds"]), current[0]["num_levels"]
    for st in list(saved) + list(current):
        if list(st["kinds"]) != kinds or st["num_levels"] != num_levels:
            raise ValueError(f"curriculum mismatch: saved kinds {list(st['kinds'])} x "
                             f"{st['num_levels']} levels, this one {kinds} x {num_levels}")
    saved_kind = np.concatenate([np.asarray(st["kind_index"], dtype=int) for st in saved])
    saved_level = np.concatenate([np.asarray(st["levels"], dtype=int) for st in saved])
    pools = {k: list(saved_level[saved_kind == k]) for k in np.unique(saved_kind)}
    means = {k: int(np.mean(v)) for k, v in pools.items()}
    out = []
    for st in current:
        kind_index = np.asarray(st["kind_index"], dtype=int)
        levels = np.zeros(len(kind_index), dtype=int)
        for i, k in enumerate(kind_index):
            pool = pools.get(int(k), [])
            levels[i] = pool.pop(0) if pool else means.get(int(k), 0)
        out.append({**st, "kind_index": kind_index.copy(), "levels": levels})
    return out


def kind_blocks(num_envs: int, num_kinds: int, weights: Sequence[float] | None = None
                ) -> np.ndarray:
    """Kind index per env, in contiguous blocks sized in proportion to `weights`."""
    w = None if weights is None else np.asarray(weights, dtype=float)
    if w is not None and (w.shape != (num_kinds,) or not np.all(np.isfinite(w))
                          or np.any(w < 0) or not np.any(w > 0)):
        raise ValueError(f"kind weights must be {num_kinds} finite numbers >= 0, not all 0; got "
                         f"{list(weights)}")
    if w is None or np.all(w == w[0]):  # equal weights: legged_gym's blocks
        return (np.arange(num_envs) * num_kinds) // num_envs
    share = w / w.sum() * num_envs
    count = np.floor(share).astype(int)
    if num_envs >= np.count_nonzero(w):  # every weighted kind gets an env first
        count = np.maximum(count, (w > 0).astype(int))
    while count.sum() > num_envs:  # the minimum of 1 overshot: take one env back from the
        # kind with more than one whose share is the least above its count
        count[np.argmax(np.where(count > 1, count - share, -np.inf))] -= 1
    order = np.argsort(-(share - count), kind="stable")
    for k in order[:num_envs - count.sum()]:
        count[k] += 1
    return np.repeat(np.arange(num_kinds), count)


# [m] a height-map cell at least this high is walkable ground; the pits lie far below (a gap's
# pit at d = 0 is 0.1 m deep, every other pit is the 1 m floor: terrain/ranges.py)
WALKABLE_Z = -0.05


def course_target(tile: Tile, distance: float) -> np.ndarray:
    """(3,) an episode's target for EnvConfig.target_distance: the tile's own target for 0,
    else the point `distance` [m] along the tile's course axis from its start point, on the
    ground there (the tile's height map, nearest cell). A point over a pit (between stepping
    stones, in a gap) moves along the axis to the nearest walkable cell (WALKABLE_Z), the
    nearer side first. ValueError if that is off the map."""
    if distance <= 0.0:
        return tile.target
    x, y, _, yaw = tile.start_xyz_yaw
    axis = np.array([np.cos(yaw), np.sin(yaw)])
    g = tile.grid
    for shift in np.arange(0, int(round(distance / g.resolution)) + 1) * g.resolution:
        for d in ((distance,) if shift == 0 else (distance - shift, distance + shift)):
            xy = np.array([x, y]) + d * axis
            if not (g.xs[0] <= xy[0] <= g.xs[-1] and g.ys[0] <= xy[1] <= g.ys[-1]):
                if shift == 0:
                    raise ValueError(f"target_distance {distance} m puts the target off the "
                                     f"'{tile.kind}' tile's map (x {g.xs[0]:.2f}..{g.xs[-1]:.2f} "
                                     f"m)")
                continue
            z = float(sample_nearest(g, tile.height, xy[:1], xy[1:])[0])
            if z >= WALKABLE_Z:
                return np.array([xy[0], xy[1], z])
    raise ValueError(f"no walkable ground on the '{tile.kind}' tile's course axis near "
                     f"target_distance {distance} m")


def kinds_without_envs(kinds: Sequence[str], part_sizes: Sequence[int],
                       weights: Sequence[float] | None = None) -> list[str]:
    """The kinds (of weight > 0) that get no env when each part (worker process) of
    part_sizes[p] envs deals its own envs over the kinds (kind_blocks), as LeepsEnv does."""
    got = np.zeros(len(kinds), int)
    for n in part_sizes:
        got += np.bincount(kind_blocks(int(n), len(kinds), weights), minlength=len(kinds))
    w = np.ones(len(kinds)) if weights is None else np.asarray(weights, dtype=float)
    return [k for k, c, wk in zip(kinds, got, w) if c == 0 and wk > 0]


def check_kind_coverage(kinds: Sequence[str], part_sizes: Sequence[int],
                        weights: Sequence[float] | None = None) -> None:
    """A ValueError naming the kinds no env would train on (kinds_without_envs)."""
    missing = kinds_without_envs(kinds, part_sizes, weights)
    if missing:
        sizes = sorted(set(int(n) for n in part_sizes))
        where = (f"{sizes[0]} envs" if len(part_sizes) == 1 else
                 f"each of {len(part_sizes)} worker processes deals its "
                 f"{' or '.join(map(str, sizes))} envs")
        raise ValueError(f"curriculum kind(s) {', '.join(missing)} get no env: {where} over "
                         f"the {len(kinds)} kinds; raise num_envs or drop kinds")


def traversed_fraction(tile: Tile, start_xy, final_xy, target_xy=None) -> np.ndarray | float:
    """Progress along start -> target over the start-target distance, clipped to [0, 1].

    start_xy, final_xy: (2,) or (N, 2) base positions [m]; the start is where the episode began.
    target_xy: the episode's target if not the tile's (EnvConfig.target_distance).
    """
    start = np.asarray(start_xy, dtype=float)
    target = tile.target[:2] if target_xy is None else np.asarray(target_xy, dtype=float)[:2]
    direction = target - start
    distance = np.linalg.norm(direction, axis=-1)
    progress = np.sum((np.asarray(final_xy, dtype=float) - start) * direction, axis=-1) / distance
    return np.clip(progress / distance, 0.0, 1.0)
