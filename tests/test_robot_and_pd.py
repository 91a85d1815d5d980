"""The A1 model, add_a1 and the PD controller on flat ground."""
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.geometry import AddContactMaterial, HalfSpace, ProximityProperties
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (AddMultibodyPlant, CoulombFriction,
                                     MultibodyPlantConfig)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.config import PhysicsConfig
from leeps_drake.robot import (DEFAULT_Q, FOOT_NAMES, JOINT_NAMES, TOTAL_MASS, add_a1,
                               standing_positions)
from leeps_drake.systems.pd_controller import PdConfig, add_pd_controller, joint_targets

PARAMS = Path(__file__).resolve().parents[1] / ".." / "shared" / "reference" / "a1_parameters.yaml"


def _flat_world(dt, pd=PdConfig(), gravity=True,
                near_rigid=PhysicsConfig().sap_near_rigid_threshold):
    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=dt, discrete_contact_approximation="sap",
        sap_near_rigid_threshold=near_rigid), builder)
    h = add_a1(plant, kp=pd.kp, kd=pd.kd)
    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(1.0, 1.0), properties=props)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(), "ground",
                                    props)
    if not gravity:
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    ctl = add_pd_controller(builder, plant, h, pd)
    builder.ExportInput(ctl.get_input_port(), "action")
    diagram = builder.Build()
    return diagram, plant, h


def test_mass_and_joint_order():
    _, plant, h = _flat_world(0.01)
    mass = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(h.model))
    assert mass == pytest.approx(TOTAL_MASS, abs=1e-6)
    assert abs(mass - 12.5) < 0.1
    assert plant.num_actuators() == 12
    assert tuple(j.name() for j in h.joints) == JOINT_NAMES
    # Actuator order of the model instance is the policy order (the desired-state port uses it).
    act_joints = [plant.get_joint_actuator(i).joint().name()
                  for i in plant.GetJointActuatorIndices(h.model)]
    assert tuple(act_joints) == JOINT_NAMES


def test_default_pose_feet_match_parameter_fk():
    _, plant, h = _flat_world(0.01)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, standing_positions(plant, h, [0, 0, 0]))
    feet = {f.name(): plant.EvalBodyPoseInWorld(ctx, f).translation() for f in h.foot_bodies}
    if PARAMS.is_file():
        p = yaml.safe_load(PARAMS.read_text())
        derived = p["nominal_pose"]["derived_foot_positions_in_base_frame_at_legged_gym_default_angles"]
        for name in FOOT_NAMES:
            leg = name.split("_")[0]
            expected = derived[leg]
            np.testing.assert_allclose(feet[name], expected, atol=2e-4)
    # Independent hand FK of the front-left leg (hip at (0.183, 0.047), thigh offset 0.08505).
    q_hip, q_th, q_ca = DEFAULT_Q[:3]
    x = -0.2 * np.sin(q_th) - 0.2 * np.sin(q_th + q_ca)
    z_leg = -0.2 * np.cos(q_th) - 0.2 * np.cos(q_th + q_ca)
    y = 0.08505 * np.cos(q_hip) - z_leg * np.sin(q_hip)
    z = 0.08505 * np.sin(q_hip) + z_leg * np.cos(q_hip)
    np.testing.assert_allclose(feet["FL_foot"], [0.183 + x, 0.047 + y, z], atol=1e-9)


def test_joint_targets_clip_and_scale():
    cfg = PdConfig(action_scale=0.25, action_clip=4.8)
    np.testing.assert_allclose(joint_targets(np.zeros(12), cfg), DEFAULT_Q)
    q = joint_targets(np.full(12, 100.0), cfg)
    assert np.all(q <= DEFAULT_Q + 1.2 + 1e-12)


def _dropped_standing(dt, height):
    """The A1 in its default pose dropped from `height` with zero actions: (sim, plant, its
    context, handles)."""
    diagram, plant, h = _flat_world(dt)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(ctx)
    plant.SetPositions(pc, standing_positions(plant, h, [0, 0, height]))
    diagram.get_input_port(0).FixValue(ctx, np.zeros(12))
    return sim, plant, pc, h


@pytest.mark.parametrize("dt", [0.005, 0.01, 0.02])
def test_stands_for_5s(dt):
    sim, plant, pc, h = _dropped_standing(dt, 0.32)
    sim.AdvanceTo(1.0)
    settled = plant.EvalBodyPoseInWorld(pc, h.base_body).translation()[2]
    heights = []
    for k in range(1, 51):
        sim.AdvanceTo(1.0 + 0.1 * k)
        heights.append(plant.EvalBodyPoseInWorld(pc, h.base_body).translation()[2])
    assert 0.2 < settled < 0.35
    assert np.max(np.abs(np.array(heights) - settled)) < 0.03
    up = plant.EvalBodyPoseInWorld(pc, h.base_body).rotation().matrix()[2, 2]
    assert up > 0.99


@pytest.mark.parametrize("dt", [0.01, 0.02])
def test_standing_feet_barely_sink(dt):
    """At Drake's default near-rigid threshold (1.0) and dt 0.02 the 2 cm foot spheres sank
    13.6 mm into the ground; ours keeps them within 2 mm."""
    sim, plant, pc, _ = _dropped_standing(dt, 0.30)
    sim.AdvanceTo(2.0)
    results = plant.get_contact_results_output_port().Eval(pc)
    depths = [results.point_pair_contact_info(k).point_pair().depth
              for k in range(results.num_point_pair_contacts())]
    assert len(depths) == 4 and max(depths) < 0.002


def test_robot_follows_new_targets():
    """Two different targets in a row: the joints follow both (catches stale input caches).

    Floating without gravity, so that only the PD acts on the joints."""
    diagram, plant, h = _flat_world(0.01, gravity=False)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(ctx)
    plant.SetPositions(pc, standing_positions(plant, h, [0, 0, 1.0]))
    port = diagram.get_input_port(0)
    fixed = port.FixValue(ctx, np.zeros(12))
    qi = h.q_indices(plant)
    for target in (0.3, -0.3):
        a = np.zeros(12)
        a[1::3] = target / 0.25  # every thigh: the robot crouches, then rises
        fixed.GetMutableData().set_value(a)
        sim.AdvanceTo(ctx.get_time() + 1.0)
        q = plant.GetPositions(pc)[qi]
        np.testing.assert_allclose(q[1::3], DEFAULT_Q[1::3] + target, atol=0.01)


def test_pd_controller_system_matches_joint_targets():
    from leeps_drake.systems.pd_controller import PdController
    cfg = PdConfig(action_scale=0.25, action_clip=4.8)
    pd = PdController(config=cfg)
    ctx = pd.CreateDefaultContext()
    a = np.linspace(-10, 10, 12)
    pd.get_input_port().FixValue(ctx, a)
    x = pd.get_output_port().Eval(ctx)
    np.testing.assert_allclose(x[:12], joint_targets(a, cfg))
    np.testing.assert_allclose(x[12:], 0.0)
