"""The combined Fig. 6 course chains several obstacles on its own, longer grid."""
import numpy as np
import pytest

from leeps_drake.terrain.course import FIG6_KINDS, make_course
from leeps_drake.terrain.generators import GENERATORS, RANGES, make_tile
from leeps_drake.terrain.heightmap import FLOOR_Z
from leeps_drake.terrain.ranges import STONE_SPACING
from leeps_drake.terrain.tile import TILE_GRID

RES = 0.025


def centre_line(tile):
    j = int(round(-tile.grid.y0 / tile.grid.resolution))
    return tile.grid.xs, tile.height[:, j]


def pit_runs(h):
    padded = np.concatenate([[0], (h < -0.1).astype(int), [0]])  # below ground: a pit
    edges = np.flatnonzero(np.diff(padded))
    return (edges[1::2] - edges[::2]) * RES


def test_default_course_is_fig6_in_order():
    assert FIG6_KINDS == ("barrier", "log_bridge", "stepping_stones", "slope", "gap")


@pytest.mark.parametrize("d", [0.5, 1.0])
def test_course_shows_each_obstacle_on_a_longer_grid(d):
    tile = make_tile("course", d, np.random.default_rng(0))
    assert tile.kind == "course" and tile.critical_dimension == d
    assert tile.grid.nx > TILE_GRID.nx and tile.grid.resolution == TILE_GRID.resolution
    assert tile.grid.xs[0] == TILE_GRID.xs[0] and tile.height.shape == (tile.grid.nx, TILE_GRID.ny)
    assert tile.target[0] > TILE_GRID.xs[-1] - 1.0 and tile.target[0] < tile.grid.xs[-1]
    xs, h = centre_line(tile)
    on = (xs > 0.0) & (xs < tile.target[0])
    assert h[on].max() == pytest.approx(RANGES["barrier"].at(d), abs=0.01)
    runs = pit_runs(h[on])
    gap, spacing = RANGES["gap"].at(d), STONE_SPACING.at(d)
    assert np.any(np.abs(runs - gap) <= RES + 1e-9)  # the gap
    assert np.sum(np.abs(runs - spacing) <= RES + 1e-9) >= 4  # between stepping stones
    assert np.any(np.abs(np.diff(h[on]) / RES - np.tan(RANGES["slope"].at(d))) < 0.01)
    j_side = int(round((0.5 - tile.grid.y0) / RES))
    log = np.concatenate([[0], (on & (h == 0.0) & (tile.height[:, j_side] == FLOOR_Z)), [0]])
    edges = np.flatnonzero(np.diff(log.astype(int)))
    assert np.max(edges[1::2] - edges[::2]) * RES >= 2.0 - RES  # a >= 2 m log, pit beside it
    i = int(round((tile.target[0] - tile.grid.x0) / RES))
    assert h[i] == 0.0 and np.isinf(tile.ceiling).all()


def test_course_is_longer_than_its_longest_obstacle_tile():
    rng = np.random.default_rng(0)
    course = make_course(FIG6_KINDS, 1.0, rng)
    longest = max(make_tile(k, 1.0, np.random.default_rng(0)).length for k in FIG6_KINDS)
    assert course.length > 2.5 * longest
    assert course.num_boxes < 150


def test_course_of_other_kinds_and_errors():
    tile = make_course(["tunnel", "stairs"], 0.0, np.random.default_rng(1))
    assert np.isfinite(tile.ceiling).any() and tile.height.max() == pytest.approx(0.2)
    with pytest.raises(ValueError, match="unknown obstacle 'lava'; known: flat"):
        make_course(["gap", "lava"], 0.5, np.random.default_rng(0))
    with pytest.raises(ValueError, match="at least one"):
        make_course([], 0.5, np.random.default_rng(0))
    with pytest.raises(ValueError, match="difficulty"):
        make_course(["gap"], 2.0, np.random.default_rng(0))
    assert GENERATORS["course"](0.3, np.random.default_rng(0)).kind == "course"
