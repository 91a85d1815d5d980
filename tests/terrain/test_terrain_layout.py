"""Box helpers and assembly: rotations, box tops, corners as the footprint, grid choice."""
import dataclasses

import numpy as np
import pytest

from leeps_drake.terrain.generators import GENERATORS, make_tile
from leeps_drake.terrain.heightmap import (FACE_EPS, GridSpec, box_corners, box_planes,
                                           rasterize_boxes, rasterize_polytopes,
                                           vertical_intervals)
from leeps_drake.terrain.layout import (LAYOUT, assemble_tile, column, merge_coplanar, obstacle,
                                        rot_rpy, rot_y, shingle, slab, split_t_junctions, stack,
                                        top_height)
from leeps_drake.terrain.tile import TILE_GRID


def test_rot_y_minus_angle_tilts_x_upward():
    np.testing.assert_allclose(rot_y(-0.3) @ [1, 0, 0], [np.cos(0.3), 0, np.sin(0.3)])
    np.testing.assert_allclose(rot_rpy(0, 0, np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rot_rpy(0, -0.3, 0), rot_y(-0.3))
    R = rot_rpy(0.2, -0.1, 1.0)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_top_height_of_a_tilted_box_is_its_highest_corner():
    R = rot_y(-0.5)
    c, s = np.array([1.0, 0.0, 0.2]), np.array([1.0, 0.5, 0.3])
    assert top_height(c, s, R) == pytest.approx(box_corners(c, s, R)[:, 2].max())
    assert top_height(*slab(0.0, 1.0, 2.0, top=0.4)) == pytest.approx(0.4)


def test_box_corners_footprint_gives_the_same_maps_as_solving_for_vertices():
    grid = GridSpec.covering(-1.0, 2.0, -1.0, 1.0, 0.05)
    rng = np.random.default_rng(0)
    centers = rng.uniform(-0.5, 1.5, (6, 3)) * [1, 0.5, 0.2]
    sizes = rng.uniform(0.2, 0.8, (6, 3))
    rots = np.array([rot_rpy(*rng.uniform(-0.4, 0.4, 2), rng.uniform(-3, 3)) for _ in range(6)])
    fast = rasterize_boxes(centers, sizes, rots, grid)
    slow = rasterize_polytopes([box_planes(*b) for b in zip(centers, sizes, rots)], grid)
    np.testing.assert_array_equal(fast[0], slow[0])
    np.testing.assert_array_equal(fast[1], slow[1])


def hand_built_boxes():
    """Unrotated boxes on awkward spots of a 5 cm grid: faces on cell centres and FACE_EPS off
    them, boxes partly off the grid, one thinner than a cell, one floating (a ceiling)."""
    e = FACE_EPS
    return [((0.0, 0.0, -0.5), (1.0, 1.0, 1.0)), ((0.5 + 0.5 * e, 0.1, 0.05), (0.3, 0.2, 0.1)),
            ((0.25 - 2 * e, -0.1, 0.1), (0.1, 0.1, 0.2)), ((-1.1, 0.0, 0.0), (0.6, 3.0, 0.4)),
            ((0.7, 0.7, 0.0), (1e-4, 0.5, 0.3)), ((0.3, -0.3, 0.6), (0.4, 0.4, 0.05)),
            ((1.4, 0.95, 0.2), (0.5, 0.5, 0.2)), ((0.1, 0.2, 0.0), (0.0, 0.2, 0.1))]


def stacked_top_down():
    """A rock on a step on a slab, a box on the rock, and a ceiling over the step, listed top
    first: each rests on one listed after it."""
    return [((0.2, 0.0, 0.45), (0.1, 0.1, 0.1)), ((0.2, 0.0, 0.3), (0.2, 0.2, 0.2)),
            ((0.5, 0.0, 0.7), (0.6, 0.4, 0.05)), ((0.3, 0.0, 0.1), (0.6, 0.6, 0.2)),
            ((0.0, 0.0, -0.5), (2.0, 2.0, 1.0))]


@pytest.mark.parametrize("kind", sorted(GENERATORS) + ["hand-built", "stacked top-down"])
def test_axis_aligned_boxes_give_the_same_maps_as_their_planes(kind):
    """rasterize_boxes' shortcut for unrotated boxes: bit for bit the general plane tests,
    cells on a face included (heightmap.FACE_EPS), in whatever order the boxes are listed."""
    if kind in ("hand-built", "stacked top-down"):
        grid = GridSpec.covering(-1.0, 1.5, -1.0, 1.0, 0.05)
        listed = hand_built_boxes() if kind == "hand-built" else stacked_top_down()
        boxes = [(np.array(c), np.array(s), np.eye(3)) for c, s in listed]
        fast = rasterize_boxes(*stack(boxes), grid)
        if kind == "stacked top-down":  # the box on the rock tops the stack: 0.5 m
            i, j = np.argmin(np.abs(grid.xs - 0.2)), np.argmin(np.abs(grid.ys))
            assert fast[0][i, j] == pytest.approx(0.5)
    else:
        tile = make_tile(kind, 0.5, np.random.default_rng(2))
        boxes = list(zip(tile.box_centers, tile.box_sizes, tile.box_rotations))
        grid, fast = tile.grid, (tile.height, tile.ceiling)
    slow = rasterize_polytopes([box_planes(*b) for b in boxes], grid,
                               vertices=[box_corners(*b) for b in boxes])
    np.testing.assert_array_equal(fast[0], slow[0])
    np.testing.assert_array_equal(fast[1], slow[1])


def test_a_t_junction_cuts_the_wider_box_at_the_narrower_ones_sides():
    """A 0.4 m wide log meets a 2 m wide platform at its height: the platform is cut at y =
    +-0.2, the log is not; boxes that only touch at a corner or differ in z are left alone."""
    log = [0.0, -0.2, -0.5, 2.0, 0.2, 0.0]
    platform = [2.0, -1.0, -0.5, 3.0, 1.0, 0.0]
    corner = [3.0, 1.0, -0.5, 3.5, 1.5, 0.0]  # touches the platform's corner only
    lower = [-1.0, -1.0, -0.6, 0.0, 1.0, -0.1]  # abuts the log, other z extent
    out = [list(b) for b in split_t_junctions([log, platform, corner, lower])]
    assert out[:4] == [log, [2.0, -1.0, -0.5, 3.0, -0.2, 0.0], corner, lower]
    assert out[4:] == [[2.0, -0.2, -0.5, 3.0, 0.2, 0.0], [2.0, 0.2, -0.5, 3.0, 1.0, 0.0]]


UNCUT = dataclasses.replace(LAYOUT, max_piece=np.inf)


def test_assemble_puts_platforms_around_the_obstacles():
    bump = obstacle([slab(0.0, 0.5, LAYOUT.width, top=0.1)], 0.5, "bump height [m]", 0.1)
    tile = assemble_tile("bump", 0.3, [bump], "bump height [m]", 0.1, UNCUT)
    assert tile.num_boxes == 3 and tile.grid is TILE_GRID
    x_exit = LAYOUT.run_up + 0.5
    assert tile.target[0] == pytest.approx(x_exit + LAYOUT.target_past_exit)
    np.testing.assert_allclose(tile.box_centers[1], [LAYOUT.run_up + 0.25, 0.0, -0.45])
    # Cut into pieces of at most 0.5 m: the 2.5 m platforms into 6 each, the bump kept.
    assert assemble_tile("bump", 0.3, [bump], "bump height [m]", 0.1).num_boxes == 13
    long = assemble_tile("bumps", 0.3, [bump] * 12, "bump height [m]", 0.1, UNCUT)
    assert long.num_boxes == 2 + 12 + 11  # platforms, bumps, spacers
    assert long.grid.nx > TILE_GRID.nx and long.grid.ny == TILE_GRID.ny
    assert long.grid.xs[-1] >= long.box_centers[-1, 0] + 0.5 * long.box_sizes[-1, 0]


def test_coplanar_slabs_fuse_and_buried_boxes_go():
    """Abutting ground slabs leave seams that snag a sliding foot: flat ground is one box."""
    boxes = [slab(-1.0, 1.5, 2.4), slab(1.5, 4.5, 2.4), slab(4.5, 7.0, 2.4),
             column(2.0, 2.3, -0.3, 0.0, 0.0),  # inside the slab (a zero-height rough cell)
             column(2.0, 2.3, 0.0, 0.3, 0.1), column(2.3, 2.6, 0.0, 0.3, 0.1),  # one row
             (np.array([3.0, 0.0, 0.2]), np.ones(3) * 0.2, rot_y(-0.3))]
    merged = merge_coplanar(boxes)
    assert len(merged) == 3
    np.testing.assert_allclose(merged[0][1], [8.0, 2.4, 1.0])
    assert any(np.allclose(s, [0.6, 0.3, 1.1]) for _, s, _ in merged)


def test_shingle_cuts_long_boxes_into_overlapping_pieces():
    """Long Convex hulls make Drake's contact wrong near their ends (layout.MAX_PIECE)."""
    ramp = (np.array([3.0, 0.0, 0.2]), np.array([2.0, 1.0, 0.2]), rot_y(-0.3))
    pieces = shingle([slab(-1.0, 7.0, 2.4), column(2.0, 2.3, 0.0, 0.3, 0.1), ramp])
    assert any(np.allclose(s, [0.3, 0.3, 1.1]) for _, s, _ in pieces)  # short: kept
    # The ramp: cut along its own tilted x, the pieces' corners all on the ramp's faces.
    tilted = [p for p in pieces if np.array_equal(p[2], ramp[2])]
    assert len(tilted) == 5 and all(s[0] <= 0.5 + 1e-9 for _, s, _ in tilted)
    normals, offsets = box_planes(*ramp)
    for c, s, R in tilted:
        assert np.all(box_corners(c, s, R) @ normals.T - offsets <= 1e-9)  # inside the ramp
    ends = sorted(float((c - ramp[0]) @ ramp[2][:, 0]) for c, _, _ in tilted)
    assert ends[0] - 0.5 * tilted[0][1][0] == pytest.approx(-1.0)
    ground = sorted((c[0] - s[0] / 2, c[0] + s[0] / 2) for c, s, R in pieces
                    if np.isclose(s[1], 2.4))
    assert len(ground) == 20 and ground[0][0] == pytest.approx(-1.0)
    assert ground[-1][1] == pytest.approx(7.0)
    assert max(b - a for a, b in ground) <= 0.5 + 1e-9
    for (a0, b0), (a1, b1) in zip(ground, ground[1:]):  # every neighbour overlaps by 0.1 m
        assert b0 - a1 == pytest.approx(0.1)
    with pytest.raises(ValueError, match="max_piece > overlap"):
        shingle([slab(0.0, 1.0, 1.0)], 0.1, 0.1)
    # A flat tile: one merged box, then its pieces.
    assert make_tile("flat", 0.5, np.random.default_rng(0)).num_boxes == 20


@pytest.mark.parametrize("kind", sorted(GENERATORS))
def test_merging_keeps_every_tile_map(kind):
    from leeps_drake.terrain import layout
    tile = make_tile(kind, 0.7, np.random.default_rng(3))
    keep = layout.merge_coplanar, layout.shingle
    try:
        layout.shingle = lambda b, *args: b
        merged = make_tile(kind, 0.7, np.random.default_rng(3))
        layout.merge_coplanar = lambda b: b
        raw = make_tile(kind, 0.7, np.random.default_rng(3))
    finally:
        layout.merge_coplanar, layout.shingle = keep
    # Only a T-junction (the log meeting the platforms) adds boxes to the merge: its cuts.
    assert merged.num_boxes <= raw.num_boxes + (2 if kind in ("log_bridge", "course") else 0)
    np.testing.assert_allclose(merged.height, raw.height, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tile.height, raw.height, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tile.ceiling, raw.ceiling, rtol=0, atol=1e-12)


def test_a_log_flush_with_the_platforms_becomes_one_box_with_its_strips():
    from leeps_drake.terrain import layout
    keep = layout.shingle
    try:  # the merge, before the cut into pieces
        layout.shingle = lambda b, *args: b
        tile = make_tile("log_bridge", 0.5, np.random.default_rng(0))
    finally:
        layout.shingle = keep
    lo, hi = tile.box_centers - tile.box_sizes / 2, tile.box_centers + tile.box_sizes / 2
    # One box runs under the centre line from the start platform over the log to the landing:
    # a foot walking onto or off the log crosses no face.
    through = (lo[:, 0] <= -0.99) & (hi[:, 0] >= tile.target[0]) & (np.abs(hi[:, 2]) < 1e-12)
    assert through.sum() == 1
    k = int(np.flatnonzero(through)[0])
    np.testing.assert_allclose([lo[k, 1], hi[k, 1]], [-0.27, 0.27], atol=1e-9)  # 0.54 m log
    assert tile.num_boxes == 5  # and the platforms' two side pieces each


def test_a_low_undercut_is_solid_and_a_roof_is_a_ceiling():
    """A box tilted 10 degrees, buried at one end, its low side 1-6 cm over the ground: the
    height map reads its top there (a foot lands on it), no ceiling; so does a steeper one's
    higher wedge; a roof 0.16 m over the ground (the lowest tunnel's) stays a ceiling over
    floor."""
    grid = GridSpec(x0=-0.5, y0=-0.3, nx=41, ny=25, resolution=0.025)
    ground = ([0.0, 0.0, -0.5], [1.0, 0.6, 1.0], np.eye(3))  # top at z = 0
    rock = ([0.0, 0.0, 0.03], [0.4, 0.3, 0.08], rot_y(-np.radians(10)))  # +x end lifts
    h, c = rasterize_boxes(*(np.array(v) for v in zip(ground, rock)), grid)
    X, Y = np.meshgrid(grid.xs, grid.ys, indexing="ij")
    lo, hi = vertical_intervals(*box_planes(*(np.array(v) for v in rock)), X, Y)
    under = (lo > 0.01) & (lo < 0.06)  # undercut cells (1 cm: the rule before 2026-12-25)
    assert under.sum() >= 10
    assert np.all(np.isinf(c[under])) and np.array_equal(h[under], hi[under])
    # Tilted 45 degrees, its side face leans out up to 0.16 m over the ground: above the gap
    # rule, but a tilted piece resting on the ground fills its footprint.
    steep = ([0.0, 0.0, 0.15], [0.4, 0.3, 0.3], rot_y(-np.radians(45)))
    h, c = rasterize_boxes(*(np.array(v) for v in zip(ground, steep)), grid)
    lo, hi = vertical_intervals(*box_planes(*(np.array(v) for v in steep)), X, Y)
    wedge = np.isfinite(lo) & (lo > 0.1)
    assert wedge.sum() >= 5 and np.all(np.isinf(c)) and np.array_equal(h[wedge], hi[wedge])
    roof = ([0.0, 0.0, 0.2], [0.4, 0.3, 0.08], np.eye(3))  # bottom at 0.16
    h, c = rasterize_boxes(*(np.array(v) for v in zip(ground, roof)), grid)
    assert np.all(h[under] == 0.0) and np.allclose(c[under], 0.16)
