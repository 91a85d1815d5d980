"""The A1's left-right mirror (the x-z plane of the base) on every observation group and action.

A mirror is a signed permutation per group: ``mirrored[:, i] = sign[i] * x[:, index[i]]``
(``apply_mirror``). It is what PPO's mirror loss (``ppo.mirror_loss_coef``, rsl_rl's symmetry
loss) needs from an env: ``mirror_spec(config)`` gives it for every group the env produces, and
the key "actions" for the actions; ``LeepsEnv.mirror`` gives it (interface.BatchedEnv).

Mirrored quantities, in the base (yaw) frame with x forward, y left:
    vectors (v_x, v_y, v_z) -> (v_x, -v_y, v_z)     lin_vel_b, gravity_b, goal_dir_b
    axial vectors (w_x, w_y, w_z) -> (-w_x, w_y, -w_z)   ang_vel_b
    legs FL <-> FR, RL <-> RR (policy order), the hip (abduction) angle negated; the default pose
    and the joint limits are mirror images, so the residual action, dof_pos - default, dof_vel
    and the joint-wise factors map the same way (motor strength is a scale: not negated)
    scan and apex dots (x, y) -> (x, -y): the grids are symmetric about y = 0
    depth image columns reversed (the camera sits on the centre line)
Scalars (distance, time, heights, mass, friction, latency) stay as they are. The mirror is exact
for the task and the kinematics; the model's trunk is a hair off symmetric (its COM sits 2.2 mm
left of the centre line, a1_parameters.yaml), which the mirror ignores.
"""
from __future__ import annotations

import numpy as np

from leeps_drake.observations import (FACTOR, FACTOR_SIZE, PRIV, PRIV_SIZE, PROPRIO,
                                      PROPRIO_SIZE)
from leeps_drake.robot import CAMERA_P_BC, LEGS
from leeps_drake.systems.scan_dots import scan_points

Mirror = tuple[np.ndarray, np.ndarray]  # (index (n,) int, sign (n,) float)

MIRROR_LEG = {"FL": "FR", "FR": "FL", "RL": "RR", "RR": "RL"}
_JOINT_SIGN = (-1.0, 1.0, 1.0)  # hip, thigh, calf


def identity(n: int) -> Mirror:
    return np.arange(n), np.ones(n)


def joint_mirror(negate_hip: bool = True) -> Mirror:
    """The 12 joints in policy order: legs swapped left-right, the hip negated (if asked)."""
    leg_index = [LEGS.index(MIRROR_LEG[leg]) for leg in LEGS]
    index = np.array([3 * leg_index[i] + j for i in range(4) for j in range(3)])
    sign = np.array(_JOINT_SIGN * 4) if negate_hip else np.ones(12)
    return index, sign


def point_mirror(points: np.ndarray, tol: float = 1e-6) -> Mirror:
    """The dot i -> the dot at (x_i, -y_i); ValueError naming a dot that has no mirror image.

    A point listed k times (overlapping grids) pairs its j-th copy with the j-th copy of its
    image, so every grid maps onto itself."""
    index = np.empty(len(points), dtype=int)
    for i, (x, y) in enumerate(points):
        same = np.flatnonzero((np.abs(points[:, 0] - x) < tol) & (np.abs(points[:, 1] - y) < tol))
        hit = np.flatnonzero((np.abs(points[:, 0] - x) < tol) & (np.abs(points[:, 1] + y) < tol))
        if len(hit) != len(same):
            raise ValueError(f"scan dot ({x:g}, {y:g}) has no mirror image (x, -y) in its grid: "
                             "the mirror needs grids symmetric about y = 0")
        index[i] = hit[np.searchsorted(same, i)]
    return index, np.ones(len(points))


def _group(size: int, *parts: tuple[slice, Mirror]) -> Mirror:
    """A group's mirror from the mirrors of its slices (the rest: identity)."""
    index, sign = identity(size)
    for sl, (idx, sgn) in parts:
        index[sl] = sl.start + idx
        sign[sl] = sgn
    return index, sign


def _vector(negate: tuple) -> Mirror:
    return np.arange(len(negate)), np.where(negate, -1.0, 1.0)


def proprio_mirror() -> Mirror:
    return _group(PROPRIO_SIZE,
                  (PROPRIO["ang_vel_b"], _vector((True, False, True))),
                  (PROPRIO["gravity_b"], _vector((False, True, False))),
                  (PROPRIO["dof_pos"], joint_mirror()),
                  (PROPRIO["dof_vel"], joint_mirror()),
                  (PROPRIO["last_action"], joint_mirror()),
                  (PROPRIO["goal_dir_b"], _vector((False, True))))


def priv_mirror() -> Mirror:
    feet = np.array([LEGS.index(MIRROR_LEG[leg]) for leg in LEGS])
    return _group(PRIV_SIZE, (PRIV["lin_vel_b"], _vector((False, True, False))),
                  (PRIV["foot_contact"], (feet, np.ones(4))))


def factor_mirror() -> Mirror:
    return _group(FACTOR_SIZE, (FACTOR["motor_strength"], joint_mirror(negate_hip=False)))


def history_mirror(frames: int) -> Mirror:
    """H stacked proprio frames, each mirrored in place."""
    idx, sgn = proprio_mirror()
    return (np.concatenate([k * PROPRIO_SIZE + idx for k in range(frames)]).astype(int),
            np.tile(sgn, frames))


def image_mirror(height: int, width: int) -> Mirror:
    """A row-major image with its columns reversed."""
    rows, cols = np.divmod(np.arange(height * width), width)
    return rows * width + (width - 1 - cols), np.ones(height * width)


def mirror_spec(config) -> dict[str, Mirror]:
    """The mirror of every group LeepsEnv(config) produces, and of its actions ("actions")."""
    terrain, apex = scan_points(config.scan)
    spec = {"proprio": proprio_mirror(), "priv": priv_mirror(),
            "scan": point_mirror(terrain), "apex": point_mirror(apex),
            "factors": factor_mirror(), "history": history_mirror(config.history_length),
            "actions": joint_mirror()}
    if config.depth_enabled:
        d = config.depth
        if d.crop_left != d.crop_right or abs(CAMERA_P_BC[1]) > 1e-9:
            raise ValueError(f"the depth image has no mirror: it needs the camera on the centre "
                             f"line (y = {CAMERA_P_BC[1]:g}) and crop_left == crop_right "
                             f"({d.crop_left}, {d.crop_right})")
        spec["depth"] = image_mirror(d.out_height, d.out_width)
    return spec


def apply_mirror(x: np.ndarray, mirror: Mirror) -> np.ndarray:
    """x (..., n) mirrored: sign * x[..., index]."""
    index, sign = mirror
    return x[..., index] * sign
