"""EnvWorld's terrain pools: a new tile reshapes only the slots that change, and the world's
proximity (and perception) geometry is exactly the tile's boxes afterwards, read back from
Drake's inspector."""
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


def world_boxes(world: EnvWorld, k: int, visual: bool = False) -> list[tuple]:
    """Robot k's unparked pool hulls (or their perception twins), sorted, in its tile frame."""
    inspector = world.scene_graph.get_query_output_port().Eval(world.sg_context).inspector()
    pool = world._visual_pools[k] if visual else world._pools[k]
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


def test_perception_twins_follow_their_collision_boxes():
    world = EnvWorld(SceneConfig(), [32], depth=DepthCameraConfig())
    for kind in ("stairs", "gap"):
        tile = make_tile(kind, 0.5, np.random.default_rng(1))
        world.set_tile(0, tile)
        assert world_boxes(world, 0, visual=True) == world_boxes(world, 0) == tile_boxes(tile)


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
