"""The Tile: one terrain obstacle as boxes, a start pose, a target and its exact maps.

Tile frame = world frame. The robot starts near x = 0 facing +x and the target lies beyond the
obstacle along +x. Walkable tops sit near z = 0; everything stands on the floor half-space at
``heightmap.FLOOR_Z`` (pits are where no box covers the floor; a gap's pit may have a bottom box
above it, ``parkour.pit_floor``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from leeps_drake.terrain.heightmap import GridSpec, rasterize_boxes

# Every tile's maps share this grid, so a batch of envs stacks its maps into one array.
TILE_GRID = GridSpec(x0=-1.5, y0=-2.0, nx=481, ny=161, resolution=0.025)  # x -1.5..10.5, y +-2


@dataclass
class Tile:
    """A terrain tile. Boxes are (K, 3) centres, (K, 3) full sizes, (K, 3, 3) rotations R_WB."""

    kind: str  # terrain type name, e.g. "barrier"
    difficulty: float  # in [0, 1]
    box_centers: np.ndarray
    box_sizes: np.ndarray
    box_rotations: np.ndarray
    start_xyz_yaw: np.ndarray  # (4,) base start: x, y, ground z under the start, yaw [rad]
    target: np.ndarray  # (3,) target point on the ground beyond the obstacle [m]
    critical_name: str  # what critical_dimension measures, e.g. "barrier height"
    critical_dimension: float  # [m]
    length: float  # [m] course length from start to target along the path, for the curriculum
    grid: GridSpec = TILE_GRID
    height: np.ndarray = field(default=None, repr=False)  # (nx, ny) ground height [m]
    ceiling: np.ndarray = field(default=None, repr=False)  # (nx, ny) overhang underside, inf = sky

    def __post_init__(self):
        self.box_centers = np.asarray(self.box_centers, dtype=float).reshape(-1, 3)
        self.box_sizes = np.asarray(self.box_sizes, dtype=float).reshape(-1, 3)
        self.box_rotations = np.asarray(self.box_rotations, dtype=float).reshape(-1, 3, 3)
        if self.height is None or self.ceiling is None:
            self.height, self.ceiling = rasterize_boxes(
                self.box_centers, self.box_sizes, self.box_rotations, self.grid)

    @property
    def num_boxes(self) -> int:
        return len(self.box_centers)
