"""Foot contact forces of a batch of A1s from the plant's generalized contact forces.

Reading `ContactResults` costs a Python loop over every contact pair (~25 µs per env-step in
`EnvWorld.read_contacts`). The plant's generalized contact forces port (18 numbers per robot, of
the same physics step as the contact results) carries the same information whenever only the
feet touch: each leg's three joint torques are J_c^T f for the foot force f at the contact point
c, so f = J_c^-T tau_leg, one 3x3 solve per leg, batched over envs in numpy.

The floating base's six entries then check the answer: their linear part is the sum of every
contact force on the robot and their angular part the sum of moments about the base origin. A
residual above the env's `contact_tolerance` means something other than a foot carries load
(trunk, thigh, calf, a foot on a face whose normal is not up), and the env falls back to the
exact loop for that env only. The kinematics are those of the state at the *start* of the step
(SAP's contact Jacobian is evaluated there; the env reads both just before the step,
env_instance.EnvWorld): the estimate matched ContactResults to within 0.15 N at dt 0.02 and
0.17 N at 0.01 on rough and stairs terrain, random actions (tests/test_contacts.py; 0.17 N at
0.005 in a one-off run of the same; the contact point here is the sphere's bottom, Drake's lies
mid-penetration).

Conventions: generalized velocities [w_WB (3), v_WB (3), joint rates] in the world frame for the
base; foot forces are the forces on the feet, world frame, legs FL FR RL RR; the contact point is
the bottom of the foot sphere (centre - FOOT_RADIUS * world z), where a foot standing on ground
touches it.
"""
from __future__ import annotations

import numpy as np

from leeps_drake.observations import LINK_LENGTH, THIGH_OFFSET_Y, foot_positions_base, norm
from leeps_drake.robot import FOOT_RADIUS

MOMENT_ARM = 0.1  # [m] the angular residual [N*m] counts as residual / MOMENT_ARM [N]


def leg_jacobians(q_joints: np.ndarray, offset_b: np.ndarray) -> np.ndarray:
    """(N, 4, 3, 3) d p / d (hip, thigh, calf) in the base frame of the point foot centre +
    offset_b (N, 4, 3) (or (N, 1, 3), the same for every leg), rigidly attached to the calf;
    q_joints (N, 12) policy order."""
    q = q_joints.reshape(-1, 4, 3)
    h, t, c = q[..., 0], q[..., 1], q[..., 2]
    L = LINK_LENGTH
    st, stc, ct, ctc = np.sin(t), np.sin(t + c), np.cos(t), np.cos(t + c)
    sh, ch = np.sin(h), np.cos(h)
    xl, zl = -L * (st + stc), -L * (ct + ctc)  # foot in the leg plane (see foot_positions_base)
    dx, dy, dz = offset_b[..., 0], offset_b[..., 1], offset_b[..., 2]
    J = np.empty(q.shape[:2] + (3, 3))
    # Hip axis x_B: d/dh of the foot, plus x_B x offset = (0, -dz, dy).
    J[..., 0, 0] = 0.0
    J[..., 1, 0] = -(THIGH_OFFSET_Y * sh + zl * ch) - dz
    J[..., 2, 0] = THIGH_OFFSET_Y * ch - zl * sh + dy
    # Thigh and calf axes (0, ch, sh); axis x offset = (ch dz - sh dy, sh dx, -ch dx).
    ax, ay, az = ch * dz - sh * dy, sh * dx, -ch * dx
    J[..., 0, 1] = zl + ax
    J[..., 1, 1] = sh * xl + ay
    J[..., 2, 1] = -ch * xl + az
    J[..., 0, 2] = -L * ctc + ax
    J[..., 1, 2] = -sh * L * stc + ay
    J[..., 2, 2] = ch * L * stc + az
    return J


def foot_forces_from_generalized(tau: np.ndarray, R: np.ndarray, q_joints: np.ndarray,
                                 v_index: np.ndarray, out: np.ndarray | None = None,
                                 foot_b: np.ndarray | None = None):
    """Foot forces (N, 4, 3) [N] (world) and a residual (N,) [N] from generalized contact forces.

    tau: (N, 18) the robot's generalized contact forces of a physics step; R (N, 3, 3) R_WB and
    q_joints (N, 12) (policy order) at the start of that step; v_index: the joints' indices in
    v, policy order; foot_b: foot_positions_base(q_joints) if the caller has it. residual:
    max(|linear residual| [N], |angular residual| [N*m] / MOMENT_ARM); small only if the feet
    alone explain tau (NaN if the input is not finite).
    """
    n = len(tau)
    finite = np.isfinite(tau.sum() + R.sum() + q_joints.sum())  # one check in the common case
    if not finite:  # a broken state: solve a harmless stand-in, report a NaN residual
        bad = ~(np.isfinite(tau).all(axis=1) & np.isfinite(R).all(axis=(1, 2))
                & np.isfinite(q_joints).all(axis=1))
        tau, R, q_joints = tau.copy(), R.copy(), q_joints.copy()
        tau[bad], R[bad], q_joints[bad] = 0.0, np.eye(3), -1.5
        foot_b = None
    offset_b = (-FOOT_RADIUS * R[:, 2, :])[:, None, :]  # (N, 1, 3): world -z in the base frame
    J = leg_jacobians(q_joints, offset_b)
    tau_leg = tau[:, v_index].reshape(n, 4, 3, 1)
    f_b = np.linalg.solve(np.swapaxes(J, -1, -2), tau_leg)[..., 0]
    if out is None:
        out = np.empty((n, 4, 3))
    np.einsum("nij,nkj->nki", R, f_b, out=out)
    lin = tau[:, 3:6] - np.add.reduce(out, axis=1)
    # Moments about the base origin in the base frame (sum r_b x f_b), then to the world.
    r_b = (foot_positions_base(q_joints) if foot_b is None else foot_b) + offset_b
    rx, ry, rz = r_b[..., 0], r_b[..., 1], r_b[..., 2]  # np.cross is slow
    fx, fy, fz = f_b[..., 0], f_b[..., 1], f_b[..., 2]
    m_b = np.empty((n, 3))
    np.add.reduce(ry * fz - rz * fy, axis=1, out=m_b[:, 0])
    np.add.reduce(rz * fx - rx * fz, axis=1, out=m_b[:, 1])
    np.add.reduce(rx * fy - ry * fx, axis=1, out=m_b[:, 2])
    ang = tau[:, 0:3] - np.einsum("nij,nj->ni", R, m_b)
    residual = np.maximum(norm(lin, axis=1), norm(ang, axis=1) / MOMENT_ARM)
    if not finite:
        residual[bad] = np.nan
    return out, residual
