"""EnvWorld's terrain pools: a new tile reshapes only the slots that change, and the world's
proximity geometry is exactly the tile's boxes afterwards (read back from Drake's inspector)."""
import numpy as np

from leeps_drake.config import SceneConfig
from leeps_drake.env_instance import PARK_Z, EnvWorld, box_hull
from leeps_drake.terrain.generators import make_tile


def hull_corners(shape) -> np.ndarray:
    h = shape.GetConvexHull()
    return np.array([h.vertex(i) for i in range(h.num_vertices())])


def world_boxes(world: EnvWorld, k: int) -> list[tuple]:
    """The pool's unparked hulls as sorted corner tuples, in robot k's tile frame."""
    inspector = world.scene_graph.get_query_output_port().Eval(world.sg_context).inspector()
    out = []
    for gid in world._pools[k]:
        corners = hull_corners(inspector.GetShape(gid))
        if corners[:, 2].max() > PARK_Z + 1.0:
            out.append(corners - world.offsets[k])
    return sorted(tuple(np.round(np.sort(c.ravel()), 9)) for c in out)


def tile_boxes(tile) -> list[tuple]:
    out = [hull_corners(box_hull(c, s, r)) for c, s, r in
           zip(tile.box_centers, tile.box_sizes, tile.box_rotations)]
    return sorted(tuple(np.round(np.sort(c.ravel()), 9)) for c in out)


def test_a_new_tile_reshapes_only_changed_slots_and_the_world_holds_exactly_its_boxes():
    world = EnvWorld(SceneConfig(), [48, 48])
    reshaped = []
    reshape = world._reshape

    def counting(k, j, shape):
        reshaped.append((k, j))
        reshape(k, j, shape)

    world._reshape = counting
    rng = np.random.default_rng(3)
    tiles = [make_tile("stairs", 0.3, rng), make_tile("stairs", 0.3, rng),
             make_tile("stairs", 0.6, rng), make_tile("gap", 0.5, rng), make_tile("flat", 0.0, rng),
             make_tile("flat", 0.0, rng)]
    world.set_tile(1, tiles[3])  # the other robot's pool stays as it is throughout
    for prev, tile in zip([None] + tiles, tiles):
        reshaped.clear()
        world.set_tile(0, tile)
        assert world_boxes(world, 0) == tile_boxes(tile)
        assert world_boxes(world, 1) == tile_boxes(tiles[3])
        assert all(k == 0 for k, _ in reshaped)
        if prev is None:
            assert len(reshaped) == tile.num_boxes
            continue
        kept = len(set(map(tuple, np.round(np.c_[prev.box_centers, prev.box_sizes], 12)))
                   & set(map(tuple, np.round(np.c_[tile.box_centers, tile.box_sizes], 12))))
        # Reshaped: each new box once, plus each stale slot that no new box took (parked).
        assert len(reshaped) == max(tile.num_boxes, prev.num_boxes) - kept
    assert reshaped == []  # flat after flat: every box already in place
