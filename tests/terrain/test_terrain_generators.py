"""Each generator's critical dimension, as the RANGES table says and as its maps show."""
import numpy as np
import pytest

from leeps_drake.terrain.generators import GENERATORS, RANGES, make_tile
from leeps_drake.terrain.heightmap import FLOOR_Z, sample_nearest
from leeps_drake.terrain.layout import LAYOUT
from leeps_drake.terrain.ranges import PIT_DEPTH, STONE_SPACING

KINDS = [k for k in GENERATORS if k != "course"]
LEVELS = (0.0, 0.5, 1.0)
RES = 0.025  # [m] TILE_GRID resolution
RANDOM_KINDS = ("rough", "rock_jumbles", "stepping_stones", "tunnel", "barrier", "log_bridge")


def tile_of(kind, d, seed=0):
    return make_tile(kind, d, np.random.default_rng(seed))


def index(grid, x, y):
    return int(round((x - grid.x0) / grid.resolution)), int(round((y - grid.y0) / grid.resolution))


def centre_line(tile):
    """(xs, height, ceiling) along y = 0."""
    _, j = index(tile.grid, 0.0, 0.0)
    return tile.grid.xs, tile.height[:, j], tile.ceiling[:, j]


def runs(mask):
    """Lengths of the runs of True in a 1-D boolean array."""
    padded = np.concatenate([[False], mask, [False]]).astype(int)
    edges = np.flatnonzero(np.diff(padded))
    return edges[1::2] - edges[::2]


def test_registry_has_exactly_the_paper_terrains():
    assert set(GENERATORS) == {"flat", "rough", "slope", "stairs", "rock_jumbles",
                               "stepping_stones", "tunnel", "barrier", "gap", "log_bridge",
                               "course"}
    assert set(RANGES) == set(KINDS)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("d", LEVELS)
def test_critical_dimension_follows_the_range(kind, d):
    tile = tile_of(kind, d)
    assert tile.kind == kind and tile.difficulty == d
    assert tile.critical_name == RANGES[kind].name
    assert tile.critical_dimension == pytest.approx(RANGES[kind].at(d), abs=1e-12)


def test_range_ends_go_past_table_one():
    assert RANGES["barrier"].at(1.0) >= 0.8 and RANGES["gap"].at(1.0) >= 1.1
    assert RANGES["tunnel"].at(1.0) <= 0.16 and RANGES["log_bridge"].at(1.0) <= 0.18
    assert RANGES["stepping_stones"].at(1.0) <= 0.18 and STONE_SPACING.at(1.0) == 0.25
    assert RANGES["slope"].name == "slope angle [rad]" and RANGES["slope"].at(0.0) == 0.0


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("d", LEVELS)
def test_start_and_target_on_flat_open_ground_with_the_obstacle_between(kind, d):
    tile = tile_of(kind, d)
    g = tile.grid
    sx, sy, sz, yaw = tile.start_xyz_yaw
    tx, ty, tz = tile.target
    assert (sx, sy, sz, yaw) == (0.0, 0.0, 0.0, 0.0)
    assert g.xs[0] < sx < tx < g.xs[-1] and g.ys[0] < ty < g.ys[-1]
    assert 2.0 < tx - sx <= 7.0 and tile.length == pytest.approx(np.hypot(tx - sx, ty - sy))
    assert sample_nearest(g, tile.height, np.array([tx]), np.array([ty]))[0] == tz == 0.0
    X, Y = np.meshgrid(g.xs, g.ys, indexing="ij")
    lane = np.abs(Y) <= 0.5  # the robot's lane, 1 m wide
    changed = lane & ((np.abs(tile.height) > 1e-9) | np.isfinite(tile.ceiling))
    near_start = (X >= sx - 0.5) & (X <= sx + LAYOUT.run_up - 0.1)
    near_target = np.abs(X - tx) <= 0.5
    assert not np.any(changed & (near_start | near_target))
    if tile.critical_dimension > 0.0:  # all but flat ground and a 0 rad slope
        assert np.any(changed & (X > sx) & (X < tx))  # the obstacle lies in between
    landing_end = tx - LAYOUT.target_past_exit + LAYOUT.landing
    assert not np.any(changed & (X >= tx) & (X < landing_end - RES))


@pytest.mark.parametrize("d", LEVELS)
def test_flat_is_flat(d):
    tile = tile_of("flat", d)
    _, h, c = centre_line(tile)
    xs = tile.grid.xs
    on_course = (xs > -LAYOUT.start_back + RES) & (xs < tile.target[0] + 0.5)
    assert np.all(h[on_course] == 0.0) and np.all(np.isinf(c))


@pytest.mark.parametrize("d", LEVELS)
def test_barrier_height_on_the_centre_line(d):
    tile = tile_of("barrier", d)
    _, h, _ = centre_line(tile)
    assert h.max() == pytest.approx(tile.critical_dimension, abs=0.01)
    depth = runs(h > 0.5 * tile.critical_dimension).max() * RES
    assert 0.1 - RES <= depth <= 0.3 + RES


@pytest.mark.parametrize("d", LEVELS)
def test_gap_is_a_pit_of_the_gap_width_and_the_pit_depth(d):
    tile = tile_of("gap", d)
    xs, h, _ = centre_line(tile)
    inside = (xs > 0.0) & (xs < tile.target[0])
    pit = runs(inside & (h < -0.05))
    assert len(pit) == 1
    assert pit[0] * RES == pytest.approx(tile.critical_dimension, abs=RES + 1e-9)
    np.testing.assert_allclose(h[inside & (h < -0.05)], -PIT_DEPTH.at(d), atol=1e-9)


def test_gap_pit_deepens_with_difficulty_to_the_floor():
    assert PIT_DEPTH.at(0.0) == 0.1 and -PIT_DEPTH.at(1.0) == FLOOR_Z
    for d in (0.0, 0.5, 1.0):
        t = tile_of("gap", d)
        course = np.ix_((t.grid.xs > 0.0) & (t.grid.xs < t.target[0]),
                        np.abs(t.grid.ys) < 0.5 * LAYOUT.width - RES)
        assert t.height[course].min() == pytest.approx(-PIT_DEPTH.at(d)), d


@pytest.mark.parametrize("d", LEVELS)
def test_tunnel_clearance_is_ceiling_minus_ground(d):
    tile = tile_of("tunnel", d)
    gap = tile.ceiling - tile.height
    roofed = np.isfinite(gap)
    assert np.any(roofed)
    np.testing.assert_allclose(gap[roofed], tile.critical_dimension, atol=1e-9)
    _, _, c = centre_line(tile)
    assert 0.8 - RES <= np.isfinite(c).sum() * RES <= 1.6 + 2 * RES  # tunnel length


@pytest.mark.parametrize("d", LEVELS)
def test_log_is_a_raised_strip_of_the_log_width(d):
    tile = tile_of("log_bridge", d)
    g = tile.grid
    i, _ = index(g, LAYOUT.run_up + 1.0, 0.0)  # 1 m onto the log
    across = tile.height[i] > FLOOR_Z + 0.5
    assert len(runs(across)) == 1
    assert runs(across)[0] * RES == pytest.approx(tile.critical_dimension, abs=RES + 1e-9)
    assert tile.height[i][across].max() == 0.0  # flush with the platforms


@pytest.mark.parametrize("d", LEVELS)
def test_stairs_climb_in_steps_of_the_step_height(d):
    tile = tile_of("stairs", d)
    xs, h, _ = centre_line(tile)
    s = tile.critical_dimension
    levels = np.unique(np.round(h[(xs > 0.0) & (xs < tile.target[0])], 9))
    np.testing.assert_allclose(levels, s * np.arange(5), atol=1e-9)
    up = h[(xs > LAYOUT.run_up) & (xs < LAYOUT.run_up + 1.2)]
    assert np.all(np.diff(up) >= 0.0) and np.max(np.diff(up)) == pytest.approx(s)


@pytest.mark.parametrize("d", LEVELS)
def test_slope_gradient_is_tan_of_the_angle(d):
    tile = tile_of("slope", d)
    xs, h, _ = centre_line(tile)
    on_ramp = (xs > LAYOUT.run_up + 0.2) & (xs < LAYOUT.run_up + 1.3)
    grad = np.polyfit(xs[on_ramp], h[on_ramp], 1)[0]
    assert grad == pytest.approx(np.tan(tile.critical_dimension), abs=0.01)
    assert h.max() == pytest.approx(1.5 * np.tan(tile.critical_dimension), abs=0.01)


@pytest.mark.parametrize("d", LEVELS)
def test_rough_blocks_take_levels_of_the_block_height(d):
    tile = tile_of("rough", d)
    h = tile.critical_dimension
    X, Y = np.meshgrid(tile.grid.xs, tile.grid.ys, indexing="ij")
    rough = (X > LAYOUT.run_up + RES) & (X < LAYOUT.run_up + 3.0 - RES) & (np.abs(Y) < 1.1)
    np.testing.assert_allclose(np.unique(tile.height[rough]), [0.0, 0.5 * h, h], atol=1e-9)


@pytest.mark.parametrize("d", LEVELS)
def test_rocks_top_out_at_the_max_rock_height(d):
    tile = tile_of("rock_jumbles", d)
    r = tile.critical_dimension
    assert 0.8 * r <= tile.height.max() <= r + 1e-9
    off_course = np.abs(tile.grid.ys) > 0.5 * LAYOUT.width + RES
    assert np.all(tile.height[:, off_course] == FLOOR_Z)  # no rock sticks out over the pit
    roofed = np.isfinite(tile.ceiling)  # undercuts of tilted rocks: above the ground, below tops
    assert np.all(tile.ceiling[roofed] > tile.height[roofed])
    assert np.all(tile.ceiling[roofed] <= r + 1e-9)


@pytest.mark.parametrize("d", LEVELS)
def test_stepping_stones_size_and_spacing_on_the_centre_row(d):
    tile = tile_of("stepping_stones", d)
    xs, h, _ = centre_line(tile)
    exit_x = tile.target[0] - LAYOUT.target_past_exit
    field = (xs > LAYOUT.run_up + 0.5 * RES) & (xs < exit_x - 0.5 * RES)
    stones = runs(field & (h > -0.1))
    pits = runs(field & (h == FLOOR_Z))  # the stones stand over the 1 m pit at every d
    assert len(stones) >= 4
    np.testing.assert_allclose(stones * RES, tile.critical_dimension, atol=RES + 1e-9)
    np.testing.assert_allclose(pits * RES, STONE_SPACING.at(d), atol=RES + 1e-9)
    assert np.all(np.abs(h[field & (h > -0.1)]) <= 0.05 * d + 1e-9)  # top jitter


@pytest.mark.parametrize("kind", list(GENERATORS))
def test_same_seed_same_tile(kind):
    a, b = tile_of(kind, 0.7, seed=3), tile_of(kind, 0.7, seed=3)
    np.testing.assert_array_equal(a.box_centers, b.box_centers)
    np.testing.assert_array_equal(a.box_sizes, b.box_sizes)
    np.testing.assert_array_equal(a.box_rotations, b.box_rotations)
    np.testing.assert_array_equal(a.height, b.height)


@pytest.mark.parametrize("kind", list(GENERATORS))
def test_different_seeds_differ_only_where_the_type_is_random(kind):
    a, b = tile_of(kind, 0.7, seed=1), tile_of(kind, 0.7, seed=2)
    same = a.box_centers.shape == b.box_centers.shape and np.array_equal(a.height, b.height)
    assert same == (kind not in RANDOM_KINDS + ("course",))


def test_unknown_kind_names_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown terrain 'lava'; known: flat, rough"):
        make_tile("lava", 0.5, np.random.default_rng(0))


@pytest.mark.parametrize("d", [-0.01, 1.01, float("nan")])
def test_difficulty_outside_unit_interval_raises(d):
    with pytest.raises(ValueError, match=r"difficulty must lie in \[0, 1\]"):
        make_tile("gap", d, np.random.default_rng(0))


@pytest.mark.parametrize("kind", list(GENERATORS))
def test_box_counts_stay_small(kind):
    # Long boxes are cut into 0.5 m pieces (layout.MAX_PIECE): a tile's 7-8 m of ground alone
    # makes ~20.
    counts = [tile_of(kind, d, seed).num_boxes for d in LEVELS for seed in range(3)]
    assert max(counts) <= 150
    if kind not in ("rough", "rock_jumbles", "stepping_stones", "course", "log_bridge"):
        assert max(counts) <= 32
