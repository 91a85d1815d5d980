"""PD joint control through the plant's built-in (SAP implicit) PD controllers.

The policy's 12 residual actions become joint targets q* = q_default + action_scale * a; the
plant's actuators track them with the gains set by `add_a1` at every physics step, implicitly in
SAP, clamped to each actuator's effort limit. drake_bench.md measured this as the only setup
stable at dt = 0.02 and the fastest: an explicit PD torque loop chatters there.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from leeps_drake.robot import DEFAULT_Q, Q_LOWER, Q_UPPER


@dataclass
class PdConfig:
    """Joint-level control settings (defaults: extreme-parkour's A1 parkour config)."""

    kp: float = 40.0  # [N*m/rad] built-in PD stiffness
    kd: float = 1.0  # [N*m*s/rad] built-in PD damping
    action_scale: float = 0.25  # [rad per action unit]
    action_clip: float = 4.8  # [action units] |a| limit (EP: 1.2 rad / 0.25)


def joint_targets(actions: np.ndarray, config: PdConfig, default_q: np.ndarray = DEFAULT_Q,
                  out=None) -> np.ndarray:
    """q* = clip(q_default + scale * clip(a), joint limits); (..., 12) policy order -> same."""
    a = np.clip(actions, -config.action_clip, config.action_clip)
    q = np.multiply(a, config.action_scale, out=out)
    q += default_q
    return np.clip(q, Q_LOWER, Q_UPPER, out=q)


class PdController(LeafSystem):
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
    The output depends only on the action, so it is computed once per new action, not per
    physics step.
    """

    def __init__(self, *, config: PdConfig, default_q: np.ndarray = DEFAULT_Q):
        super().__init__()
        self._config = config
        self._default_q = np.asarray(default_q, dtype=float)
        self._action = self.DeclareVectorInputPort("action", 12)
        self.DeclareVectorOutputPort(
            "desired_state", 24, self._calc_desired_state,
            prerequisites_of_calc={self.input_port_ticket(self._action.get_index())})

    def _calc_desired_state(self, context, output: BasicVector):
        x = output.get_mutable_value()
        x[12:] = 0.0
        x[:12] = joint_targets(self._action.Eval(context), self._config, self._default_q)


def add_pd_controller(builder, plant, handles, config: PdConfig) -> PdController:
    """Adds a PdController wired to the A1's desired-state port; exports nothing."""
    pd = builder.AddNamedSystem("pd_controller", PdController(config=config,
                                                              default_q=handles.default_q))
    builder.Connect(pd.get_output_port(), plant.get_desired_state_input_port(handles.model))
    return pd
