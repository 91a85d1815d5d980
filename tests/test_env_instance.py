"""EnvWorld's terrain pools: a new tile reshapes only the slots that change, and the world's
proximity geometry (and the cameras' mesh) is exactly the tile's boxes afterwards, read back
from Drake's inspector."""
import dataclasses

import numpy as np
import pytest

from leeps_drake.config import SceneConfig
from leeps_drake.env_instance import PARK_Z, EnvWorld, box_hull, box_keys
from leeps_drake.systems.depth_camera import DepthCameraConfig
from leeps_drake.terrain.generators import make_tile


def hull_corners(shape, offset) -> np.ndarray:
    h = shape.GetConvexHull()
    return np.array([h.vertex(i) for i in range(h.num_vertices())]) - offset


def corner_key(corners: np.ndarray) -> tuple:
    return tuple(np.round(np.sort(corners.ravel()), 9))


def world_boxes(world: EnvWorld, k: int) -> list[tuple]:
    """Robot k's unparked pool hulls, sorted, in its tile frame."""
    inspector = world.scene_graph.get_query_output_port().Eval(world.sg_context).inspector()
    pool = world._pools[k]
    hulls = [hull_corners(inspector.GetShape(gid), world.offsets[k]) for gid in pool]
    return sorted(corner_key(c) for c in hulls if c[:, 2].max() > PARK_Z + 1.0)


def tile_boxes(tile) -> list[tuple]:
    return sorted(corner_key(hull_corners(box_hull(c, s, r), 0.0)) for c, s, r in
                  zip(tile.box_centers, tile.box_sizes, tile.box_rotations))


def counting_reshapes(world: EnvWorld) -> list:
    reshaped = []
    reshape = world._reshape

    def counting(k, j, shape):
        reshaped.append((k, j))
        reshape(k, j, shape)

    world._reshape = counting
    return reshaped


def test_a_new_tile_reshapes_only_changed_slots_and_the_world_holds_exactly_its_boxes():
    world = EnvWorld(SceneConfig(), [64, 24])
    reshaped = counting_reshapes(world)
    rng = np.random.default_rng(3)
    tiles = [make_tile("stairs", 0.3, rng), make_tile("stairs", 0.3, rng),
             make_tile("stairs", 0.6, rng), make_tile("gap", 0.5, rng),
             make_tile("rock_jumbles", 0.5, rng), make_tile("flat", 0.0, rng),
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
        kept = len(set(box_keys(prev)) & set(box_keys(tile)))  # no tile here repeats a box
        # Reshaped: each new box once, plus each stale slot that no new box took (parked).
        assert len(reshaped) == max(tile.num_boxes, prev.num_boxes) - kept
    assert reshaped == []  # flat after flat: every box already in place


def test_a_box_listed_twice_gets_two_slots_and_both_leave_with_it():
    world = EnvWorld(SceneConfig(), [40])
    flat = make_tile("flat", 0.0, np.random.default_rng(0))
    first = (flat.box_centers[:1], flat.box_sizes[:1], flat.box_rotations[:1])
    twice = dataclasses.replace(flat, **{name: np.concatenate([a[:1], a]) for name, a in zip(
        ("box_centers", "box_sizes", "box_rotations"), first)})
    stairs = make_tile("stairs", 0.5, np.random.default_rng(0))
    for tile in (twice, stairs, twice, flat):
        world.set_tile(0, tile)
        assert len(world_boxes(world, 0)) == tile.num_boxes
        assert world_boxes(world, 0) == tile_boxes(tile)


def mesh_corners(world: EnvWorld, k: int) -> np.ndarray:
    """(boxes, 24) each box's corners of robot k's perception mesh, sorted, in its tile frame."""
    cams = world.cameras
    inspector = cams.scene_graph.get_query_output_port().Eval(cams.sg_context).inspector()
    text = inspector.GetShape(cams.mesh_id(k)).source().in_memory().mesh_file.contents()
    v = np.array([line.split()[1:] for line in text.decode().splitlines()
                  if line.startswith("v ")], dtype=float)
    return np.sort((v.reshape(-1, 8, 3) - world.offsets[k]).reshape(-1, 24), axis=1)


def tile_corners(tile) -> np.ndarray:
    return np.sort(np.array([hull_corners(box_hull(c, s, r), 0.0).ravel() for c, s, r in
                             zip(tile.box_centers, tile.box_sizes, tile.box_rotations)]), axis=1)


def same_boxes(a: np.ndarray, b: np.ndarray, tol: float = 2e-6) -> bool:
    """Whether two (n, 24) sets of box corners are the same boxes within tol [m] (the OBJ's
    rounding), in any order."""
    if a.shape != b.shape:
        return False
    a, b = a[np.lexsort(a.T[::-1])], b[np.lexsort(b.T[::-1])]
    return bool(np.abs(a - b).max() < tol)


def test_the_cameras_see_exactly_the_tile_as_one_mesh_after_set_tile_and_restore_pool():
    world = EnvWorld(SceneConfig(), [32, 48], depth=DepthCameraConfig())
    assert world.cameras.num_robots == 2
    for kind in ("stairs", "gap", "stepping_stones"):
        tile = make_tile(kind, 0.5, np.random.default_rng(1))
        world.set_tile(0, tile)
        assert world_boxes(world, 0) == tile_boxes(tile)
        assert same_boxes(mesh_corners(world, 0), tile_corners(tile))
        assert not same_boxes(mesh_corners(world, 1), tile_corners(tile))  # robot 1 unchanged
    # Another world rebuilt from the pool layout shows the same tile.
    other = EnvWorld(SceneConfig(), [32, 48], depth=DepthCameraConfig())
    other.restore_pool(0, tile, world.pool_layout(0, tile))
    assert same_boxes(mesh_corners(other, 0), tile_corners(tile))


def test_a_tile_the_cameras_already_see_is_not_meshed_again(monkeypatch):
    import leeps_drake.env_cameras as env_cameras
    meshed = []
    mesh = env_cameras.boxes_mesh
    monkeypatch.setattr(env_cameras, "boxes_mesh", lambda *a: meshed.append(1) or mesh(*a))
    world = EnvWorld(SceneConfig(), [32], depth=DepthCameraConfig())
    meshed.clear()
    world.set_tile(0, make_tile("flat", 0.0, np.random.default_rng(1)))
    world.set_tile(0, make_tile("flat", 0.0, np.random.default_rng(2)))  # flat: the same boxes
    assert len(meshed) == 1
    world.set_tile(0, make_tile("stairs", 0.5, np.random.default_rng(1)))
    assert len(meshed) == 2


def test_terrain_boxes_carry_no_hydroelastic_defaults_for_changeshape_to_copy():
    """With compliance 'undefined' no contact reads a hydroelastic modulus or resolution hint;
    a shape carrying them is filed for deformable contact on every ChangeShape (EnvWorld)."""
    world = EnvWorld(SceneConfig(), [32])
    world.set_tile(0, make_tile("stairs", 0.5, np.random.default_rng(1)))
    inspector = world.scene_graph.get_query_output_port().Eval(world.sg_context).inspector()
    for g in world._pools[0] + world._foot_geoms[0]:
        props = inspector.GetProximityProperties(g)
        assert not props.HasProperty("hydroelastic", "resolution_hint")
        assert not props.HasProperty("hydroelastic", "hydroelastic_modulus")
        assert props.HasProperty("material", "coulomb_friction")


def test_an_episodes_friction_is_the_combined_foot_terrain_coefficient_on_any_terrain():
    """physics.friction is the terrain's; a robot's feet get the coefficient that makes Drake's
    combined 2ab/(a+b) the episode's friction against it."""
    from leeps_drake.config import PhysicsConfig
    terrain = 0.8
    world = EnvWorld(SceneConfig(physics=PhysicsConfig(friction=terrain)), [32])
    world.set_dynamics(0, added_mass=0.0, motor_strength=np.ones(12), friction=0.6)
    inspector = world.scene_graph.get_query_output_port().Eval(world.sg_context).inspector()
    mu = lambda g: inspector.GetProximityProperties(g).GetProperty(  # noqa: E731
        "material", "coulomb_friction").static_friction()
    assert mu(world._pools[0][0]) == terrain
    for g in world._foot_geoms[0]:
        assert 2 * mu(g) * terrain / (mu(g) + terrain) == pytest.approx(0.6)


@pytest.mark.parametrize("mode", ["scaled", "point"])
def test_added_trunk_mass_scales_the_inertia_or_keeps_it_as_a_point_payload(mode):
    """+3 kg on robot 0's trunk: its mass is nominal + 3 either way; its rotational inertia
    about its COM grows by the mass ratio ("scaled", Drake's SetMass) or stays ("point",
    legged_gym's payload); robot 1 keeps its nominal trunk; the COM does not move."""
    world = EnvWorld(SceneConfig(), [8, 8], added_mass_inertia=mode)
    body = world.handles[0].base_body
    nominal = body.default_spatial_inertia()
    world.set_dynamics(0, added_mass=3.0, motor_strength=np.ones(12), friction=1.0)
    M = body.CalcSpatialInertiaInBodyFrame(world.plant_context)
    m0 = nominal.get_mass()
    assert M.get_mass() == pytest.approx(m0 + 3.0)
    np.testing.assert_allclose(M.get_com(), nominal.get_com(), atol=1e-12)
    central = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    central0 = nominal.Shift(nominal.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    ratio = (m0 + 3.0) / m0 if mode == "scaled" else 1.0
    np.testing.assert_allclose(central, ratio * central0, rtol=1e-9, atol=1e-12)
    other = world.handles[1].base_body.CalcSpatialInertiaInBodyFrame(world.plant_context)
    assert other.get_mass() == pytest.approx(m0)
    with pytest.raises(ValueError, match="unknown added_mass_inertia 'heavy'"):
        EnvWorld(SceneConfig(), [8], added_mass_inertia="heavy")


def test_a_frame_follows_the_state_written_or_stepped_since_the_last_one():
    """EnvCameras copies the physics world's positions in only when the world's state changed
    (a write or a physics step); every such change shows in the next frame."""
    from leeps_drake.env_instance import standing_q
    world = EnvWorld(SceneConfig(), [32], depth=DepthCameraConfig())
    tile = make_tile("flat", 0.0, np.random.default_rng(1))
    world.set_tile(0, tile)
    x, y, z, _ = tile.start_xyz_yaw
    world.set_state(0, standing_q([x, y, z + 0.30]), np.zeros(18))
    low = world.render_depth(0)
    np.testing.assert_array_equal(world.render_depth(0), low)  # nothing changed
    world.set_state(0, standing_q([x, y, z + 0.60]), np.zeros(18))
    high = world.render_depth(0)
    bottom = np.s_[-1, low.shape[1] // 2]  # the image's lowest ray meets the ground near
    assert high[bottom] > low[bottom] + 0.2  # 30 cm higher: the ground is farther away
    world.step(np.zeros((1, 12)), 0.02)  # falls for one physics step
    assert not np.array_equal(world.render_depth(0), high)


def test_each_robot_of_a_world_sees_its_own_tile_and_pitch_as_a_world_of_one_would():
    """The K robots of a world share one camera robot (EnvCameras): robot k's frame is the one
    a one-robot world renders in its state, camera pitch included, whichever robot rendered
    before it."""
    from leeps_drake.env_instance import standing_q
    tiles = [make_tile("stairs", 0.6, np.random.default_rng(1)),
             make_tile("barrier", 0.5, np.random.default_rng(2))]
    many = EnvWorld(SceneConfig(), [96, 96], depth=DepthCameraConfig())
    singles = [EnvWorld(SceneConfig(), [96], depth=DepthCameraConfig()) for _ in tiles]
    for k, tile in enumerate(tiles):
        x, y, z, yaw = tile.start_xyz_yaw
        q = standing_q([x, y, z + 0.35], yaw + 0.2 * k)
        for world, j in ((many, k), (singles[k], 0)):
            world.set_tile(j, tile)
            world.set_state(j, q, np.zeros(18))
            world.set_camera_pitch(j, 0.4 + 0.2 * k)
    alone = [w.render_depth(0) for w in singles]
    for k in (0, 1, 0, 1, 1):
        np.testing.assert_allclose(many.render_depth(k), alone[k], atol=1e-4)
    assert not np.allclose(alone[0], alone[1], atol=0.05)  # two different views
    # A robot whose pitch was never set keeps the mount's, whatever another robot's camera did.
    x, y, z, yaw = tiles[1].start_xyz_yaw
    q = standing_q([x, y, z + 0.35], yaw)
    fresh = EnvWorld(SceneConfig(), [96, 96], depth=DepthCameraConfig())
    default = EnvWorld(SceneConfig(), [96], depth=DepthCameraConfig())
    for world, ks in ((fresh, (0, 1)), (default, (0,))):
        for j in ks:
            world.set_tile(j, tiles[1])
            world.set_state(j, q, np.zeros(18))
    fresh.set_camera_pitch(0, 0.9)
    fresh.render_depth(0)
    np.testing.assert_allclose(fresh.render_depth(1), default.render_depth(0), atol=1e-4)


def test_the_camera_robot_draws_only_what_its_camera_can_see(monkeypatch):
    """EnvCameras keeps the perception role of the front legs below the hips only; with every
    visual kept the frames are the same, in poses from anywhere in the joint limits."""
    import leeps_drake.env_cameras as env_cameras
    from leeps_drake.env_instance import standing_q
    from leeps_drake.robot import Q_LOWER, Q_UPPER
    few = EnvWorld(SceneConfig(), [96], depth=DepthCameraConfig())
    monkeypatch.setattr(env_cameras, "IN_VIEW", tuple(
        b.name() for b in (few.plant.get_body(i) for i in few.plant.GetBodyIndices(
            few.handles[0].model))))
    every = EnvWorld(SceneConfig(), [96], depth=DepthCameraConfig())

    def robot_visuals(world):
        from pydrake.geometry import Role
        sg = world.cameras.scene_graph
        inspector = sg.model_inspector()
        return sum(1 for g in inspector.GetAllGeometryIds(Role.kPerception)
                   if inspector.GetFrameId(g) != sg.world_frame_id())
    assert (robot_visuals(few), robot_visuals(every)) == (6, 17)
    tile = make_tile("stairs", 0.5, np.random.default_rng(3))
    rng = np.random.default_rng(0)
    x, y, z, _ = tile.start_xyz_yaw
    for world in (few, every):
        world.set_tile(0, tile)
    for i in range(12):
        q = standing_q([x, y, z + 0.4], rng.uniform(-1, 1), rng.uniform(Q_LOWER, Q_UPPER))
        pitch = rng.uniform(-0.6, 0.6)  # the trunk nosed down or up
        q[0:4] = [np.cos(0.5 * pitch) * q[0], -np.sin(0.5 * pitch) * q[3],
                  np.sin(0.5 * pitch) * q[0], np.cos(0.5 * pitch) * q[3]]
        camera = rng.uniform(-0.1, 0.1)  # past the +-5 deg of the training envs
        for world in (few, every):
            world.set_state(0, q, np.zeros(18))
            world.set_camera_pitch(0, camera)
        np.testing.assert_array_equal(few.render_depth(0), every.render_depth(0))
