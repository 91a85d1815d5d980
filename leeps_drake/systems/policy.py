"""A trained LEEPS policy as a Drake system: a teacher fed by the plant and the scan-dot sensor,
or a student (train_student.py's DAgger checkpoints) fed by the plant and the depth camera.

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
    """A teacher checkpoint, or a student one, with the env config it was trained in."""

    path: Path
    teacher: object  # training.teacher.Teacher (None for a student)
    env_config: object  # leeps_drake.env.EnvConfig
    iteration: int = -1  # PPO iterations (a student's: DAgger windows) it was trained for
    samples: int = -1  # env steps it was trained on (-1: not recorded)
    student: object = None  # leeps_drake.policies.student.StudentPolicy, for a student
    normalizer: object = None  # the student's input normalizer (its teacher's)

    @property
    def kind(self) -> str:
        return "teacher" if self.student is None else "student"


def load_policy_checkpoint(path, env_overrides: str | None = None, *,
                           students: bool = False) -> PolicyCheckpoint:
    """Loads a teacher checkpoint, or with `students` a teacher or student one (one clear
    ValueError if it is neither); env_overrides: YAML merged over its env config (a tool's
    --set), validated."""
    from leeps_drake.config import override_config
    from training.checkpoint import load_checkpoint
    from training.teacher import load_teacher
    path = Path(path)
    payload = load_checkpoint(path, ("teacher", "student") if students else "teacher")
    env_config = checkpoint_env_config(payload, path)
    if env_overrides:
        env_config = override_config(env_config, env_overrides)
        from leeps_drake.env import LeepsEnv
        sizes, trained = LeepsEnv.observation_sizes(env_config), payload["obs_sizes"]
        bad = [g for g in trained if sizes.get(g) != trained[g]]
        if bad:
            raise ValueError(f"with {env_overrides!r} the env gives {bad[0]!r} "
                             f"{sizes.get(bad[0], 'not at all')} values; {path} was trained on "
                             f"{trained[bad[0]]}")
    samples = int(payload.get("runner_state", {}).get("total_samples", -1))
    if payload["kind"] == "student":
        from training.dagger import load_student, student_normalizer
        student, payload = load_student(path)
        return PolicyCheckpoint(path=path, teacher=None, env_config=env_config,
                                iteration=int(payload["iteration"]), samples=samples,
                                student=student, normalizer=student_normalizer(payload))
    return PolicyCheckpoint(path=path, teacher=load_teacher(path), env_config=env_config,
                            iteration=int(payload["iteration"]), samples=samples)


def checkpoint_env_config(payload: dict, path):
    """The env config a train.py or train_student.py checkpoint's payload embeds (one clear
    ValueError if it holds none)."""
    from leeps_drake.config import override_config
    from leeps_drake.env import EnvConfig
    text = payload.get("extra", {}).get("env_config")
    if text is None:
        raise ValueError(f"{path} holds no env_config: it was not written by training/train.py "
                         f"or train_student.py")
    return override_config(EnvConfig(), text, where=f"{path}'s env_config")


class PolicySystem(LeafSystem):
    """Runs a teacher or student policy at the control rate; holds its action in between.

    .. pydrake_system::

        name: PolicySystem
        input_ports:
        - state
        - terrain_scan (teacher)
        - apex_scan (teacher)
        - contact_results (teacher)
        - depth_image_32f (student)
        output_ports:
        - action

    state: the plant state [q, v] (the A1 only, as MultibodyPlant.get_state_output_port()).
    terrain_scan, apex_scan: from ScanDotSensor with the policy's ScanDotConfig.
    contact_results: the plant's contact results (foot contacts of the privileged state).
    depth_image_32f: the D435i's raw depth image (RgbdSensor.depth_image_32F_output_port(),
    the policy env config's DepthCameraConfig), rendered only when a frame is due.
    action: 12 residual joint angles, policy order; connect to PdController's action input.
    Discrete state: [action (12), proprio history (H * 46), episode time (1)], and for a student
    [its env steps (1), GRU state, depth buffer (latency_frames + 1 processed frames, oldest
    first)], updated every control_dt. A student's frames fall due as the env's: at the first
    update (the buffer filled with it) and then on the states the env renders, every
    1 / update_rate s of its steps since its reset (the state this system reads is env step
    round((t + the latency-0 step) / control_dt), unclamped past the episode length).
    Environment factors are the nominal ones (no randomization in this diagram) and the latency
    this diagram has, which depends on the plant (`latency_steps`):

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
        self._student = checkpoint.student
        self._cfg = env_cfg
        self._dt = env_cfg.control_dt
        self._target = np.asarray(target, dtype=float).reshape(1, 3)
        self._qi = handles.q_indices(plant)
        self._vi = handles.v_indices(plant)
        self._nq = plant.num_positions()
        H, P = env_cfg.history_length, obs_mod.PROPRIO_SIZE
        self._H = H
        self.latency_steps = 0 if plant.has_sampled_output_ports() else 1
        # [s] how far the state this system reads is past its own clock (see the docstring)
        self._ahead = self._dt if self.latency_steps == 0 else 0.0
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        n = 12 + H * P + 1
        if self._student is None:
            self._declare_teacher_inputs(env_cfg, handles)
            sizes = checkpoint.teacher.obs_sizes
            self._normalize = checkpoint.teacher.normalize
        else:
            n += self._declare_student_inputs(env_cfg)
            sizes = {g: self._student_sizes[g] for g in self._student.input_groups}
            norm = checkpoint.normalizer
            self._normalize = (lambda obs: {g: torch_tensor(x) for g, x in (
                norm.normalize(obs) if norm is not None else obs).items()})
        self._xd = self.DeclareDiscreteState(n)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareVectorOutputPort("action", 12, self._calc_action,
                                     prerequisites_of_calc={self.xd_ticket()})
        self._bufs = {g: np.zeros((1, s), np.float32) for g, s in sizes.items()}

    def _declare_teacher_inputs(self, env_cfg, handles) -> None:
        self._foot_index = {b.index(): k for k, b in enumerate(handles.foot_bodies)}
        pts, apex = scan_points(env_cfg.scan)
        # The scan dot at the base (x = y = 0) reads base_z - ground: the privileged height.
        self._base_dot = int(np.argmin(np.linalg.norm(pts, axis=1)))
        if np.linalg.norm(pts[self._base_dot]) > 1e-6:
            raise ValueError("the policy's scan layout has no dot at the base (0, 0)")
        self._scan = self.DeclareVectorInputPort("terrain_scan", len(pts))
        self._apex = self.DeclareVectorInputPort("apex_scan", len(apex))
        self._contacts = self.DeclareAbstractInputPort("contact_results",
                                                       AbstractValue.Make(ContactResults()))

    def _declare_student_inputs(self, env_cfg) -> int:
        """The depth image port; returns the discrete state the student adds."""
        from pydrake.systems.sensors import ImageDepth32F
        d = env_cfg.depth
        self._depth_cfg = d
        self._frame = d.out_height * d.out_width
        self._slots = d.latency_frames + 1
        self._depth_every = int(round(1.0 / (d.update_rate * self._dt)))
        self._gru = self._student.initial_hidden(1).numel()
        self._student_sizes = {"proprio": obs_mod.PROPRIO_SIZE, "depth": self._frame,
                               "history": self._H * obs_mod.PROPRIO_SIZE}
        missing = [g for g in self._student.input_groups if g not in self._student_sizes]
        if missing:
            raise ValueError(f"the student reads groups {missing}, which a PolicySystem does "
                             f"not provide (it gives {sorted(self._student_sizes)})")
        self._depth = self.DeclareAbstractInputPort(
            "depth_image_32f", AbstractValue.Make(ImageDepth32F(d.width, d.height)))
        return 1 + self._gru + self._slots * self._frame

    def _update(self, context, discrete_state):
        x = discrete_state.get_mutable_vector(self._xd).get_mutable_value()
        old = context.get_discrete_state(self._xd).get_value()
        last_action = old[:12].reshape(1, 12)
        H, P = self._H, obs_mod.PROPRIO_SIZE
        history = old[12:12 + H * P].reshape(1, H, P).copy()
        t = old[12 + H * P]
        s = self._state.Eval(context)
        q, v = s[:self._nq].reshape(1, -1), s[self._nq:].reshape(1, -1)
        R = obs_mod.quat_to_matrix(q[:, 0:4])
        p, omega_w, v_w = q[:, 4:7], v[:, 0:3], v[:, 3:6]
        yaw = obs_mod.yaw_of(R)
        goal_dir, dist = obs_mod.goal_in_yaw_frame(p[:, :2], yaw, self._target[:, :2])
        proprio = np.zeros((1, obs_mod.PROPRIO_SIZE))
        time_left = max(1.0 - (t + self._ahead) / self._cfg.episode_length, 0.0)
        obs_mod.write_proprio(proprio, R, omega_w, q[:, self._qi], v[:, self._vi], last_action,
                              goal_dir, dist, np.array([time_left]))
        if t == 0.0:
            history[:] = proprio[:, None, :]
        else:
            obs_mod.push_history(history, proprio)
        raw = {"proprio": proprio, "history": history.reshape(1, -1)}
        if self._student is None:
            action = self._teacher_action(context, raw, R, p, v_w)
        else:
            action = self._student_action(context, raw, old, x, t)
        x[:12] = action
        x[12:12 + H * P] = history.ravel()
        x[12 + H * P] = min(t + self._dt, self._cfg.episode_length)

    def _teacher_action(self, context, raw, R, p, v_w) -> np.ndarray:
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
        raw.update({"priv": priv, "scan": scan.reshape(1, -1),
                    "apex": self._apex.Eval(context).reshape(1, -1), "factors": factors})
        b = self._bufs
        for g, buf in b.items():
            buf[:] = raw[g]
        import torch
        with torch.no_grad():
            return self._teacher.act(self._normalize(b), estimated_priv=False,
                                     adapted_latent=False).numpy()[0]

    def _student_action(self, context, raw, old, x, t) -> np.ndarray:
        """As the env (LeepsEnv._observe_depth): a due frame is rendered from the state this
        update reads and pushed; the student sees the oldest of the buffer."""
        from leeps_drake.systems.depth_camera import preprocess_depth
        at = 12 + self._H * obs_mod.PROPRIO_SIZE + 1  # the env steps of the state read
        # (At latency 0 the first state read is past the diagram's zero-action step: env step 1.)
        step = int(old[at]) + 1 if t > 0.0 else int(self.latency_steps == 0)
        start = at + 1
        hidden = old[start:start + self._gru]
        buf = old[start + self._gru:].reshape(self._slots, self._frame).copy()
        if t == 0.0 or step % self._depth_every == 0:
            image = self._depth.Eval(context).data[:, :, 0]
            frame = preprocess_depth(image, self._depth_cfg).ravel()
            if t == 0.0:
                buf[:] = frame
                hidden = np.zeros_like(hidden)
            else:
                buf[:-1] = buf[1:]
                buf[-1] = frame
        raw["depth"] = buf[0].reshape(1, -1)
        b = self._bufs
        for g, dst in b.items():
            dst[:] = raw[g]
        import torch
        with torch.no_grad():
            h = torch.tensor(hidden, dtype=torch.float32).reshape(1, 1, -1)
            action, h = self._student(self._normalize(b), h)
        x[at] = step
        x[start:start + self._gru] = h.numpy().ravel()
        x[start + self._gru:] = buf.ravel()
        return action.numpy()[0]

    def _calc_action(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._xd).get_value()[:12])


def torch_tensor(x):
    import torch
    return torch.as_tensor(x, dtype=torch.float32)


def add_policy(builder, plant, scan_sensor, pd, handles, checkpoint: PolicyCheckpoint,
               target, depth_sensor=None) -> PolicySystem:
    """Adds a PolicySystem between the plant and the PdController, fed by the scan sensor (a
    teacher) or the depth camera's RgbdSensor `depth_sensor` (a student)."""
    policy = builder.AddNamedSystem("policy", PolicySystem(checkpoint=checkpoint, plant=plant,
                                                           handles=handles, target=target))
    builder.Connect(plant.get_state_output_port(handles.model), policy.GetInputPort("state"))
    builder.Connect(policy.GetOutputPort("action"), pd.get_input_port())
    if checkpoint.kind == "student":
        builder.Connect(depth_sensor.depth_image_32F_output_port(),
                        policy.GetInputPort("depth_image_32f"))
        return policy
    builder.Connect(scan_sensor.GetOutputPort("terrain_scan"), policy.GetInputPort("terrain_scan"))
    builder.Connect(scan_sensor.GetOutputPort("apex_scan"), policy.GetInputPort("apex_scan"))
    builder.Connect(plant.get_contact_results_output_port(),
                    policy.GetInputPort("contact_results"))
    return policy
