"""No foot traps at the foot of a riser or a wall (layout.UNDERLAP), nor near hull ends
(layout.MAX_PIECE).

A 2 cm, 1 kg foot sphere starts 3 cm down in the corner at the foot of each riser of the stairs,
of the barrier wall and of the gap's pit walls, is pushed into it for 0.5 s, then lifted with 15 N
(1.5x its weight) for 0.5 s, in a Drake plant with SAP at the training time step. Where two boxes
merely abut (the lower one ending at the riser) the seam holds it below the tread even against a
60 N lift; the tiles' boxes must let it out, as the env builds them (Convex hulls) and as
`simulate` does (Boxes). Discrete rough keeps such seams between raised blocks of different
heights (built in layers, the layers' coincident faces wedged a foot instead). Feet landing near
the end of a long Convex hull sink through it; the tiles' pieces must hold them.
"""
import numpy as np
import pytest
from pydrake.geometry import AddContactMaterial, Box, ProximityProperties, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import (AddMultibodyPlant, CoulombFriction,
                                     ExternallyAppliedSpatialForce, MultibodyPlantConfig)
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.env_instance import box_hull
from leeps_drake.robot import FOOT_RADIUS
from leeps_drake.terrain.generators import make_tile
from leeps_drake.terrain.heightmap import FLOOR_Z
from leeps_drake.terrain.layout import LAYOUT

SINK = 0.03  # [m] below the tread, as the trapped feet of the stairs evaluation
LIFT = 15.0  # [N] upward, after the push


def foot_world(boxes, shape: str = "box"):
    """A foot sphere (1 kg, a free body) among anchored `boxes` ((centre, size, R) triples), SAP
    at dt 0.02: (builder, plant, scene_graph, foot, the boxes' geometry ids), plant finalized.
    shape: "box" (Box geometry) or "hull" (box_hull, as the env's pools)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=0.02, discrete_contact_approximation="sap"), builder)

    def proximity():
        props = ProximityProperties()
        AddContactMaterial(friction=CoulombFriction(1.0, 1.0), properties=props)
        return props

    ids = []
    for k, (c, s, R) in enumerate(boxes):
        if shape == "box":
            ids.append(plant.RegisterCollisionGeometry(
                plant.world_body(), RigidTransform(RotationMatrix(R), c), Box(*s), f"box{k}",
                proximity()))
        else:
            ids.append(plant.RegisterCollisionGeometry(
                plant.world_body(), RigidTransform(), box_hull(c, s, R), f"box{k}", proximity()))
    foot = plant.AddRigidBody("foot", SpatialInertia(1.0, np.zeros(3),
                                                     UnitInertia.SolidSphere(FOOT_RADIUS)))
    plant.RegisterCollisionGeometry(foot, RigidTransform(), Sphere(FOOT_RADIUS), "foot",
                                    proximity())
    plant.Finalize()
    return builder, plant, scene_graph, foot, ids


def foot_after(boxes, start, phases, shape: str = "box", velocity=(0.0, 0.0, 0.0)):
    """Final position of a foot sphere started at `start` among `boxes` ((centre, size, R)
    triples), SAP at dt 0.02, gravity on, under `phases`: (seconds, force (3,) [N]) in turn.
    shape: "box" (Box geometry) or "hull" (box_hull, as the env's pools)."""
    builder, plant, _, foot, _ = foot_world(boxes, shape)
    sim = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    plant.SetFreeBodyPose(context, foot, RigidTransform(np.asarray(start, float)))
    plant.SetFreeBodySpatialVelocity(context, foot,
                                     SpatialVelocity(np.zeros(3), np.asarray(velocity, float)))
    force = ExternallyAppliedSpatialForce()
    force.body_index = foot.index()
    force.p_BoBq_B = np.zeros(3)
    port = plant.get_applied_spatial_force_input_port()
    for seconds, f in phases:
        force.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(f, float))
        port.FixValue(context, [force])
        sim.AdvanceTo(sim.get_context().get_time() + seconds)
    return plant.GetFreeBodyPose(context, foot).translation()


def risers(tile, y: float = 0.3):
    """(x, lower tread z, +1 rising / -1 falling along x) of every step > 5 cm between two
    surfaces (not the pit) of the tile's height map along the line at y; x is the box edge at
    the step."""
    g = tile.grid
    h = tile.height[:, int(round((y - g.y0) / g.resolution))]
    edges = np.concatenate([tile.box_centers[:, 0] - 0.5 * tile.box_sizes[:, 0],
                            tile.box_centers[:, 0] + 0.5 * tile.box_sizes[:, 0]])
    out = []
    for i in np.flatnonzero(np.abs(np.diff(h)) > 0.05):
        lower = min(h[i], h[i + 1])
        if lower < FLOOR_Z + 0.5:
            continue  # the tile's end or a pit
        mid = g.x0 + (i + 0.5) * g.resolution
        out.append((edges[np.argmin(np.abs(edges - mid))], lower, 1 if h[i + 1] > h[i] else -1))
    return out


def push_then_lift(push: float):
    return [(0.5, [push, 0.0, 0.0]), (0.5, [0.0, 0.0, LIFT])]


def test_abutting_boxes_trap_a_foot():
    # The seam the tiles must not have: ground ending at the riser of a step that abuts it.
    step = (np.array([1.65, 0.0, -0.4375]), np.array([0.3, 2.0, 1.125]), np.eye(3))
    seam = [(np.array([0.25, 0.0, -0.5]), np.array([2.5, 2.0, 1.0]), np.eye(3)), step]
    start = [1.5 - FOOT_RADIUS, 0.0, -SINK]
    for lift in (LIFT, 4 * LIFT):
        p = foot_after(seam, start, [(0.5, [20.0, 0.0, 0.0]), (0.5, [0.0, 0.0, lift])])
        assert p[2] < 0.0  # still below the tread it should stand on
    # The same step over unbroken ground lets it out.
    solid = [(np.array([1.0, 0.0, -0.5]), np.array([4.0, 2.0, 1.0]), np.eye(3)), step]
    assert foot_after(solid, start, push_then_lift(20.0))[2] > FOOT_RADIUS


@pytest.mark.parametrize("kind,d,y", [("stairs", 0.5, 0.3), ("stairs", 1.0, 0.3),
                                      ("barrier", 0.3, 0.3), ("gap", 0.2, 0.3)])
@pytest.mark.parametrize("shape", ["box", "hull"])
def test_a_sunk_foot_gets_out_at_every_riser(kind, d, y, shape):
    tile = make_tile(kind, d, np.random.default_rng(0))
    boxes = list(zip(tile.box_centers, tile.box_sizes, tile.box_rotations))
    found = risers(tile, y)
    assert len(found) == {"stairs": 8, "barrier": 2, "gap": 2}[kind]  # the gap: its pit walls
    for x, tread, direction in found:
        start = [x - direction * FOOT_RADIUS, y, tread - SINK]
        for push in (20.0, 80.0):
            p = foot_after(boxes, start, push_then_lift(direction * push), shape)
            assert p[2] > tread + FOOT_RADIUS, (kind, x, direction, push, p)



def drop(boxes, x: float, shape: str, vz: float = -2.0, press: float = 60.0):
    """A foot landing at (x, 0.3) at vz [m/s] and then pressed down by `press` [N] for 0.4 s."""
    return foot_after(boxes, [x, 0.3, FOOT_RADIUS + 0.001], [(0.4, [0.0, 0.0, -press])], shape,
                      velocity=[0.0, 0.0, vz])


def test_a_landing_foot_stays_on_every_piece_near_the_ground_edge():
    xs = np.linspace(0.06, 0.6, 10)  # the first 0.6 m of the ground, which ends at x = 0
    long_ground = [(np.array([4.0, 0.0, -0.5]), np.array([8.0, 2.4, 1.0]), np.eye(3))]
    # One 8 m hull: the feet that land near its end go through it.
    assert sum(drop(long_ground, x, "hull")[2] < -0.03 for x in xs) >= 2
    assert all(drop(long_ground, x, "box")[2] > -0.03 for x in xs)
    tile = make_tile("gap", 0.5, np.random.default_rng(0))  # its run-up ends at the gap's edge
    edge = LAYOUT.run_up
    boxes = list(zip(tile.box_centers, tile.box_sizes, tile.box_rotations))
    for x in edge - xs:
        assert drop(boxes, x, "hull")[2] > -0.03, x


def test_change_shape_does_not_move_a_shape():
    """Why the env pours its tiles as Convex hulls, not Boxes (Drake 1.51): SceneGraph's
    ChangeShape takes a new pose X_FG but contact queries keep the old one. If this starts to
    fail, Drake moves shapes and the env can use exact Boxes."""
    builder, plant, scene_graph, foot, (box,) = foot_world(
        [(np.array([0.0, 0.0, -5.0]), np.ones(3), np.eye(3))])
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    sg_context = scene_graph.GetMyMutableContextFromRoot(context)
    plant.SetFreeBodyPose(plant.GetMyMutableContextFromRoot(context), foot,
                          RigidTransform([0.0, 0.0, 0.01]))
    scene_graph.ChangeShape(sg_context, plant.get_source_id(), box, Box(2.0, 2.0, 1.0),
                            RigidTransform([0.0, 0.0, -0.5]))  # its top at z = 0, under the foot
    query = scene_graph.get_query_output_port().Eval(sg_context)
    assert query.inspector().GetPoseInFrame(box).translation()[2] == pytest.approx(-0.5)
    assert query.GetPoseInWorld(box).translation()[2] == pytest.approx(-5.0)  # not moved
    assert len(query.ComputePointPairPenetration()) == 0  # so the foot touches nothing
