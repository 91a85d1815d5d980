"""A combined course: several obstacles chained along +x with flat spacers (paper Fig. 6).

Fig. 6 shows a 0.7 m step, a 0.2 m log bridge, 0.2 m stepping stones 0.2 m apart, a 0.4 rad slope
and a 1.0 m gap; the step is our barrier (a 0.2-0.3 m deep block the robot climbs onto and off).
All obstacles share one difficulty. The course is longer than TILE_GRID, so its Tile gets its
own grid (same resolution and y range).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from leeps_drake.terrain.layout import LAYOUT, Layout, assemble_tile
from leeps_drake.terrain.obstacles import make_obstacle
from leeps_drake.terrain.ranges import check_difficulty
from leeps_drake.terrain.tile import Tile

FIG6_KINDS = ("barrier", "log_bridge", "stepping_stones", "slope", "gap")


def make_course(kinds: Sequence[str], difficulty: float, rng: np.random.Generator,
                layout: Layout = LAYOUT) -> Tile:
    """The obstacles of ``kinds`` in order, at one difficulty; critical dimension = difficulty."""
    if len(kinds) == 0:
        raise ValueError("a course needs at least one obstacle kind")
    d = check_difficulty(difficulty)
    obstacles = [make_obstacle(k, d, rng, layout.width) for k in kinds]
    return assemble_tile("course", d, obstacles, "difficulty [-]", d, layout)


def make_fig6_course(difficulty: float, rng: np.random.Generator) -> Tile:
    """The Fig. 6 course: barrier, log bridge, stepping stones, slope, gap."""
    return make_course(FIG6_KINDS, difficulty, rng)
