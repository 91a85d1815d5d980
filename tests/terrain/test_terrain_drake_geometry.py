"""add_tile_geometry registers every box (collision + visual + perception) and the floor;
boxes_mesh writes boxes as one OBJ of outward faces."""
import numpy as np
import pytest
from pydrake.geometry import Box, Role
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.terrain.drake_geometry import (BOX_CORNERS, HIGH_RGBA, LOW_RGBA,
                                                add_tile_geometry, boxes_mesh, height_color)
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


def parse_obj(mesh):
    lines = mesh.source().in_memory().mesh_file.contents().decode().splitlines()
    v = np.array([ln.split()[1:] for ln in lines if ln.startswith("v ")], dtype=float)
    vn = np.array([ln.split()[1:] for ln in lines if ln.startswith("vn ")], dtype=float)
    faces = [[tuple(int(i) - 1 for i in c.split("//")) for c in ln.split()[1:]]
             for ln in lines if ln.startswith("f ")]
    return v, vn, faces


def test_boxes_mesh_has_each_box_corners_and_outward_counter_clockwise_faces():
    from pydrake.math import RollPitchYaw, RotationMatrix
    rng = np.random.default_rng(0)
    centers = rng.uniform(-2, 2, (3, 3))
    sizes = rng.uniform(0.1, 1.0, (3, 3))
    rotations = np.array([RotationMatrix(RollPitchYaw(rpy)).matrix()
                          for rpy in rng.uniform(-np.pi, np.pi, (3, 3))])
    v, vn, faces = parse_obj(boxes_mesh(centers, sizes, rotations))
    assert v.shape == (24, 3) and vn.shape == (18, 3) and len(faces) == 18
    for b in range(3):
        corners = (BOX_CORNERS * sizes[b]) @ rotations[b].T + centers[b]
        np.testing.assert_allclose(v[8 * b:8 * b + 8], corners, atol=1e-6)
    for face in faces:
        (i0, n), (i1, _), (i2, _), (i3, _) = face
        assert {c[1] for c in face} == {n} and {c[0] // 8 for c in face} == {i0 // 8}
        normal, box = vn[n], i0 // 8
        np.testing.assert_allclose(np.linalg.norm(normal), 1.0, atol=1e-5)
        quad = v[[i0, i1, i2, i3]]
        assert normal @ (quad.mean(axis=0) - centers[box]) > 0  # outward
        assert normal @ np.cross(quad[1] - quad[0], quad[2] - quad[0]) > 0  # CCW from outside
        assert np.abs((quad - quad[0]) @ normal).max() < 1e-5  # planar, normal to the face
    with pytest.raises(ValueError, match="at least one box"):
        boxes_mesh(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3, 3)))
