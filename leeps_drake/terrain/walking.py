"""Walking terrains as obstacles: flat, discrete rough, slope, stairs, rock jumbles.

Each ``<kind>_obstacle(difficulty, rng, width)`` is pure: the critical dimension comes from
``ranges.RANGES[kind].at(difficulty)``, the random parts from ``rng`` only. All of these sit on
solid ground (a slab from FLOOR_Z to z = 0) and leave it at z = 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leeps_drake.terrain.layout import (RAISED_BOTTOM, UNDERLAP, Obstacle, column, obstacle,
                                       rot_rpy, rot_y, slab)
from leeps_drake.terrain.ranges import RANGES


@dataclass(frozen=True)
class FlatShape:
    length: float = 3.0  # [m]


@dataclass(frozen=True)
class RoughShape:
    length: float = 3.0  # [m] rough stretch along x
    cell: float = 0.3  # [m] nominal block footprint (cells tile the stretch)
    levels: tuple = (0.0, 0.5, 1.0)  # block heights as fractions of the block height, uniform


@dataclass(frozen=True)
class SlopeShape:
    run: float = 1.5  # [m] horizontal run of the up ramp and of the down ramp
    top: float = 0.6  # [m] plateau between them
    extra_thickness: float = 0.2  # [m] ramp box depth below its top beyond what burying needs


@dataclass(frozen=True)
class StairsShape:
    num_steps: int = 4  # steps up, then as many down to z = 0
    tread: float = 0.3  # [m] step depth along x (LG 0.31)
    top: float = 0.8  # [m] landing at the top of the flight


@dataclass(frozen=True)
class RockShape:
    length: float = 3.0  # [m] rocky stretch along x
    num_rocks: int = 40
    size: tuple = (0.15, 0.45)  # [m] rock footprint side lengths, uniform
    top_fraction: tuple = (0.4, 1.0)  # rock top heights as fractions of the max rock height
    max_tilt: float = 0.3  # [rad] roll and pitch, uniform in +-max_tilt; yaw uniform
    margin: float = 0.4  # [m] rock centres stay this far inside the course edges (no overhang)


def flat_obstacle(difficulty: float, rng: np.random.Generator, width: float,
                  shape: FlatShape = FlatShape()) -> Obstacle:
    """Plain ground."""
    r = RANGES["flat"]
    return obstacle([slab(0.0, shape.length, width)], shape.length, r.name, r.at(difficulty))


def rough_obstacle(difficulty: float, rng: np.random.Generator, width: float,
                   shape: RoughShape = RoughShape()) -> Obstacle:
    """Discrete rough: cells tiling the stretch, each raised by a random level x block height."""
    r = RANGES["rough"]
    h = r.at(difficulty)
    nx = max(1, round(shape.length / shape.cell))
    ny = max(1, round(width / shape.cell))
    dx, dy = shape.length / nx, width / ny
    levels = rng.choice(np.asarray(shape.levels, dtype=float), size=(nx, ny))
    boxes = [slab(0.0, shape.length, width)]
    for i, j in zip(*np.nonzero(levels > 0.0)):
        y0 = -0.5 * width + j * dy
        boxes.append(column(i * dx, (i + 1) * dx, y0, y0 + dy, levels[i, j] * h))
    return obstacle(boxes, shape.length, r.name, h)


def slope_obstacle(difficulty: float, rng: np.random.Generator, width: float,
                   shape: SlopeShape = SlopeShape()) -> Obstacle:
    """A ramp up at the slope angle, a plateau, a ramp down; ramps are rotated boxes."""
    r = RANGES["slope"]
    theta = r.at(difficulty)
    rise = shape.run * np.tan(theta)
    length = 2.0 * shape.run + shape.top
    # Deep enough that the ramp's underside is below z = 0 along its whole run.
    thickness = shape.run * np.sin(theta) + shape.extra_thickness
    ramp_len = shape.run / np.cos(theta)
    boxes = [slab(0.0, length, width), slab(shape.run, shape.run + shape.top, width, top=rise)]
    for x_mid, R in ((0.5 * shape.run, rot_y(-theta)),
                     (length - 0.5 * shape.run, rot_y(theta))):
        n = R[:, 2]  # the ramp's upward normal
        top_mid = np.array([x_mid, 0.0, 0.5 * rise])
        boxes.append((top_mid - 0.5 * thickness * n, np.array([ramp_len, width, thickness]), R))
    return obstacle(boxes, length, r.name, theta)


def stairs_obstacle(difficulty: float, rng: np.random.Generator, width: float,
                    shape: StairsShape = StairsShape()) -> Obstacle:
    """``num_steps`` steps up at the step height, a top landing, the same steps down.

    At every riser the lower box reaches layout.UNDERLAP under the higher one (the ground too,
    under the first and last steps): no riser has a seam at its foot."""
    r = RANGES["stairs"]
    s = r.at(difficulty)
    n, t, u = shape.num_steps, shape.tread, UNDERLAP
    top_x1 = n * t + shape.top
    boxes = [slab(0.0, u, width)]  # the start ground, on under the first riser
    boxes += [column(k * t, (k + 1) * t + u, -0.5 * width, 0.5 * width, (k + 1) * s,
                     bottom=RAISED_BOTTOM) for k in range(n - 1)]
    boxes.append(slab((n - 1) * t, top_x1, width, top=n * s))
    boxes += [slab(top_x1 + k * t - u, top_x1 + (k + 1) * t, width, top=(n - 1 - k) * s)
              for k in range(n)]
    return obstacle(boxes, top_x1 + n * t, r.name, s)


def rock_jumbles_obstacle(difficulty: float, rng: np.random.Generator, width: float,
                          shape: RockShape = RockShape()) -> Obstacle:
    """Randomly placed, yawed and tilted boxes buried in the ground, tops up to the max height.

    A tilted box leans out over the ground on its low sides; the maps fill that undercut (a
    tilted piece resting on the ground lifts its whole footprint, heightmap._stack): the rock's
    top, as a foot from above meets it.
    """
    r = RANGES["rock_jumbles"]
    h_max = r.at(difficulty)
    boxes = [slab(0.0, shape.length, width)]
    n = shape.num_rocks
    xs = rng.uniform(shape.margin, shape.length - shape.margin, n)
    ys = rng.uniform(-0.5 * width + shape.margin, 0.5 * width - shape.margin, n)
    footprints = rng.uniform(*shape.size, size=(n, 2))
    tops = rng.uniform(*shape.top_fraction, n) * h_max
    tilts = rng.uniform(-shape.max_tilt, shape.max_tilt, size=(n, 2))
    yaws = rng.uniform(-np.pi, np.pi, n)
    for k in range(n):
        R = rot_rpy(tilts[k, 0], tilts[k, 1], yaws[k])
        size = np.array([footprints[k, 0], footprints[k, 1], tops[k] + 0.3])
        half_up = 0.5 * np.abs(R[2]) @ size  # centre to highest corner, vertically
        boxes.append((np.array([xs[k], ys[k], tops[k] - half_up]), size, R))
    return obstacle(boxes, shape.length, r.name, h_max)


WALKING_OBSTACLES = {
    "flat": flat_obstacle,
    "rough": rough_obstacle,
    "slope": slope_obstacle,
    "stairs": stairs_obstacle,
    "rock_jumbles": rock_jumbles_obstacle,
}
