"""Reward terms: small registered functions, batched over envs on axis 0.

Each term returns a per-env rate (per second) that is multiplied by its YAML weight and by the
control period, as legged_gym does; terms registered with `per_step=True` (termination) are
weighted but not multiplied by the period. A weight of 0 turns a term off; an unknown name is an
error that lists the known ones. Groups follow the paper (Sec. II-B): task, exploration, gait
shaping, parkour, normalization.
"""

from dataclasses import dataclass
from typing import Callable

import numpy as np

from leeps_drake.checks import check_number
from leeps_drake.observations import clip, norm

REWARDS: dict[str, Callable] = {}
HIPS = [0, 3, 6, 9]  # the hip (abduction) joints in policy order (robot.JOINT_NAMES)
PER_STEP: set[str] = set()


def reward(name: str, per_step: bool = False):
    def register(fn):
        REWARDS[name] = fn
        if per_step:
            PER_STEP.add(name)
        return fn
    return register


@dataclass
class StepData:
    """What the reward terms read; the env updates these arrays in place every step."""

    t: np.ndarray  # (N,) time since the episode started [s]
    episode_length: float  # [s] T_episode
    task_start: float  # [s] T_task
    base_pos: np.ndarray  # (N, 3) [m] world
    base_vel: np.ndarray  # (N, 3) [m/s] world
    base_vel_b: np.ndarray  # (N, 3) [m/s] the same in the base frame
    base_omega_b: np.ndarray  # (N, 3) [rad/s] base frame
    gravity_b: np.ndarray  # (N, 3) gravity direction in the base frame
    goal: np.ndarray  # (N, 3) [m] world target point
    goal_dist: np.ndarray  # (N,) horizontal distance to the goal [m]
    q: np.ndarray  # (N, 12) joint angles, policy order
    qd: np.ndarray  # (N, 12) joint rates, policy order
    q_default: np.ndarray  # (12,)
    q_soft_limits: np.ndarray  # (2, 12) [rad] soft lower and upper joint limits
    # (2, 12) [action units] the actions that move a joint target (pd_controller.
    # effective_action_range): beyond them the action clip or a joint limit saturates
    action_range: np.ndarray
    action: np.ndarray  # (N, 12) this step's action
    last_action: np.ndarray  # (N, 12) previous step's action
    torque: np.ndarray  # (N, 12) [N*m] PD torque estimate at the end of the step
    foot_force: np.ndarray  # (N, 4, 3) [N] world
    foot_contact: np.ndarray  # (N, 4) bool
    foot_vel: np.ndarray  # (N, 4, 3) [m/s] world (finite difference over the step)
    foot_on_edge: np.ndarray  # (N, 4) bool: foot over an edge cell of the height map
    contact_time: np.ndarray  # (N, 4) [s] time in the current stance
    air_time_at_touchdown: np.ndarray  # (N, 4) [s] swing duration if touching down now, else 0
    touchdown: np.ndarray  # (N, 4) bool: first contact this step
    body_contact: np.ndarray  # (N,) bool: thigh or calf touches the terrain
    trunk_contact: np.ndarray  # (N,) bool: the trunk touches the terrain
    terminated: np.ndarray  # (N,) bool: ended by failure (not by time-out)
    params: "RewardParams"


@dataclass
class RewardParams:
    """Thresholds of the reward terms."""

    stall_speed: float = 0.1  # [m/s] slower than this while far from the goal is a stall
    exploration_speed_cap: float = 1.0  # [m/s] speed toward the goal that earns the full term
    near_goal: float = 0.5  # [m] exploration and stall terms stop inside this radius
    # [-] the exploration term's value inside near_goal. At 1 a robot at the goal earns as much
    # as one walking to it at the speed cap, without the walking's penalties: arriving sooner
    # pays, so speed beyond the cap pays too. Below 1 - (walking penalties per second) /
    # (exploration weight) every second saved above the cap loses reward.
    near_goal_exploration: float = 1.0
    max_contact_force: float = 100.0  # [N] per foot before the contact-force penalty
    max_stance: float = 0.5  # [s] longer stance (far from the goal) is penalized
    min_swing: float = 0.15  # [s] shorter swing at touchdown is penalized
    # [-] dof_pos_limits starts this fraction of each joint's range around its middle (LG 0.9)
    soft_dof_pos_limit: float = 0.9
    # [m] feet_edge: a cell next to a height step above this (along x or y) is an edge. 0.1
    # sits on the lowest obstacles' own heights (a barrier or a gap's slot step at d = 0: float
    # rounding decides), and stair risers below it (d < 1/3) are never edges; EP's threshold
    # comes to 0.075 m. Kept at 0.1 for runs/teacher2, which trained with it.
    edge_threshold: float = 0.1

    def validate(self):
        for name in ("stall_speed", "near_goal", "near_goal_exploration", "max_contact_force",
                     "max_stance", "min_swing", "edge_threshold"):
            check_number(f"reward_params.{name}", getattr(self, name), low=0.0)
        check_number("reward_params.exploration_speed_cap", self.exploration_speed_cap,
                     low=0.0, low_open=True)
        check_number("reward_params.soft_dof_pos_limit", self.soft_dof_pos_limit, low=0.0,
                     high=1.0, low_open=True)


def soft_joint_limits(lower: np.ndarray, upper: np.ndarray, fraction: float) -> np.ndarray:
    """(2, 12) [lower; upper] limits shrunk to `fraction` of the range about its middle."""
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"reward_params.soft_dof_pos_limit must be in (0, 1], got {fraction}")
    mid, half = (lower + upper) / 2.0, (upper - lower) / 2.0 * fraction
    return np.stack([mid - half, mid + half])


def _far(s: StepData) -> np.ndarray:
    return s.goal_dist > s.params.near_goal


# --- task and exploration ---------------------------------------------------------------
@reward("task")
def task(s: StepData):
    """Eq. 3: 1/(T - T_task) * 1/(1 + ||x_b - x_b*||) for t > T_task, else 0."""
    # t accumulates control_dt; the margin keeps a step that lands on T_task (up to rounding)
    # out of the window at any dt, so that the window holds (T - T_task) / dt steps.
    return (s.t > s.task_start + 1e-6) / (s.episode_length - s.task_start) / (1.0 + s.goal_dist)


@reward("exploration")
def exploration(s: StepData):
    """clip(v_xy . unit(goal - x), +-v_cap) / v_cap: speed toward the goal; near_goal_exploration
    (default 1) once near it.

    No commanded velocity: any direction and speed, but faster toward the goal pays more up to
    v_cap. (A pure cosine, Rudin et al.'s bias reward, paid a 5 mm/s creep as much as walking;
    after 690k samples our teacher crept at ~0.2 m/s and reached no target.)
    """
    d = s.goal[:, :2] - s.base_pos[:, :2]
    toward = np.add.reduce(s.base_vel[:, :2] * d, axis=1) / (s.goal_dist + 1e-6)
    cap = s.params.exploration_speed_cap
    return np.where(_far(s), clip(toward, -cap, cap) / cap, s.params.near_goal_exploration)


@reward("stall")
def stall(s: StepData):
    """1 while slower than stall_speed and farther than near_goal from the goal."""
    return (norm(s.base_vel[:, :2], axis=1) < s.params.stall_speed) & _far(s)


@reward("termination", per_step=True)
def termination(s: StepData):
    """1 on a failure termination (not a time-out)."""
    return s.terminated.astype(float)


# --- gait shaping -------------------------------------------------------------------------
@reward("feet_contact_forces")
def feet_contact_forces(s: StepData):
    """sum_feet max(||F|| - F_max, 0) [N]."""
    f = norm(s.foot_force, axis=2)
    return np.add.reduce(np.maximum(f - s.params.max_contact_force, 0.0), axis=1)


@reward("slip")
def slip(s: StepData):
    """sum_feet contact * ||v_foot,xy||^2: stance feet should not slide."""
    return np.add.reduce(s.foot_contact * np.add.reduce(s.foot_vel[..., :2] ** 2, axis=2), axis=1)


@reward("swing")
def swing(s: StepData):
    """sum_feet at touchdown max(min_swing - t_air, 0): too-short swings."""
    short = np.maximum(s.params.min_swing - s.air_time_at_touchdown, 0.0)
    return np.add.reduce(s.touchdown * short, axis=1)


@reward("check_contact")
def check_contact(s: StepData):
    """sum_feet max(t_stance - max_stance, 0) while far from the goal: too-long stances."""
    return np.add.reduce(np.maximum(s.contact_time - s.params.max_stance, 0.0), axis=1) * _far(s)


@reward("stumble")
def stumble(s: StepData):
    """1 if any foot has a horizontal force > 4x its vertical force (hits a vertical face)."""
    fxy = norm(s.foot_force[..., :2], axis=2)
    return np.logical_or.reduce(fxy > 4.0 * np.abs(s.foot_force[..., 2]), axis=1).astype(float)


@reward("collision")
def collision(s: StepData):
    """1 while a thigh or calf touches the terrain."""
    return s.body_contact.astype(float)


@reward("trunk_collision")
def trunk_collision(s: StepData):
    """1 while the trunk touches the terrain (for termination.trunk_contact: false)."""
    return s.trunk_contact.astype(float)


# --- parkour ---------------------------------------------------------------------------
@reward("feet_edge")
def feet_edge(s: StepData):
    """Number of feet in contact on an edge cell (height step > threshold along x or y)."""
    return np.add.reduce(s.foot_contact & s.foot_on_edge, axis=1).astype(float)


# --- normalization -------------------------------------------------------------------------
@reward("action_rate")
def action_rate(s: StepData):
    """||a_t - a_{t-1}||^2."""
    return np.add.reduce((s.action - s.last_action) ** 2, axis=1)


@reward("dof_error")
def dof_error(s: StepData):
    """||q - q_default||^2: stay near the default configuration."""
    return np.add.reduce((s.q - s.q_default) ** 2, axis=1)


def _excess_outside(x: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(N,) sum over columns of how far x (N, J) lies outside [bounds[0], bounds[1]] (2, J)."""
    return np.add.reduce(np.maximum(x - bounds[1], 0.0) + np.maximum(bounds[0] - x, 0.0), axis=1)


@reward("hip_pos")
def hip_pos(s: StepData):
    """sum over the 4 hips of (q_hip - q_hip_default)^2 (EP hip_pos): no splayed legs."""
    return np.add.reduce((s.q[:, HIPS] - s.q_default[HIPS]) ** 2, axis=1)


@reward("dof_pos_limits")
def dof_pos_limits(s: StepData):
    """sum over joints of [rad] beyond the soft limits (LG dof_pos_limits): no gait that leans
    a leg on its joint stop."""
    return _excess_outside(s.q, s.q_soft_limits)


@reward("action_saturation")
def action_saturation(s: StepData):
    """sum over joints of how far [action units] the action lies beyond the range that moves
    its target (the action clip, a joint limit). A mean action beyond it has no effect, so
    its Gaussian noise has none either and PPO gets no gradient to bring it back; this term
    gives one. (teacher.pt: rear-left hip +7.9, calf +10.4 against 2.8 and 2.3.)"""
    return _excess_outside(s.action, s.action_range)


@reward("torques")
def torques(s: StepData):
    """||tau||^2 [N^2 m^2]: energy use."""
    return np.add.reduce(s.torque ** 2, axis=1)


@reward("lin_vel_z")
def lin_vel_z(s: StepData):
    """v_z^2 along the base's z axis (legged_gym's base_lin_vel): bouncing, not climbing (a
    base walking up a slope or stairs along its own x axis pays nothing)."""
    return s.base_vel_b[:, 2] ** 2


@reward("ang_vel_xy")
def ang_vel_xy(s: StepData):
    """||omega_xy||^2 in the base frame: roll and pitch rates."""
    return np.add.reduce(s.base_omega_b[:, :2] ** 2, axis=1)


@reward("orientation")
def orientation(s: StepData):
    """||g_xy||^2: base tilt."""
    return np.add.reduce(s.gravity_b[:, :2] ** 2, axis=1)


def check_weights(weights: dict[str, float]) -> None:
    unknown = sorted(set(weights) - set(REWARDS))
    if unknown:
        raise ValueError(f"unknown reward term(s) {', '.join(unknown)}; known: "
                         f"{', '.join(sorted(REWARDS))}")
    for k, w in weights.items():
        check_number(f"rewards.{k} (a weight; 0 = off)", w)


def compute_rewards(weights: dict[str, float], s: StepData, dt: float,
                    per_term: dict[str, np.ndarray]) -> np.ndarray:
    """Total reward (N,); per_term[name] (N,) receives each weighted term (non-zero weights)."""
    total = np.zeros(len(s.t))
    for name, w in weights.items():
        if w == 0.0:
            continue
        r = np.asarray(REWARDS[name](s), dtype=float) * (w if name in PER_STEP else w * dt)
        per_term[name] = r
        total += r
    return total
