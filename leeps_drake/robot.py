"""The Unitree A1: constants in policy order and `add_a1(plant, ...)`.

Policy joint order (defined here once; every 12-vector in leeps_drake uses it):
    FL_hip, FL_thigh, FL_calf, FR_hip, FR_thigh, FR_calf,
    RL_hip, RL_thigh, RL_calf, RR_hip, RR_thigh, RR_calf
(legged_gym's order). Feet: FL, FR, RL, RR. Base frame: x forward, y left, z up, at the trunk
box centre.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, PdControllerGains

MODEL_DIR = Path(__file__).resolve().parents[1] / "models" / "a1"
A1_URL = "package://leeps_a1/a1.urdf"
LEGS = ("FL", "FR", "RL", "RR")
JOINT_NAMES = tuple(f"{leg}_{part}_joint" for leg in LEGS for part in ("hip", "thigh", "calf"))
FOOT_NAMES = tuple(f"{leg}_foot" for leg in LEGS)
CALF_NAMES = tuple(f"{leg}_calf" for leg in LEGS)
THIGH_NAMES = tuple(f"{leg}_thigh" for leg in LEGS)
BASE_BODY = "trunk"
NUM_JOINTS = 12

# legged_gym / extreme-parkour default pose [rad], policy order.
DEFAULT_Q = np.array([0.1, 0.8, -1.5, -0.1, 0.8, -1.5, 0.1, 1.0, -1.5, -0.1, 1.0, -1.5])
_HIP, _THIGH, _CALF = (-0.802851455917, 0.802851455917), (-1.0471975512, 4.18879020479), (
    -2.69653369433, -0.916297857297)
Q_LOWER = np.array([_HIP[0], _THIGH[0], _CALF[0]] * 4)  # [rad]
Q_UPPER = np.array([_HIP[1], _THIGH[1], _CALF[1]] * 4)  # [rad]
EFFORT_LIMIT = np.full(12, 33.5)  # [N*m] Unitree hardware value (a1_parameters_notes.md)
VELOCITY_LIMIT = np.full(12, 21.0)  # [rad/s]
FOOT_RADIUS = 0.02  # [m]
TRUNK_SIZE = np.array([0.267, 0.194, 0.114])  # [m] collision box
TOTAL_MASS = 12.453  # [kg] sum of the model's link masses

# RealSense D435i mount as extreme-parkour mounts it (anchor_facts.md section 4).
CAMERA_P_BC = np.array([0.27, 0.0, 0.03])  # [m] camera position in the base frame
CAMERA_PITCH = 0.0  # [rad] nominal; positive looks down, randomized +-5 deg in EP


@dataclass(frozen=True)
class A1Handles:
    """What `add_a1` added: handles into the plant, all joint-indexed arrays in policy order."""

    model: object  # ModelInstanceIndex
    base_body: object  # RigidBody "trunk"
    joints: tuple  # RevoluteJoint, policy order
    actuators: tuple  # JointActuator, policy order
    foot_bodies: tuple  # RigidBody, FL FR RL RR
    camera_frame: object  # FixedOffsetFrame C (Drake camera convention: +z forward, +y down)
    default_q: np.ndarray
    kp: float  # [N*m/rad]
    kd: float  # [N*m*s/rad]

    def q_indices(self, plant: MultibodyPlant) -> np.ndarray:
        """Indices of the joint angles in the plant's full q, policy order."""
        return np.array([j.position_start() for j in self.joints])

    def v_indices(self, plant: MultibodyPlant) -> np.ndarray:
        """Indices of the joint rates in the plant's full v, policy order."""
        return np.array([j.velocity_start() for j in self.joints])


def camera_pose_in_base(pitch: float = CAMERA_PITCH,
                        p_BC=CAMERA_P_BC) -> RigidTransform:
    """X_BC of a Drake camera frame (+x right, +y down, +z forward) pitched down by `pitch`."""
    # Base-aligned camera: Cz = Bx, Cx = -By, Cy = -Bz (a1_parameters_notes.md), then pitch.
    R_BC0 = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    from pydrake.math import RotationMatrix
    R_pitch = RotationMatrix.MakeYRotation(pitch)
    return RigidTransform(R_pitch @ RotationMatrix(R_BC0), np.asarray(p_BC, dtype=float))


def add_a1(plant: MultibodyPlant, *, kp: float = 40.0, kd: float = 1.0,
           model_name: str = "a1", camera_pitch: float = CAMERA_PITCH) -> A1Handles:
    """Adds the A1 to an unfinalized plant, with built-in (SAP implicit) PD on every actuator.

    kp, kd: PD gains [N*m/rad], [N*m*s/rad] (extreme-parkour's A1 parkour gains by default).
    The plant must be discrete with the SAP solver for the built-in PD to act; the joint targets
    then arrive on `plant.get_desired_state_input_port(handles.model)` (see PdController).
    """
    parser = Parser(plant, model_name)
    parser.package_map().Add("leeps_a1", str(MODEL_DIR))
    (model,) = parser.AddModels(url=A1_URL)
    joints = tuple(plant.GetJointByName(n, model) for n in JOINT_NAMES)
    actuators = tuple(plant.GetJointActuatorByName(f"{n}_motor", model) for n in JOINT_NAMES)
    for a in actuators:
        a.set_controller_gains(PdControllerGains(p=kp, d=kd))
    base = plant.GetBodyByName(BASE_BODY, model)
    camera = plant.AddFrame(FixedOffsetFrame("d435i", base.body_frame(),
                                             camera_pose_in_base(camera_pitch)))
    return A1Handles(model=model, base_body=base, joints=joints, actuators=actuators,
                     foot_bodies=tuple(plant.GetBodyByName(n, model) for n in FOOT_NAMES),
                     camera_frame=camera, default_q=DEFAULT_Q.copy(), kp=kp, kd=kd)


def set_motor_strength(handles: A1Handles, strength: np.ndarray) -> None:
    """Scales each actuator's PD gains by `strength` (12,), policy order.

    pydrake 1.51 binds no per-Context gains, so this changes the plant's model and acts on every
    context of that plant at once; the gains belong to this robot's actuators, so with one
    context per plant (leeps_drake's training worlds) it is a per-robot, per-episode
    randomization (drake_bench.md, addendum).
    """
    for a, s in zip(handles.actuators, np.broadcast_to(strength, (12,))):
        a.set_controller_gains(PdControllerGains(p=handles.kp * s, d=handles.kd * s))


def standing_positions(plant: MultibodyPlant, handles: A1Handles, xyz, yaw: float = 0.0,
                       q_joints=None) -> np.ndarray:
    """Full plant q (all model instances at their defaults) with the A1 at xyz, yaw, pose q."""
    q = plant.GetDefaultPositions().copy()
    X_WB = RigidTransform(RollPitchYaw(0.0, 0.0, yaw), np.asarray(xyz, dtype=float))
    quat = X_WB.rotation().ToQuaternion()
    start = handles.base_body.floating_positions_start()
    q[start:start + 4] = [quat.w(), quat.x(), quat.y(), quat.z()]
    q[start + 4:start + 7] = X_WB.translation()
    q[handles.q_indices(plant)] = DEFAULT_Q if q_joints is None else q_joints
    return q
