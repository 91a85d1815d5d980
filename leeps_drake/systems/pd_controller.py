"""PD joint control through the plant's built-in (SAP implicit) PD controllers.

The policy's 12 residual actions become joint targets q* = q_default + action_scale * a; the
plant's actuators track them with the gains set by `add_a1` at every physics step, implicitly in
SAP, clamped to each actuator's effort limit. drake_bench.md measured this as the only setup
stable at dt = 0.02 and the fastest: an explicit PD torque loop chatters there.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import AffineSystem, Saturation

from leeps_drake.checks import check_number
from leeps_drake.robot import DEFAULT_Q, Q_LOWER, Q_UPPER


@dataclass
class PdConfig:
    """Joint-level control settings (defaults: extreme-parkour's A1 parkour config)."""

    kp: float = 40.0  # [N*m/rad] built-in PD stiffness
    kd: float = 1.0  # [N*m*s/rad] built-in PD damping
    action_scale: float = 0.25  # [rad per action unit]
    action_clip: float = 4.8  # [action units] |a| limit (EP: 1.2 rad / 0.25)

    def validate(self):
        for name in ("kp", "kd", "action_scale", "action_clip"):
            check_number(f"scene.pd.{name}", getattr(self, name), low=0.0, low_open=True)


def joint_targets(actions: np.ndarray, config: PdConfig, default_q: np.ndarray = DEFAULT_Q,
                  out=None) -> np.ndarray:
    """q* = clip(q_default + scale * clip(a), joint limits); (..., 12) policy order -> same."""
    a = np.clip(actions, -config.action_clip, config.action_clip)
    q = np.multiply(a, config.action_scale, out=out)
    q += default_q
    return np.clip(q, Q_LOWER, Q_UPPER, out=q)


def effective_action_range(config: PdConfig, default_q: np.ndarray = DEFAULT_Q) -> np.ndarray:
    """(2, 12) [lower; upper] actions [action units] outside which `joint_targets` saturates
    (the action clip or a joint limit): an action beyond them moves no target."""
    lo = np.maximum(-config.action_clip, (Q_LOWER - default_q) / config.action_scale)
    hi = np.minimum(config.action_clip, (Q_UPPER - default_q) / config.action_scale)
    return np.stack([lo, hi])


class PdController(Diagram):
    """Maps policy actions to the plant's desired-state input (built-in PD tracks it).

    .. pydrake_system::

        name: PdController
        input_ports:
        - action
        output_ports:
        - desired_state

    action: 12 residual joint angles in action units, policy order (robot.JOINT_NAMES).
    desired_state: [q*(12), v*=0 (12)] in the model instance's actuator order, which add_a1 makes
    equal to the policy order; connect it to plant.get_desired_state_input_port(model).
    q* = clip(q_default + action_scale * clip(action, +-action_clip), joint limits), the same map
    as `joint_targets`. It is a Diagram of C++ primitives (Saturation -> AffineSystem ->
    Saturation), not a Python LeafSystem: a Python system in the physics loop costs a trampoline
    dispatch per physics step (measured 13-30% slower; benchmarks/sim_speed.py).
    """

    def __init__(self, *, config: PdConfig, default_q: np.ndarray = DEFAULT_Q):
        super().__init__()
        builder = DiagramBuilder()
        c = config.action_clip
        clip = builder.AddNamedSystem("action_clip", Saturation(np.full(12, -c), np.full(12, c)))
        D = np.vstack([config.action_scale * np.eye(12), np.zeros((12, 12))])
        y0 = np.concatenate([np.asarray(default_q, dtype=float), np.zeros(12)])
        affine = builder.AddNamedSystem("targets", AffineSystem(
            A=np.zeros((0, 0)), B=np.zeros((0, 12)), f0=np.zeros(0), C=np.zeros((24, 0)), D=D,
            y0=y0))
        big = np.full(12, np.inf)
        limits = builder.AddNamedSystem("joint_limits", Saturation(
            np.concatenate([Q_LOWER, -big]), np.concatenate([Q_UPPER, big])))
        builder.Connect(clip.get_output_port(), affine.get_input_port())
        builder.Connect(affine.get_output_port(), limits.get_input_port())
        builder.ExportInput(clip.get_input_port(), "action")
        builder.ExportOutput(limits.get_output_port(), "desired_state")
        builder.BuildInto(self)


def add_pd_controller(builder, plant, handles, config: PdConfig) -> PdController:
    """Adds a PdController wired to the A1's desired-state port; exports nothing."""
    pd = builder.AddNamedSystem("pd_controller", PdController(config=config,
                                                              default_q=handles.default_q))
    builder.Connect(pd.get_output_port(), plant.get_desired_state_input_port(handles.model))
    return pd
