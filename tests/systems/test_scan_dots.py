"""Scan dots: layout, the batched fast path, and ScanDotSensor on hand-built and generated scenes.

Value convention under test: terrain = base_z - ground_height (clipped), apex = ceiling - base_z.
"""
import importlib.util

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.common import MemoryFile
from pydrake.geometry import Box, Convex, HalfSpace, InMemoryMesh, Sphere
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.systems.scan_dots import (ScanDotConfig, ScanGrid, add_scan_dot_sensor,
                                           apex_scan, scan_points, terrain_scan)
from leeps_drake.terrain.heightmap import FLOOR_SIZE, FLOOR_Z, GridSpec
from leeps_drake.terrain.tile import TILE_GRID

FRICTION = CoulombFriction(1.0, 1.0)
BASE_Z = 0.3  # [m]


def _box_obj(size) -> Convex:
    """A Convex 8-vertex hull of a box of full `size`, from in-memory OBJ text."""
    h = 0.5 * np.asarray(size)
    text = "".join(f"v {sx * h[0]} {sy * h[1]} {sz * h[2]}\n"
                   for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)) + "f 1 2 3\n"
    return Convex(InMemoryMesh(mesh_file=MemoryFile(text, ".obj", "box.obj")))


def _scene(boxes, *, floor=True, config=None, grid=TILE_GRID, convex=False, floor_z=FLOOR_Z):
    """A plain plant: boxes (lo_xyz, hi_xyz) on the world, a free 'base' body with its own
    collision box, a sensor on it. Returns (diagram, context, plant, scene_graph, sensor, ids)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.01)
    ids = []
    for k, (lo, hi) in enumerate(boxes):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        shape = _box_obj(hi - lo) if convex else Box(*(hi - lo))
        ids.append(plant.RegisterCollisionGeometry(
            plant.world_body(), RigidTransform(0.5 * (lo + hi)), shape, f"box{k}", FRICTION))
    if floor:
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0, 0, FLOOR_Z]),
                                        HalfSpace(), "floor", FRICTION)
    base = plant.AddRigidBody("base", SpatialInertia.SolidBoxWithMass(1.0, 0.3, 0.2, 0.1))
    plant.RegisterCollisionGeometry(base, RigidTransform(), Box(0.3, 0.2, 0.1), "base", FRICTION)
    plant.Finalize()
    sensor = add_scan_dot_sensor(builder, plant, scene_graph, base, config or ScanDotConfig(),
                                 grid=grid, floor_z=floor_z)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return diagram, context, plant, scene_graph, sensor, ids


def _read(scene, xyz=(0.0, 0.0, BASE_Z), yaw=0.0):
    diagram, context, plant, _, sensor, _ = scene
    plant.SetFreeBodyPose(plant.GetMyContextFromRoot(context), plant.GetBodyByName("base"),
                          RigidTransform(RollPitchYaw(0, 0, yaw), list(xyz)))
    sc = sensor.GetMyContextFromRoot(context)
    return (sensor.GetOutputPort("terrain_scan").Eval(sc).copy(),
            sensor.GetOutputPort("apex_scan").Eval(sc).copy())


SLAB = ([-2.0, -2.0, FLOOR_Z], [3.0, 2.0, 0.0])  # walkable ground, top at z = 0


def test_layout_counts_and_yaml_round_trip():
    terrain, apex = scan_points(ScanDotConfig())
    assert terrain.shape == (91 + 117, 2) and apex.shape == (27 + 6, 2)
    dropped, _ = scan_points(ScanDotConfig(drop_overlap=True))
    assert len(dropped) == 208 - 15  # coarse x in {-0.2..0.6} x y in {-0.2, 0, 0.2}
    cfg = ScanDotConfig(apex_max=0.8, terrain_grids=[ScanGrid(0.0, 0.3, 0.0, 0.0, 0.1)])
    back = yaml_load_typed(schema=ScanDotConfig, data=yaml_dump_typed(cfg))
    assert back == cfg and len(scan_points(back)[0]) == 4


def test_fast_path_batched_yaw_and_saturation():
    grid = GridSpec(-2.0, -2.0, 81, 81, 0.05)
    xs = grid.xs[:, None] + 0 * grid.ys[None, :]
    maps = np.stack([np.zeros((81, 81)), np.where(xs > 0.5, 0.2, 0.0)])  # env 1: step at x 0.5
    pts = np.array([[1.0, 0.0], [0.0, 1.0]])
    xyz = np.array([[0.0, 0.0, BASE_Z], [0.0, 0.0, BASE_Z]])
    out = terrain_scan(maps, grid, xyz, [0.0, np.pi / 2], pts)
    np.testing.assert_allclose(out, [[0.3, 0.3], [0.3, 0.3]])  # env 1 yawed: both points x<=0
    out = terrain_scan(maps, grid, xyz, [0.0, 0.0], pts)
    np.testing.assert_allclose(out[1], [0.1, 0.3])
    ceil = np.full((2, 81, 81), np.inf)
    ceil[1, 50:, :] = 0.5
    np.testing.assert_allclose(apex_scan(ceil, grid, xyz, [0.0, 0.0], pts), [[1, 1], [0.2, 1]])


def test_barrier_ahead_reads_its_height():
    # Wall 0.5 m tall, 0.2 m thick, centred 0.8 m ahead, 1 m wide: reads 0.3 - 0.5 = -0.2.
    scene = _scene([SLAB, ([0.7, -0.5, FLOOR_Z], [0.9, 0.5, 0.5])])
    terrain, _ = _read(scene)
    pts = scene[4].terrain_points
    on_wall = (np.abs(pts[:, 0] - 0.8) < 1e-6) & (np.abs(pts[:, 1]) <= 0.4 + 1e-6)
    assert on_wall.sum() == 5
    np.testing.assert_allclose(terrain[on_wall], BASE_Z - 0.5, atol=0.01)
    np.testing.assert_allclose(terrain[~on_wall], BASE_Z, atol=0.01)
    sensor, context = scene[4], scene[1]
    p_W = sensor.GetOutputPort("scan_points_W").Eval(sensor.GetMyContextFromRoot(context))
    p_W = p_W.reshape(-1, 3)
    assert p_W.shape == (208 + 33, 3)
    np.testing.assert_allclose(p_W[:208][on_wall, 2], 0.5, atol=0.01)
    np.testing.assert_allclose(p_W[:208, :2], pts, atol=1e-12)  # base at the origin, yaw 0
    np.testing.assert_allclose(p_W[208:, 2], BASE_Z + 1.0)  # open sky drawn at apex_max


def test_tunnel_apex_reads_the_ceiling():
    # A floating box with its underside at 0.3 m over x 0.25..1.5; base crouched at 0.2 m.
    scene = _scene([SLAB, ([0.25, -0.5, 0.3], [1.5, 0.5, 0.5])])
    terrain, apex = _read(scene, xyz=(0.0, 0.0, 0.2))
    pts = scene[4].apex_points
    under = pts[:, 0] > 0.25
    np.testing.assert_allclose(apex[under], 0.3 - 0.2, atol=0.01)
    np.testing.assert_allclose(apex[~under], 1.0)  # open sky saturates at apex_max
    np.testing.assert_allclose(terrain, 0.2, atol=0.01)  # the ground, not the bar


def test_leaving_a_tunnel_the_rear_apex_dots_still_see_the_roof():
    # The roof ends 0.1 m behind the base: the trunk's rear (to x = -0.13) is still under it.
    scene = _scene([SLAB, ([-1.5, -0.5, 0.3], [-0.1, 0.5, 0.5])])
    _, apex = _read(scene, xyz=(0.0, 0.0, 0.2))
    pts = scene[4].apex_points
    behind = pts[:, 0] < -0.1
    assert behind.sum() == 6  # both rear rows of the default apex grids
    np.testing.assert_allclose(apex[behind], 0.3 - 0.2, atol=0.01)
    np.testing.assert_allclose(apex[~behind], 1.0)  # ahead: open sky


def test_gap_reads_the_pit():
    slabs = [([-2, -2, FLOOR_Z], [0.5, 2, 0.0]), ([1.1, -2, FLOOR_Z], [3, 2, 0.0])]
    cfg = ScanDotConfig(terrain_max=2.0)
    pts = scan_points(cfg)[0]
    in_gap = (pts[:, 0] > 0.5) & (pts[:, 0] < 1.1)
    terrain, _ = _read(_scene(slabs, config=cfg))
    np.testing.assert_allclose(terrain[in_gap], BASE_Z - FLOOR_Z, atol=0.01)  # floor at -1
    np.testing.assert_allclose(terrain[~in_gap], BASE_Z, atol=0.01)
    terrain, _ = _read(_scene(slabs))  # default clip: saturates at terrain_max = 1
    np.testing.assert_allclose(terrain[in_gap], 1.0)


def test_foreign_diagram_one_box_no_floor_own_grid():
    # Not our terrain: one box by hand on a ground taken as z = 0 (floor_z), a small grid, and
    # the base body's own collision box (not anchored: ignored).
    grid = GridSpec(-1.0, -1.0, 61, 41, 0.05)
    scene = _scene([([0.31, -0.31, 0.0], [0.69, 0.31, 0.1])], floor=False, grid=grid,
                   floor_z=0.0)
    terrain, apex = _read(scene, xyz=(0.0, 0.0, 0.6))
    pts = scene[4].terrain_points
    on_box = (pts[:, 0] > 0.3) & (pts[:, 0] < 0.7) & (np.abs(pts[:, 1]) < 0.3)
    np.testing.assert_allclose(terrain[on_box], 0.5, atol=0.01)
    np.testing.assert_allclose(terrain[~on_box], 0.6, atol=0.01)
    np.testing.assert_allclose(apex, 1.0)
    # Yawed 90 deg (facing +y): the box is now to the right (-y in the yaw frame).
    terrain, _ = _read(scene, xyz=(0.0, 0.0, 0.6), yaw=np.pi / 2)
    right = (pts[:, 1] < -0.3) & (pts[:, 1] > -0.7) & (np.abs(pts[:, 0]) < 0.3)
    assert right.sum() >= 6
    np.testing.assert_allclose(terrain[right], 0.5, atol=0.01)
    np.testing.assert_allclose(terrain[~right], 0.6, atol=0.01)


def test_unsupported_anchored_shape_is_named():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.01)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), Sphere(0.5), "rock",
                                    FRICTION)
    base = plant.AddRigidBody("base", SpatialInertia.SolidBoxWithMass(1.0, 0.3, 0.2, 0.1))
    plant.Finalize()
    sensor = add_scan_dot_sensor(builder, plant, scene_graph, base)
    context = builder.Build().CreateDefaultContext()
    with pytest.raises(ValueError, match="'rock' is a Sphere"):
        sensor.GetOutputPort("terrain_scan").Eval(sensor.GetMyContextFromRoot(context))


@pytest.mark.parametrize("convex", [False, True])
def test_change_shape_re_rasterizes(convex):
    scene = _scene([SLAB, ([0.7, -0.5, FLOOR_Z], [0.9, 0.5, 0.2])], convex=convex)
    _, context, plant, scene_graph, sensor, ids = scene
    pts = sensor.terrain_points
    ahead = (np.abs(pts[:, 0] - 0.8) < 1e-6) & (np.abs(pts[:, 1]) <= 0.4 + 1e-6)
    np.testing.assert_allclose(_read(scene)[0][ahead], BASE_Z - 0.2, atol=0.01)
    # 1.4 m tall, re-centred so it still stands on the floor: top at 0.4.
    size = [0.2, 1.0, 1.4]
    scene_graph.ChangeShape(scene_graph.GetMyMutableContextFromRoot(context),
                            plant.get_source_id(), ids[1],
                            _box_obj(size) if convex else Box(*size),
                            RigidTransform([0.8, 0.0, FLOOR_Z + 0.7]))
    np.testing.assert_allclose(_read(scene)[0][ahead], BASE_Z - 0.4, atol=0.01)
    # A fresh context still has the registered shape.
    fresh = (scene[0], scene[0].CreateDefaultContext()) + scene[2:]
    np.testing.assert_allclose(_read(fresh)[0][ahead], BASE_Z - 0.2, atol=0.01)


HAVE_GENERATORS = all(importlib.util.find_spec(f"leeps_drake.terrain.{m}") is not None
                      for m in ("generators", "drake_geometry"))
KINDS = ("flat", "rough", "slope", "stairs", "rock_jumbles", "stepping_stones", "tunnel",
         "barrier", "gap", "log_bridge", "course")


@pytest.mark.skipif(not HAVE_GENERATORS,
                    reason="leeps_drake.terrain.generators / drake_geometry not written yet")
@pytest.mark.parametrize("difficulty", [0.0, 0.5, 1.0])
def test_generated_barrier_and_tunnel_tiles(difficulty):
    from leeps_drake.terrain.generators import make_tile
    cfg = ScanDotConfig()
    terrain_pts, apex_pts = scan_points(cfg)
    barrier = make_tile("barrier", difficulty, np.random.default_rng(1))
    tops = barrier.box_centers[:, 2] + 0.5 * barrier.box_sizes[:, 2]
    x_bar = barrier.box_centers[np.argmax(tops), 0]
    terrain, _ = _read(_tile_diagram(barrier, cfg, False), (x_bar - 0.8, 0.0, BASE_Z))
    ahead = np.flatnonzero(np.all(np.abs(terrain_pts - [0.8, 0.0]) < 1e-9, axis=1))
    np.testing.assert_allclose(terrain[ahead], BASE_Z - barrier.critical_dimension, atol=0.01)
    tunnel = make_tile("tunnel", difficulty, np.random.default_rng(1))
    bottoms = tunnel.box_centers[:, 2] - 0.5 * tunnel.box_sizes[:, 2]
    roof = bottoms > 0.0  # the floating roof (in pieces); its underside is the clearance
    x0 = np.min(tunnel.box_centers[roof, 0] - 0.5 * tunnel.box_sizes[roof, 0])
    x1 = np.max(tunnel.box_centers[roof, 0] + 0.5 * tunnel.box_sizes[roof, 0])
    base_z = 0.5 * tunnel.critical_dimension
    _, apex = _read(_tile_diagram(tunnel, cfg, False), (0.5 * (x0 + x1) - 0.3, 0.0, base_z))
    under = (apex_pts[:, 0] - 0.3) < 0.5 * (x1 - x0) - 0.05
    np.testing.assert_allclose(apex[under], tunnel.critical_dimension - base_z, atol=0.01)


def _tile_diagram(tile, cfg, convex):
    """The tile via add_tile_geometry (Box), or its boxes as Convex hulls plus the floor."""
    from leeps_drake.terrain.drake_geometry import add_tile_geometry
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.01)
    if convex:
        for k, (c, size, R) in enumerate(zip(tile.box_centers, tile.box_sizes,
                                             tile.box_rotations)):
            plant.RegisterCollisionGeometry(plant.world_body(),
                                            RigidTransform(RotationMatrix(R), c),
                                            _box_obj(size), f"hull{k}", FRICTION)
        # A box floor like drake_geometry's (heightmap.FLOOR_SIZE says why not a HalfSpace).
        plant.RegisterCollisionGeometry(plant.world_body(),
                                        RigidTransform([0, 0, FLOOR_Z - 0.5]),
                                        Box(FLOOR_SIZE, FLOOR_SIZE, 1.0), "floor", FRICTION)
    else:
        add_tile_geometry(plant, tile, friction=1.0)
    base = plant.AddRigidBody("base", SpatialInertia.SolidBoxWithMass(1.0, 0.3, 0.2, 0.1))
    plant.Finalize()
    sensor = add_scan_dot_sensor(builder, plant, scene_graph, base, cfg, grid=tile.grid)
    diagram = builder.Build()
    return diagram, diagram.CreateDefaultContext(), plant, scene_graph, sensor, None


@pytest.mark.skipif(not HAVE_GENERATORS,
                    reason="leeps_drake.terrain.generators / drake_geometry not written yet")
@pytest.mark.parametrize("kind", KINDS)
def test_fast_path_matches_query_object_path(kind):
    from leeps_drake.terrain.generators import make_tile
    rng = np.random.default_rng(7)
    cfg = ScanDotConfig()
    terrain_pts, apex_pts = scan_points(cfg)
    for difficulty in (0.0, 0.5, 1.0):
        tile = make_tile(kind, difficulty, rng)
        start, yaw0 = tile.start_xyz_yaw[:3], tile.start_xyz_yaw[3]
        # Bases from the start to the target (the ground z of the start, 0.3 m up), yawed.
        poses = [(start + f * (tile.target - start) * [1, 1, 0] + [0.0, 0.0, BASE_Z],
                  yaw0 + dyaw) for f, dyaw in zip(np.linspace(0, 1, 5), (0, .3, -.5, .2, -.1))]
        for convex in ((False, True) if difficulty == 1.0 else (False,)):
            scene = _tile_diagram(tile, cfg, convex)
            for xyz, yaw in poses:
                terrain, apex = _read(scene, xyz, yaw)
                xyz_, yaw_ = xyz[None], np.array([yaw])
                what = f"{kind} d={difficulty} {'Convex' if convex else 'Box'} at {xyz}"
                np.testing.assert_allclose(
                    terrain, terrain_scan(tile.height, tile.grid, xyz_, yaw_, terrain_pts)[0],
                    atol=0.01, err_msg=what + " terrain")
                np.testing.assert_allclose(
                    apex, apex_scan(tile.ceiling, tile.grid, xyz_, yaw_, apex_pts)[0],
                    atol=0.01, err_msg=what + " apex")
