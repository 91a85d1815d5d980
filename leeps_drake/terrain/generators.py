"""One generator per terrain type: ``make_<kind>(difficulty, rng) -> Tile``, and `make_tile`.

Each tile is a start platform (the robot at the origin, facing +x, 1.5 m of flat ground ahead),
one obstacle, and a landing platform holding the target 1.5 m past the obstacle (layout.py), on
a 2.4 m wide course with the pit floor at FLOOR_Z around it (the gap's pit is shallower at low
d: ranges.PIT_DEPTH). The critical dimension of each type
and its range over difficulty d are in the one table of ``ranges.py`` (RANGES, re-exported here).
Random parts (block levels, rock poses, stone heights, tunnel/log length, barrier depth) come
from ``rng`` only: the same seed gives the same tile.

Box counts (every env keeps a pool of boxes sized for the largest): flat 3, rough <= 83 (~55-62),
slope 6, stairs 10, rock_jumbles 43, stepping_stones 17-37, tunnel 4, barrier 3, gap 2-3,
log_bridge 3, course (Fig. 6) 25-48. Generation with rasterization takes ~2-15 ms per tile.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from leeps_drake.terrain.course import make_fig6_course
from leeps_drake.terrain.layout import LAYOUT, assemble_tile
from leeps_drake.terrain.obstacles import make_obstacle
from leeps_drake.terrain.ranges import RANGES, check_difficulty  # noqa: F401 (re-export)
from leeps_drake.terrain.tile import Tile


def single_obstacle_tile(kind: str, difficulty: float, rng: np.random.Generator) -> Tile:
    """Start platform, one obstacle of ``kind``, landing platform with the target."""
    ob = make_obstacle(kind, difficulty, rng, LAYOUT.width)
    return assemble_tile(kind, difficulty, [ob], ob.critical_name, ob.critical_dimension)


def make_flat(difficulty: float, rng: np.random.Generator) -> Tile:
    """Plain ground (difficulty has no effect)."""
    return single_obstacle_tile("flat", difficulty, rng)


def make_rough(difficulty: float, rng: np.random.Generator) -> Tile:
    """Discrete rough: 0.3 m blocks at random levels {0, 1/2, 1} x block height."""
    return single_obstacle_tile("rough", difficulty, rng)


def make_slope(difficulty: float, rng: np.random.Generator) -> Tile:
    """Ramp up at the slope angle over 1.5 m, 0.6 m plateau, ramp down."""
    return single_obstacle_tile("slope", difficulty, rng)


def make_stairs(difficulty: float, rng: np.random.Generator) -> Tile:
    """Four steps up (0.3 m treads), a 0.8 m top, four steps down."""
    return single_obstacle_tile("stairs", difficulty, rng)


def make_rock_jumbles(difficulty: float, rng: np.random.Generator) -> Tile:
    """40 random tilted rocks over 3 m, tops up to the max rock height."""
    return single_obstacle_tile("rock_jumbles", difficulty, rng)


def make_stepping_stones(difficulty: float, rng: np.random.Generator) -> Tile:
    """A grid of square stones over a ~3 m pit; size and spacing follow d."""
    return single_obstacle_tile("stepping_stones", difficulty, rng)


def make_tunnel(difficulty: float, rng: np.random.Generator) -> Tile:
    """A 0.8-1.6 m long roof whose underside is the clearance above the ground."""
    return single_obstacle_tile("tunnel", difficulty, rng)


def make_barrier(difficulty: float, rng: np.random.Generator) -> Tile:
    """A 0.1-0.3 m deep wall of the barrier height across the course."""
    return single_obstacle_tile("barrier", difficulty, rng)


def make_gap(difficulty: float, rng: np.random.Generator) -> Tile:
    """A gap of the gap width across the course, down to the pit floor."""
    return single_obstacle_tile("gap", difficulty, rng)


def make_log_bridge(difficulty: float, rng: np.random.Generator) -> Tile:
    """A 2-3.5 m log of the log width over the pit, top flush with the platforms."""
    return single_obstacle_tile("log_bridge", difficulty, rng)


GENERATORS: dict[str, Callable[[float, np.random.Generator], Tile]] = {
    "flat": make_flat,
    "rough": make_rough,
    "slope": make_slope,
    "stairs": make_stairs,
    "rock_jumbles": make_rock_jumbles,
    "stepping_stones": make_stepping_stones,
    "tunnel": make_tunnel,
    "barrier": make_barrier,
    "gap": make_gap,
    "log_bridge": make_log_bridge,
    "course": make_fig6_course,
}


def make_tile(kind: str, difficulty: float, rng: np.random.Generator) -> Tile:
    """The tile of ``kind`` at ``difficulty``; ValueError: unknown kind, or d outside [0, 1]."""
    if kind not in GENERATORS:
        raise ValueError(f"unknown terrain '{kind}'; known: {', '.join(GENERATORS)}")
    return GENERATORS[kind](check_difficulty(difficulty), rng)
