"""Pure observation functions, batched over envs on axis 0 (numpy in, numpy out).

Proprioception x_t (PROPRIO_LAYOUT, 46 values): what the real A1 measures, plus the task.
    ang_vel_b      3   base angular velocity in the base frame [rad/s] * 0.25
    gravity_b      3   gravity direction in the base frame (IMU roll/pitch) [-]
    dof_pos       12   joint angle - default [rad], policy order
    dof_vel       12   joint rate [rad/s] * 0.05, policy order
    last_action   12   previous policy action [action units]
    goal_dir_b     2   unit vector to the target in the base yaw frame [-]
    goal_dist      1   distance to the target [m] / 5, clipped to [0, 2]
    time_left      1   remaining episode time / episode length [-]
Privileged state x^p_t (PRIV_LAYOUT, 9 values):
    lin_vel_b      3   base linear velocity in the base frame [m/s] * 2
    foot_contact   4   1 if the foot carries > 1 N, else 0 (FL FR RL RR)
    base_height    1   base z - ground under the base [m], clipped to the terrain scan's range
                       (scan.terrain_min/max about scan.terrain_offset: as a scan dot there)
    goal_dz        1   target z - base z [m]
Environment factors e_t (FACTOR_LAYOUT, 15 values):
    added_mass     1   trunk mass offset [kg] / 3
    motor_strength 12  PD gain scale - 1, policy order
    friction       1   combined Coulomb friction - 1
    latency        1   action delay [control steps]
Proprioception and privileged state are clipped to +-OBS_CLIP; the factors are bounded by
their randomization ranges; the scan groups by their ScanDotConfig clips (systems/scan_dots.py).
"""
from __future__ import annotations

import numpy as np

from leeps_drake.robot import DEFAULT_Q

OBS_CLIP = 100.0
PROPRIO_LAYOUT = (("ang_vel_b", 3), ("gravity_b", 3), ("dof_pos", 12), ("dof_vel", 12),
                  ("last_action", 12), ("goal_dir_b", 2), ("goal_dist", 1), ("time_left", 1))
PRIV_LAYOUT = (("lin_vel_b", 3), ("foot_contact", 4), ("base_height", 1), ("goal_dz", 1))
FACTOR_LAYOUT = (("added_mass", 1), ("motor_strength", 12), ("friction", 1), ("latency", 1))
ANG_VEL_SCALE, DOF_VEL_SCALE, LIN_VEL_SCALE, GOAL_DIST_SCALE = 0.25, 0.05, 2.0, 0.2


# Per-step helpers: np.clip, np.linalg.norm and np.sum(axis=) pass through Python wrappers that
# cost ~1 µs a call over the ufuncs they end in; the env calls them ~40 times a step. Same values.
def clip(x, lo, hi, out=None) -> np.ndarray:
    """np.clip(x, lo, hi, out=out) (NaN stays NaN)."""
    return np.minimum(np.maximum(x, lo, out=out), hi, out=out)


def norm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """np.linalg.norm(x, axis=axis) of a real array: sqrt(sum x^2) along axis."""
    return np.sqrt(np.add.reduce(x * x, axis=axis))


def layout_size(layout) -> int:
    return sum(n for _, n in layout)


def layout_slices(layout) -> dict[str, slice]:
    out, k = {}, 0
    for name, n in layout:
        out[name] = slice(k, k + n)
        k += n
    return out


PROPRIO_SIZE = layout_size(PROPRIO_LAYOUT)
PRIV_SIZE = layout_size(PRIV_LAYOUT)
FACTOR_SIZE = layout_size(FACTOR_LAYOUT)
PROPRIO = layout_slices(PROPRIO_LAYOUT)
PRIV = layout_slices(PRIV_LAYOUT)
FACTOR = layout_slices(FACTOR_LAYOUT)

# The A1 leg geometry for closed-form foot kinematics (models/a1, policy leg order).
HIP_OFFSETS = np.array([[0.183, 0.047, 0.0], [0.183, -0.047, 0.0], [-0.183, 0.047, 0.0],
                        [-0.183, -0.047, 0.0]])
THIGH_OFFSET_Y = np.array([0.08505, -0.08505, 0.08505, -0.08505])
LINK_LENGTH = 0.2  # [m] thigh and calf


def quat_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions [w, x, y, z] -> (N, 3, 3) rotation matrices R_WB."""
    w, x, y, z = quat_wxyz.T
    n = w * w + x * x + y * y + z * z
    s = 2.0 / n
    R = np.empty((len(w), 3, 3))
    R[:, 0, 0] = 1 - s * (y * y + z * z)
    R[:, 0, 1] = s * (x * y - w * z)
    R[:, 0, 2] = s * (x * z + w * y)
    R[:, 1, 0] = s * (x * y + w * z)
    R[:, 1, 1] = 1 - s * (x * x + z * z)
    R[:, 1, 2] = s * (y * z - w * x)
    R[:, 2, 0] = s * (x * z - w * y)
    R[:, 2, 1] = s * (y * z + w * x)
    R[:, 2, 2] = 1 - s * (x * x + y * y)
    return R


def yaw_of(R: np.ndarray) -> np.ndarray:
    return np.arctan2(R[:, 1, 0], R[:, 0, 0])


def roll_pitch_of(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    pitch = np.arcsin(clip(-R[:, 2, 0], -1.0, 1.0))
    return roll, pitch


def foot_positions_base(q_joints: np.ndarray) -> np.ndarray:
    """(N, 12) joint angles, policy order -> (N, 4, 3) foot centres in the base frame."""
    q = q_joints.reshape(-1, 4, 3)
    hip, thigh, calf = q[..., 0], q[..., 1], q[..., 2]
    x = -LINK_LENGTH * (np.sin(thigh) + np.sin(thigh + calf))
    z_leg = -LINK_LENGTH * (np.cos(thigh) + np.cos(thigh + calf))
    y_leg = THIGH_OFFSET_Y
    out = np.empty(q.shape[:2] + (3,))
    out[..., 0] = HIP_OFFSETS[:, 0] + x
    out[..., 1] = HIP_OFFSETS[:, 1] + y_leg * np.cos(hip) - z_leg * np.sin(hip)
    out[..., 2] = y_leg * np.sin(hip) + z_leg * np.cos(hip)
    return out


def goal_in_yaw_frame(base_xy: np.ndarray, yaw: np.ndarray, goal_xy: np.ndarray):
    """Unit direction (N, 2) and distance (N,) to the goal, in the base's yaw-aligned frame."""
    d = goal_xy - base_xy
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
    dist = norm(local, axis=1)
    return local / np.maximum(dist, 1e-6)[:, None], dist


def write_proprio(out: np.ndarray, R: np.ndarray, omega_w: np.ndarray, q_joints: np.ndarray,
                  v_joints: np.ndarray, last_action: np.ndarray, goal_dir_b: np.ndarray,
                  goal_dist: np.ndarray, time_left: np.ndarray) -> np.ndarray:
    """Fills out (N, PROPRIO_SIZE) in PROPRIO_LAYOUT order."""
    Rt = np.transpose(R, (0, 2, 1))
    out[:, PROPRIO["ang_vel_b"]] = np.einsum("nij,nj->ni", Rt, omega_w) * ANG_VEL_SCALE
    out[:, PROPRIO["gravity_b"]] = -R[:, 2, :]  # R^T (0, 0, -1)
    out[:, PROPRIO["dof_pos"]] = q_joints - DEFAULT_Q
    out[:, PROPRIO["dof_vel"]] = v_joints * DOF_VEL_SCALE
    out[:, PROPRIO["last_action"]] = last_action
    out[:, PROPRIO["goal_dir_b"]] = goal_dir_b
    out[:, PROPRIO["goal_dist"]] = clip(goal_dist * GOAL_DIST_SCALE, 0.0, 2.0)[:, None]
    out[:, PROPRIO["time_left"]] = time_left[:, None]
    return clip(out, -OBS_CLIP, OBS_CLIP, out=out)


def write_priv(out: np.ndarray, R: np.ndarray, v_w: np.ndarray, foot_contact: np.ndarray,
               base_height: np.ndarray, goal_dz: np.ndarray) -> np.ndarray:
    out[:, PRIV["lin_vel_b"]] = np.einsum("nji,nj->ni", R, v_w) * LIN_VEL_SCALE
    out[:, PRIV["foot_contact"]] = foot_contact
    out[:, PRIV["base_height"]] = base_height[:, None]
    out[:, PRIV["goal_dz"]] = goal_dz[:, None]
    return clip(out, -OBS_CLIP, OBS_CLIP, out=out)


def write_factors(out: np.ndarray, added_mass, motor_strength, friction, latency) -> np.ndarray:
    out[:, FACTOR["added_mass"]] = (np.asarray(added_mass) / 3.0)[:, None]
    out[:, FACTOR["motor_strength"]] = motor_strength - 1.0
    out[:, FACTOR["friction"]] = (np.asarray(friction) - 1.0)[:, None]
    out[:, FACTOR["latency"]] = np.asarray(latency, dtype=float)[:, None]
    return out


def push_history(history: np.ndarray, frame: np.ndarray) -> None:
    """history (N, H, P), oldest first: drop the oldest, append frame (N, P)."""
    history[:, :-1] = history[:, 1:]
    history[:, -1] = frame


def edge_mask(height: np.ndarray, threshold: float = 0.1, dilate: int = 1) -> np.ndarray:
    """Cells next to a height step > threshold along x or y, dilated by `dilate` cells."""
    e = np.zeros(height.shape, dtype=bool)
    dx = np.abs(np.diff(height, axis=0)) > threshold
    dy = np.abs(np.diff(height, axis=1)) > threshold
    e[:-1] |= dx
    e[1:] |= dx
    e[:, :-1] |= dy
    e[:, 1:] |= dy
    for _ in range(dilate):
        d = e.copy()
        d[1:] |= e[:-1]
        d[:-1] |= e[1:]
        d[:, 1:] |= e[:, :-1]
        d[:, :-1] |= e[:, 1:]
        e = d
    return e
