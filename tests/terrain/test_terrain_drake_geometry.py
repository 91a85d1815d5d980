"""add_tile_geometry registers every box (collision + visual + perception) and the floor."""
import numpy as np
import pytest
from pydrake.geometry import Box, Role
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.terrain.drake_geometry import (HIGH_RGBA, LOW_RGBA, add_tile_geometry,
                                                height_color)
from leeps_drake.terrain.generators import make_tile
from leeps_drake.terrain.heightmap import FLOOR_Z


def registered(kind, d=0.5, friction=0.8):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.005)
    tile = make_tile(kind, d, np.random.default_rng(0))
    ids = add_tile_geometry(plant, tile, friction=friction)
    plant.Finalize()
    return tile, ids, scene_graph.model_inspector()


@pytest.mark.parametrize("kind", ["gap", "slope", "rock_jumbles", "tunnel"])
def test_each_box_and_the_floor_get_all_three_roles(kind):
    tile, ids, inspector = registered(kind)
    n = tile.num_boxes + 1
    assert len(ids) == 2 * n and len(set(ids)) == 2 * n
    assert inspector.NumGeometriesWithRole(Role.kProximity) == n
    assert inspector.NumGeometriesWithRole(Role.kIllustration) == n
    assert inspector.NumGeometriesWithRole(Role.kPerception) == n


def test_boxes_keep_their_pose_size_and_friction():
    tile, ids, inspector = registered("slope", friction=0.6)
    for k in range(tile.num_boxes):
        collision, visual = ids[2 * k], ids[2 * k + 1]
        shape = inspector.GetShape(collision)
        assert isinstance(shape, Box)
        np.testing.assert_allclose([shape.width(), shape.depth(), shape.height()],
                                   tile.box_sizes[k])
        X = inspector.GetPoseInFrame(collision)
        np.testing.assert_allclose(X.translation(), tile.box_centers[k], atol=1e-12)
        np.testing.assert_allclose(X.rotation().matrix(), tile.box_rotations[k], atol=1e-12)
        mu = inspector.GetProximityProperties(collision).GetProperty("material",
                                                                     "coulomb_friction")
        assert mu.static_friction() == mu.dynamic_friction() == 0.6
        assert inspector.GetPerceptionProperties(visual).HasProperty("phong", "diffuse")
        assert inspector.GetPerceptionProperties(visual).HasProperty("label", "id")
    floor = ids[-2]
    shape = inspector.GetShape(floor)
    assert isinstance(shape, Box)  # not a HalfSpace: see heightmap.FLOOR_SIZE
    top = inspector.GetPoseInFrame(floor).translation()[2] + shape.height() / 2
    assert top == pytest.approx(FLOOR_Z)


def test_height_color_ramps_from_low_to_high():
    np.testing.assert_allclose(height_color(-1.0), LOW_RGBA)
    np.testing.assert_allclose(height_color(2.0), HIGH_RGBA)
    mid = height_color(0.25)
    lo, hi = np.minimum(LOW_RGBA, HIGH_RGBA), np.maximum(LOW_RGBA, HIGH_RGBA)
    assert np.all((mid >= lo) & (mid <= hi))
    assert not np.allclose(mid, LOW_RGBA) and not np.allclose(mid, HIGH_RGBA)
