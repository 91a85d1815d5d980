"""Parkour terrains as obstacles: stepping stones, tunnel, barrier, gap, log bridge.

Each ``<kind>_obstacle(difficulty, rng, width)`` is pure: the critical dimension comes from
``ranges.RANGES[kind].at(difficulty)``, the random parts from ``rng`` only. Gap, log bridge and
stepping stones lie over a pit: where no box covers it, the floor at FLOOR_Z is the pit bottom;
under the gap a pit-floor box raises that bottom to ``-PIT_DEPTH.at(d)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leeps_drake.terrain.layout import (RAISED_BOTTOM, UNDERLAP, Obstacle, column, obstacle,
                                       slab)
from leeps_drake.terrain.heightmap import FLOOR_Z
from leeps_drake.terrain.ranges import PIT_DEPTH, RANGES, STONE_SPACING


@dataclass(frozen=True)
class StonesShape:
    length: float = 3.0  # [m] nominal stretch of stones along x
    height_jitter: float = 0.05  # [m] stone tops uniform in +-height_jitter*d around z = 0


@dataclass(frozen=True)
class TunnelShape:
    length: tuple = (0.8, 1.6)  # [m] tunnel length along x, uniform
    roof_thickness: float = 0.2  # [m]


@dataclass(frozen=True)
class BarrierShape:
    depth: tuple = (0.1, 0.3)  # [m] wall thickness along x, uniform (RPL 0.1-0.2)


@dataclass(frozen=True)
class LogShape:
    length: tuple = (2.0, 3.5)  # [m] log length along x, uniform


def pit_floor(length: float, width: float, difficulty: float) -> list:
    """The pit's bottom across the course over x in [0, length], PIT_DEPTH.at(d) below the
    ground, reaching layout.UNDERLAP under the ground on either side (no seam at the foot of the
    pit's walls); none where that reaches the floor."""
    depth = PIT_DEPTH.at(difficulty)
    if -depth <= FLOOR_Z + 1e-3:  # no box thinner than a millimetre
        return []
    return [column(-UNDERLAP, length + UNDERLAP, -0.5 * width, 0.5 * width, top=-depth)]


def stepping_stones_obstacle(difficulty: float, rng: np.random.Generator, width: float,
                             shape: StonesShape = StonesShape()) -> Obstacle:
    """Square stone columns on a grid over the pit, a row on the centre line.

    Stone size and the spacing between neighbouring stones (``STONE_SPACING``) both follow d;
    the pit starts and ends with one spacing.
    """
    r = RANGES["stepping_stones"]
    a = r.at(difficulty)
    gap = STONE_SPACING.at(difficulty)
    pitch = a + gap
    nx = max(1, round(shape.length / pitch))
    m = int(np.floor((0.5 * width - 0.5 * a) / pitch))
    tops = rng.uniform(-1.0, 1.0, size=(nx, 2 * m + 1)) * shape.height_jitter * difficulty
    boxes = []
    for i in range(nx):
        x0 = gap + i * pitch
        for j in range(-m, m + 1):
            y = j * pitch
            boxes.append(column(x0, x0 + a, y - 0.5 * a, y + 0.5 * a, tops[i, j + m]))
    return obstacle(boxes, nx * pitch + gap, r.name, a)


def tunnel_obstacle(difficulty: float, rng: np.random.Generator, width: float,
                    shape: TunnelShape = TunnelShape()) -> Obstacle:
    """A floating roof across the course whose underside is the clearance above the ground."""
    r = RANGES["tunnel"]
    c = r.at(difficulty)
    length = rng.uniform(*shape.length)
    roof = column(0.0, length, -0.5 * width, 0.5 * width, top=c + shape.roof_thickness, bottom=c)
    return obstacle([slab(0.0, length, width), roof], length, r.name, c)


def barrier_obstacle(difficulty: float, rng: np.random.Generator, width: float,
                     shape: BarrierShape = BarrierShape()) -> Obstacle:
    """A wall across the course to climb or jump over; the ground on either side reaches
    layout.UNDERLAP under it (no seam at its foot)."""
    r = RANGES["barrier"]
    h = r.at(difficulty)
    depth = rng.uniform(*shape.depth)
    boxes = [slab(0.0, UNDERLAP, width), slab(depth - UNDERLAP, depth, width),
             column(0.0, depth, -0.5 * width, 0.5 * width, h, bottom=RAISED_BOTTOM)]
    return obstacle(boxes, depth, r.name, h)


def gap_obstacle(difficulty: float, rng: np.random.Generator, width: float) -> Obstacle:
    """A gap across the course: the pit, its bottom PIT_DEPTH.at(d) down."""
    r = RANGES["gap"]
    w = r.at(difficulty)
    return obstacle(pit_floor(w, width, difficulty), w, r.name, w)


def log_bridge_obstacle(difficulty: float, rng: np.random.Generator, width: float,
                        shape: LogShape = LogShape()) -> Obstacle:
    """A square-topped log on the centre line over the pit, its top flush with the platforms."""
    r = RANGES["log_bridge"]
    w = r.at(difficulty)
    length = rng.uniform(*shape.length)
    return obstacle([column(0.0, length, -0.5 * w, 0.5 * w, top=0.0)], length, r.name, w)


PARKOUR_OBSTACLES = {
    "stepping_stones": stepping_stones_obstacle,
    "tunnel": tunnel_obstacle,
    "barrier": barrier_obstacle,
    "gap": gap_obstacle,
    "log_bridge": log_bridge_obstacle,
}
