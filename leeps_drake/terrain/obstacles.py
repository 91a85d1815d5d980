"""The registry of obstacle builders, kind -> (difficulty, rng, width) -> Obstacle."""
from __future__ import annotations

from typing import Callable

import numpy as np

from leeps_drake.terrain.layout import Obstacle
from leeps_drake.terrain.parkour import PARKOUR_OBSTACLES
from leeps_drake.terrain.ranges import check_difficulty
from leeps_drake.terrain.walking import WALKING_OBSTACLES

OBSTACLES: dict[str, Callable[..., Obstacle]] = {**WALKING_OBSTACLES, **PARKOUR_OBSTACLES}


def make_obstacle(kind: str, difficulty: float, rng: np.random.Generator,
                  width: float) -> Obstacle:
    """One obstacle; ValueError for an unknown kind or a difficulty outside [0, 1]."""
    if kind not in OBSTACLES:
        raise ValueError(f"unknown obstacle '{kind}'; known: {', '.join(OBSTACLES)}")
    return OBSTACLES[kind](check_difficulty(difficulty), rng, width)
