"""A trained LEEPS policy as a Drake system, fed by the plant and the scan-dot sensor.

The observation math is the training env's (observations.py), on a batch of one, so a policy
sees in any Drake diagram what it saw in training.
"""
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, LeafSystem

from leeps_drake import observations as obs_mod
from leeps_drake.systems.scan_dots import scan_points


@dataclass
class PolicyCheckpoint:
    """A teacher checkpoint with the env config it was trained in."""

    path: Path
    teacher: object  # training.teacher.Teacher
    env_config: object  # leeps_drake.env.EnvConfig
    iteration: int = -1  # PPO iterations it was trained for
    samples: int = -1  # env steps it was trained on (-1: not recorded)


def load_policy_checkpoint(path, env_overrides: str | None = None) -> PolicyCheckpoint:
    """Loads a teacher checkpoint (one clear ValueError if it is not one); env_overrides: YAML
    merged over its env config (a tool's --set), validated."""
    from leeps_drake.config import override_config
    from leeps_drake.env import EnvConfig
    from training.checkpoint import load_checkpoint
    from training.teacher import load_teacher
    path = Path(path)
    payload = load_checkpoint(path, "teacher")
    env_text = payload.get("extra", {}).get("env_config")
    if env_text is None:
        raise ValueError(f"{path} holds no env_config: it was not written by training/train.py")
    env_config = override_config(EnvConfig(), env_text, where=f"{path}'s env_config")
    if env_overrides:
        env_config = override_config(env_config, env_overrides)
    return PolicyCheckpoint(path=path, teacher=load_teacher(path), env_config=env_config,
                            iteration=int(payload["iteration"]), samples=int(
                                payload.get("runner_state", {}).get("total_samples", -1)))


class PolicySystem(LeafSystem):
    """Runs a teacher policy at the control rate; holds its action in between.

    .. pydrake_system::

        name: PolicySystem
        input_ports:
        - state
        - terrain_scan
        - apex_scan
        - contact_results
        output_ports:
        - action

    state: the plant state [q, v] (the A1 only, as MultibodyPlant.get_state_output_port()).
    terrain_scan, apex_scan: from ScanDotSensor with the policy's ScanDotConfig.
    contact_results: the plant's contact results (foot contacts of the privileged state).
    action: 12 residual joint angles, policy order; connect to PdController's action input.
    Discrete state: [action (12), proprio history (H * 46), episode time (1)], updated every
    control_dt. Environment factors are the nominal ones (no randomization in this diagram)
    and the latency this diagram has, which depends on the plant (`latency_steps`):

    * a plant with sampled output ports (Drake's default; scene.build_scene) takes its step
      at t in an unrestricted update, which Drake runs before the discrete updates at t: this
      system then reads the state after that step, and its action drives the next step from
      that state, the env's latency 0. The first step (t = 0) holds the zero action, so the
      diagram is the env at latency 0 after one zero-action step (this system's clock counts
      that step; the history starts with the state after it);
    * a plant without (`use_sampled_output_ports=False`, as the env's own worlds) steps in a
      discrete update beside this one, from the same state: the action computed at t drives the
      step at t + control_dt, the env's latency 1 from its reset on. Its contact results are
      then those of the step about to be taken (the env's priv foot contacts are of the step
      just taken): a policy that reads them drifts more from the env (tests/
      test_training_smoke.py).
    """

    def __init__(self, *, checkpoint: PolicyCheckpoint, plant, handles, target):
        super().__init__()
        env_cfg = checkpoint.env_config
        self._teacher = checkpoint.teacher
        self._cfg = env_cfg
        self._dt = env_cfg.control_dt
        self._target = np.asarray(target, dtype=float).reshape(1, 3)
        self._qi = handles.q_indices(plant)
        self._vi = handles.v_indices(plant)
        self._nq = plant.num_positions()
        self._foot_index = {b.index(): k for k, b in enumerate(handles.foot_bodies)}
        pts, apex = scan_points(env_cfg.scan)
        # The scan dot at the base (x = y = 0) reads base_z - ground: the privileged height.
        self._base_dot = int(np.argmin(np.linalg.norm(pts, axis=1)))
        if np.linalg.norm(pts[self._base_dot]) > 1e-6:
            raise ValueError("the policy's scan layout has no dot at the base (0, 0)")
        H, P = env_cfg.history_length, obs_mod.PROPRIO_SIZE
        self._H = H
        self.latency_steps = 0 if plant.has_sampled_output_ports() else 1
        # [s] how far the state this system reads is past its own clock (see the docstring)
        self._ahead = self._dt if self.latency_steps == 0 else 0.0
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self._scan = self.DeclareVectorInputPort("terrain_scan", len(pts))
        self._apex = self.DeclareVectorInputPort("apex_scan", len(apex))
        self._contacts = self.DeclareAbstractInputPort("contact_results",
                                                       AbstractValue.Make(ContactResults()))
        n = 12 + H * P + 1
        self._xd = self.DeclareDiscreteState(n)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareVectorOutputPort("action", 12, self._calc_action,
                                     prerequisites_of_calc={self.xd_ticket()})
        self._bufs = {g: np.zeros((1, s), np.float32)
                      for g, s in checkpoint.teacher.obs_sizes.items()}

    def _update(self, context, discrete_state):
        x = discrete_state.get_mutable_vector(self._xd).get_mutable_value()
        old = context.get_discrete_state(self._xd).get_value()
        last_action = old[:12].reshape(1, 12)
        H, P = self._H, obs_mod.PROPRIO_SIZE
        history = old[12:12 + H * P].reshape(1, H, P).copy()
        t = old[-1]
        s = self._state.Eval(context)
        q, v = s[:self._nq].reshape(1, -1), s[self._nq:].reshape(1, -1)
        R = obs_mod.quat_to_matrix(q[:, 0:4])
        p, omega_w, v_w = q[:, 4:7], v[:, 0:3], v[:, 3:6]
        yaw = obs_mod.yaw_of(R)
        goal_dir, dist = obs_mod.goal_in_yaw_frame(p[:, :2], yaw, self._target[:, :2])
        b = self._bufs
        proprio = np.zeros((1, obs_mod.PROPRIO_SIZE))
        time_left = max(1.0 - (t + self._ahead) / self._cfg.episode_length, 0.0)
        obs_mod.write_proprio(proprio, R, omega_w, q[:, self._qi], v[:, self._vi], last_action,
                              goal_dir, dist, np.array([time_left]))
        scan = self._scan.Eval(context)
        contact = np.zeros((1, 4))
        forces = np.zeros((4, 3))
        results = self._contacts.Eval(context)
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            ia, ib = self._foot_index.get(info.bodyA_index()), self._foot_index.get(
                info.bodyB_index())
            if ib is not None:  # as EnvWorld.read_contacts_of: +f on body B, -f on A
                forces[ib] += info.contact_force()
            if ia is not None:
                forces[ia] -= info.contact_force()
        contact[0] = np.linalg.norm(forces, axis=1) > 1.0
        priv = np.zeros((1, obs_mod.PRIV_SIZE))
        height = scan[self._base_dot] + self._cfg.scan.terrain_offset
        obs_mod.write_priv(priv, R, v_w, contact, np.array([height]),
                           self._target[:, 2] - p[:, 2])
        factors = np.zeros((1, obs_mod.FACTOR_SIZE))
        obs_mod.write_factors(factors, np.zeros(1), np.ones((1, 12)), np.ones(1),
                              np.array([self.latency_steps]))
        if t == 0.0:
            history[:] = proprio[:, None, :]
        else:
            obs_mod.push_history(history, proprio)
        raw = {"proprio": proprio, "priv": priv, "scan": scan.reshape(1, -1),
               "apex": self._apex.Eval(context).reshape(1, -1), "factors": factors,
               "history": history.reshape(1, -1)}
        for g, buf in b.items():
            buf[:] = raw[g]
        import torch
        with torch.no_grad():
            action = self._teacher.act(self._teacher.normalize(b), estimated_priv=False,
                                       adapted_latent=False).numpy()[0]
        x[:12] = action
        x[12:12 + H * P] = history.ravel()
        x[-1] = min(t + self._dt, self._cfg.episode_length)

    def _calc_action(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._xd).get_value()[:12])


def add_policy(builder, plant, scan_sensor, pd, handles, checkpoint: PolicyCheckpoint,
               target) -> PolicySystem:
    """Adds a PolicySystem between the plant/scan sensor and the PdController."""
    policy = builder.AddNamedSystem("policy", PolicySystem(checkpoint=checkpoint, plant=plant,
                                                           handles=handles, target=target))
    builder.Connect(plant.get_state_output_port(handles.model), policy.GetInputPort("state"))
    builder.Connect(scan_sensor.GetOutputPort("terrain_scan"), policy.GetInputPort("terrain_scan"))
    builder.Connect(scan_sensor.GetOutputPort("apex_scan"), policy.GetInputPort("apex_scan"))
    builder.Connect(plant.get_contact_results_output_port(),
                    policy.GetInputPort("contact_results"))
    builder.Connect(policy.GetOutputPort("action"), pd.get_input_port())
    return policy
