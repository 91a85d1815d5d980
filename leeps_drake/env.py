"""The batched LEEPS training environment: N A1s in reused Drake worlds of up to
`robots_per_world` robots each (env_instance.EnvWorld: one plant and one Context per world).

`LeepsEnv(config).reset()` -> obs dict; `.step(actions (N, 12))` -> (obs, rewards, dones,
infos), auto-resetting finished envs (training/interface.py's BatchedEnv). Observation groups
(layouts in observations.py): proprio, priv, scan, apex, factors, history, and depth when
config.depth_enabled (systems/depth_camera.py). The returned arrays
are reused every step: copy what you keep.

Each step's infos["episode"] summarizes the episodes that ended: per reward term (rew_*),
success, traversed, length_s, success/<kind> (with n/success/<kind>, the number of episodes of
that kind), and end/<reason>, the share that ended each way (END_REASONS).

Task (paper Sec. II-B): reach the tile's target point (or the point `target_distance` along the
course); 8 s episodes; the task reward (eq. 3) acts after 6 s. A curriculum over (terrain type,
level) promotes an env whose episode traversed > 60% of the course and demotes one that failed.
"""

import functools
import hashlib
import time

import numpy as np

from leeps_drake import observations as obs_mod
from leeps_drake import rewards as rew
from leeps_drake.config import validate as validate_config
from leeps_drake.env_config import (COURSE_LENGTH, CurriculumConfig, EnvConfig,  # noqa: F401
                                    RandomizationConfig, TerminationConfig,
                                    default_reward_weights, env_grid)
from leeps_drake.contacts import foot_forces_from_generalized
from leeps_drake.env_instance import NQ, NV, EnvRobot, EnvWorld, box_keys, standing_q
from leeps_drake.observations import FACTOR_SIZE, PRIV_SIZE, PROPRIO_SIZE
from leeps_drake.robot import CAMERA_PITCH, DEFAULT_Q, EFFORT_LIMIT, Q_LOWER, Q_UPPER
from leeps_drake.symmetry import mirror_spec
from leeps_drake.systems.depth_camera import preprocess_depth
from leeps_drake.systems.pd_controller import effective_action_range, joint_targets
from leeps_drake.systems.scan_dots import (apex_scan, sample_maps, scan_index, scan_points,
                                           terrain_scan)
from leeps_drake.terrain.curriculum import (CurriculumThresholds, TerrainCurriculum,
                                           course_target, traversed_fraction)
from leeps_drake.terrain.generators import make_tile
from leeps_drake.terrain.heightmap import FLOOR_Z


POOL_GROWTH = 16  # terrain pools grow in steps of this many boxes
# Why an episode ended (LeepsEnv.last_end_reason indexes this): the time limit, a solver failure
# or non-finite state ("broken": cut, no penalty, bootstrapped), or the first true termination
# cause in this order.
END_REASONS = ("time_out", "broken", "body_contact", "tilt", "low_base", "off_course")


def tile_digest(tile) -> str:
    """A short hash of a tile's boxes (centres, sizes, rotations): whether a remade tile is the
    one saved."""
    return hashlib.sha1(b"".join(box_keys(tile))).hexdigest()[:16]


def pool_room(num_boxes: int) -> int:
    """num_boxes rounded up to a multiple of POOL_GROWTH."""
    return -(-num_boxes // POOL_GROWTH) * POOL_GROWTH


@functools.lru_cache(maxsize=None)
def pool_size_for(kind: str) -> int:
    """Terrain boxes to pool for an env of this kind: pool_room of the most of six tiles (d = 0,
    0.5, 1, two seeds each). A tile that needs more grows its pool (_grow_pool)."""
    return pool_room(max(make_tile(kind, d, np.random.default_rng(seed)).num_boxes
                         for d in (0.0, 0.5, 1.0) for seed in (0, 1)))


class LeepsEnv:
    """N envs in this process. Implements training/interface.py's BatchedEnv."""

    num_actions = 12

    def __init__(self, config: EnvConfig, env_ids=None):
        validate_config(config)  # every nested part (reward params, PD, physics, ...)
        self.cfg = config
        self.num_envs = n = config.num_envs
        # Global env ids keep seeds distinct across worker processes.
        self.env_ids = np.arange(n) if env_ids is None else np.asarray(env_ids)
        self.rng = np.random.default_rng([config.seed, int(self.env_ids[0])])
        depth = config.depth if config.depth_enabled else None
        # Worlds of at most robots_per_world robots, as even as possible; env i is robot
        # self._robot[i] of world self._world[i]; world w holds envs self._spans[w].
        parts = np.array_split(np.arange(n), -(-n // config.robots_per_world))
        self._spans = [slice(int(p[0]), int(p[-1]) + 1) for p in parts]
        self._world = np.concatenate([np.full(len(p), w) for w, p in enumerate(parts)])
        self._robot = np.concatenate([np.arange(len(p)) for p in parts])
        self.curriculum = TerrainCurriculum(
            config.curriculum.kinds, config.curriculum.num_levels,
            config.curriculum.max_init_level,
            np.random.default_rng([config.seed, int(self.env_ids[0]), 1]), num_envs=n,
            thresholds=CurriculumThresholds(promote_failed=config.curriculum.promote_failed),
            weights=config.curriculum.weights(), level_jitter=config.curriculum.level_jitter)
        # Each pool sized up front for its env's kind: a pool that grows rebuilds the world, and
        # the rebuilt worlds' memory stayed with the process (2026-12-17, 16 flat envs: +26.5 MB
        # per env grown from 16 boxes to 32, +7.9 MB built with 32).
        pools = [max(config.terrain_pool_size, pool_size_for(self.curriculum.kind_of(i)))
                 for i in range(n)]
        self.worlds = [EnvWorld(config.scene, [pools[i] for i in p], depth,
                                config.randomization.added_mass_inertia) for p in parts]
        self.instances: list[EnvRobot] = [self.worlds[w].robot(k)
                                          for w, k in zip(self._world, self._robot)]
        self._scan_pts, self._apex_pts = scan_points(config.scan)
        self._scan_apex_pts = np.concatenate([self._scan_pts, self._apex_pts])
        H = config.history_length
        self.obs_sizes = self.observation_sizes(config)
        f32 = np.float32
        self.obs = {k: np.zeros((n, s), f32) for k, s in self.obs_sizes.items()}
        self._history = self.obs["history"].reshape(n, H, PROPRIO_SIZE)
        self.grid = g = env_grid(config.curriculum.kinds)
        self.height_maps = np.zeros((n, g.nx, g.ny), f32)
        self.ceiling_maps = np.zeros((n, g.nx, g.ny), f32)
        self.edge_maps = np.zeros((n, g.nx, g.ny), bool)
        self.tiles = [None] * n
        # How each env's tile was made, (kind, difficulty, the RNG state make_tile started
        # from), so that state_dict can hold tiles as a few numbers and load_state_dict remake them.
        self._tile_source: list[tuple | None] = [None] * n
        self._episodes_on_tile = np.zeros(n, int)
        self._tile_level = np.full(n, -1)
        # Outcome of each env's last finished episode (evaluation reads these).
        self.last_success = np.zeros(n, bool)
        self.last_traversed = np.zeros(n)
        self.last_distance = np.zeros(n)  # [m] base to target at the end (NaN: non-finite)
        self.last_end_reason = np.zeros(n, int)  # index into END_REASONS
        self.last_end_state = np.zeros((n, NQ + NV))  # [q; v] when the episode ended
        self._causes: list[np.ndarray] = []  # this step's END_REASONS[1:] masks (N,) each
        # Per-episode randomization.
        self.added_mass = np.zeros(n)
        self.motor_strength = np.ones((n, 12))
        self.friction = np.ones(n)
        self.latency = np.zeros(n, int)
        L = max(config.randomization.latency_steps) + 1
        self._action_buf = np.zeros((n, L, 12))
        # Per-step state.
        self.t = np.zeros(n)
        self._qv = np.zeros((n, NQ + NV))  # one row copy per env-step; q_full, v_full are views
        self.q_full, self.v_full = self._qv[:, :NQ], self._qv[:, NQ:]
        self._q_start = np.zeros((n, NQ))  # q at the last physics step's start (contacts)
        self._qv_start = np.zeros((n, NQ + NV))  # [q; v] there, read when it is not q_full
        self._kin_q = np.full((n, NQ), np.nan)  # the q that _base's cached kinematics are of
        self._tau_contact = np.zeros((n, NV))
        self.exact_contact_reads = 0  # env-steps whose contacts came from ContactResults
        self.goal = np.zeros((n, 3))
        self.start_xy = np.zeros((n, 2))
        self.last_action = np.zeros((n, 12))
        self.foot_force = np.zeros((n, 4, 3))
        self.body_contact = np.zeros((n, 2), bool)
        # The trunk-contact termination mask: a view of body_contact[:, 0], or all False when
        # trunk contact does not end episodes (no per-step array either way).
        self._trunk_ends = (self.body_contact[:, 0] if config.termination.trunk_contact
                            else np.zeros(n, bool))
        self.foot_pos = np.zeros((n, 4, 3))
        self.contact_time = np.zeros((n, 4))
        self.air_time = np.zeros((n, 4))
        self.episode_sums: dict[str, np.ndarray] = {k: np.zeros(n) for k in config.rewards}
        self._per_term: dict[str, np.ndarray] = {}
        self.solver_failures = 0  # env-steps cut by a solver failure (every env of its world)
        self.world_failures = 0  # solver failures (one per failed world step)
        self.broken_episodes = 0  # cut by a solver failure or a non-finite state
        # Wall seconds spent: physics (the worlds' steps, their contact solves read through the
        # generalized contact forces, and the state reads), contacts (foot forces from them,
        # ContactResults reads), obs_rew (rewards, terminations, observations), reset (finished
        # episodes).
        self.timing = {"physics": 0.0, "contacts": 0.0, "obs_rew": 0.0, "reset": 0.0}
        self._qi = np.arange(7, NQ)  # joints in the robot layout (env_instance.EnvWorld)
        self._vi = np.arange(6, NV)
        self._pd = config.scene.pd
        self._q_soft_limits = rew.soft_joint_limits(Q_LOWER, Q_UPPER,
                                                    config.reward_params.soft_dof_pos_limit)
        # (2, 12) the actions that move a joint target (interface.BatchedEnv.action_bounds)
        self.action_bounds = effective_action_range(self._pd)
        self._substeps = int(round(config.control_dt / config.scene.physics.time_step))
        self._steps = np.zeros(n, int)  # policy steps since each env's reset
        if config.depth_enabled:
            d = config.depth
            self._depth_every = int(round(1.0 / (d.update_rate * config.control_dt)))
            self._depth_buf = np.zeros((n, d.latency_frames + 1, d.out_height * d.out_width),
                                       np.float32)
            self.camera_pitch = np.full(n, CAMERA_PITCH)  # [rad] each env's, this episode
            # A stream of its own, so that the env draws the same tiles, dynamics and starts
            # with depth frames as without (a student's episodes pair with its teacher's).
            self.camera_rng = np.random.default_rng([config.seed, int(self.env_ids[0]), 2])

    @property
    def mirror(self) -> dict:
        """The left-right mirror of every group and the actions (interface.BatchedEnv.mirror);
        ValueError for a config without one (asymmetric scan grids)."""
        return mirror_spec(self.cfg)

    @staticmethod
    def observation_sizes(config: EnvConfig) -> dict[str, int]:
        P, Q = (len(p) for p in scan_points(config.scan))
        sizes = {"proprio": PROPRIO_SIZE, "priv": PRIV_SIZE, "scan": P, "apex": Q,
                 "factors": FACTOR_SIZE, "history": config.history_length * PROPRIO_SIZE}
        if config.depth_enabled:
            sizes["depth"] = config.depth.out_height * config.depth.out_width
        return sizes

    # --- BatchedEnv API ----------------------------------------------------------------------
    def reset(self) -> dict[str, np.ndarray]:
        self._reset_envs(np.arange(self.num_envs))
        self._observe(np.ones(self.num_envs, bool))
        return self.obs

    def step(self, actions: np.ndarray):
        cfg = self.cfg
        n = self.num_envs
        actions = np.asarray(actions, dtype=float).reshape(n, 12)
        self._action_buf[:, 1:] = self._action_buf[:, :-1]
        self._action_buf[:, 0] = actions
        applied = self._action_buf[np.arange(n), self.latency]
        failed = np.zeros(n, bool)
        t0 = time.perf_counter()
        # Each world: the actions, all but the period's last physics step, and that step's
        # contact forces (solved now, reused by finish_step: env_instance.EnvWorld).
        qv, tau, q_start = self._qv, self._tau_contact, self._q_start
        if self._substeps == 1:
            q_start[:] = self.q_full
        ok = [True] * len(self.worlds)
        for w, (world, span) in enumerate(zip(self.worlds, self._spans)):
            ok[w] = world.begin_step(applied[span], cfg.control_dt)
            if self._substeps > 1:
                world.read_state(self._qv_start[span])
                q_start[span] = self._qv_start[span, :NQ]
            if not (ok[w] and world.generalized_contact_forces(tau[span])):
                ok[w] = False
                tau[span] = np.nan
                failed[span] = True
        t1 = time.perf_counter()
        self._read_contacts(failed)
        t2 = time.perf_counter()
        for w, (world, span) in enumerate(zip(self.worlds, self._spans)):
            if ok[w] and not world.finish_step():  # (its contact solve succeeded above)
                ok[w] = False
                failed[span] = True
                self.foot_force[span] = 0.0
                self.body_contact[span] = False
            world.read_state(qv[span])
        self.world_failures += ok.count(False)
        t3 = time.perf_counter()
        self.t += cfg.control_dt
        self._steps += 1
        self.solver_failures += int(failed.sum())
        done, time_out, rewards = self._evaluate(actions, applied, failed)
        self.last_action[:] = actions
        # What the learner bootstraps: time-outs if the config says so, broken episodes always.
        cut = time_out if cfg.termination.bootstrap_time_outs else self._causes[0]
        infos = {"time_outs": cut, "episode": {}, "log": {}}
        ended = np.flatnonzero(done)
        t4 = time.perf_counter()
        if len(ended):
            infos["episode"] = self._finish_episodes(ended, time_out)
            infos["log"] = self.curriculum_log()
            self._reset_envs(ended)
        t5 = time.perf_counter()
        self._observe(done)
        t6 = time.perf_counter()
        tm = self.timing
        tm["physics"] += (t1 - t0) + (t3 - t2)
        tm["contacts"] += t2 - t1
        tm["obs_rew"] += (t4 - t3) + (t6 - t5)
        tm["reset"] += t5 - t4
        return self.obs, rewards.astype(np.float32), done, infos

    # --- exact resume ------------------------------------------------------------------------
    # What a step reads and no reset rewrites in full, besides the worlds, the tiles and the RNGs.
    _STATE_ARRAYS = ("_episodes_on_tile", "_tile_level", "last_success", "last_traversed",
                     "last_distance", "last_end_reason", "last_end_state", "added_mass",
                     "motor_strength", "friction", "latency", "_action_buf", "t", "_qv",
                     "_q_start", "_qv_start", "_tau_contact", "goal", "start_xy", "last_action",
                     "foot_force", "body_contact", "foot_pos", "contact_time", "air_time",
                     "_steps")
    _STATE_COUNTERS = ("exact_contact_reads", "solver_failures", "world_failures",
                       "broken_episodes")

    def state_dict(self) -> dict:
        """Everything the envs step on from (interface.BatchedEnv's optional exact resume): an
        env built from the same config and env ids that loads it steps bitwise as this one
        would. Tiles are kept as how they were made, not as boxes; every array is a copy."""
        if any(src is None for src in self._tile_source):
            raise RuntimeError("LeepsEnv.state_dict before the first reset")
        return {
            "env_ids": self.env_ids.copy(), "rng": self.rng.bit_generator.state,
            "curriculum": self.curriculum.state_dict(),
            "arrays": {k: getattr(self, k).copy() for k in self._STATE_ARRAYS},
            "counters": {k: int(getattr(self, k)) for k in self._STATE_COUNTERS},
            "episode_sums": {k: v.copy() for k, v in self.episode_sums.items()},
            "obs": {k: v.copy() for k, v in self.obs.items()},
            "depth_buf": self._depth_buf.copy() if self.cfg.depth_enabled else None,
            **({"camera_pitch": self.camera_pitch.copy(),
                "camera_rng": self.camera_rng.bit_generator.state}
               if self.cfg.depth_enabled else {}),
            "tiles": [{"kind": kind, "difficulty": d, "rng": rng_state,
                       "boxes": tile_digest(tile)}
                      for (kind, d, rng_state), tile in zip(self._tile_source, self.tiles)],
            "pools": [[w.pool_size(k) for k in range(w.num_robots)] for w in self.worlds],
            "layouts": [self.worlds[w].pool_layout(k, self.tiles[i])
                        for i, (w, k) in enumerate(zip(self._world, self._robot))],
            "worlds": [w.physics_state() for w in self.worlds]}

    def load_state_dict(self, state: dict) -> None:
        """Takes a state_dict of envs built alike (same env ids, layouts, sizes, kinds and
        terrain generators); a ValueError names what does not fit, before anything is changed."""
        self._check_state(state)
        tiles = []
        for i, src in enumerate(state["tiles"]):  # remade as saved, or the generators changed
            rng = np.random.default_rng()
            rng.bit_generator.state = src["rng"]
            tiles.append(make_tile(src["kind"], src["difficulty"], rng))
            layout = np.asarray(state["layouts"][i])
            # (states of 61df2a1 carry no digest; the generators have not changed since)
            if ("boxes" in src and tile_digest(tiles[-1]) != src["boxes"]) or \
                    layout.max(initial=-1) >= tiles[-1].num_boxes:
                raise ValueError(f"env {self.env_ids[i]}'s '{src['kind']}' tile comes out "
                                 f"otherwise than saved: the terrain generators changed")
        self.rng.bit_generator.state = state["rng"]
        self.curriculum.load_state_dict(state["curriculum"])
        for k, v in state["arrays"].items():
            np.copyto(getattr(self, k), v)  # in place: views (q_full, v_full) stay valid
        for k, v in state["counters"].items():
            setattr(self, k, int(v))
        for k, v in state["episode_sums"].items():
            np.copyto(self.episode_sums[k], v)
        depth = self.cfg.depth if self.cfg.depth_enabled else None
        for w, sizes in enumerate(state["pools"]):  # a world whose pools grew is built so again
            if [self.worlds[w].pool_size(k) for k in range(self.worlds[w].num_robots)] != sizes:
                self.worlds[w] = EnvWorld(self.cfg.scene, list(sizes), depth,
                                          self.cfg.randomization.added_mass_inertia)
                for i in range(self._spans[w].start, self._spans[w].stop):
                    self.instances[i] = self.worlds[w].robot(self._robot[i])
        for i, (src, layout, tile) in enumerate(zip(state["tiles"], state["layouts"], tiles)):
            world, k = self.worlds[self._world[i]], self._robot[i]
            world.restore_pool(k, tile, layout)
            world.set_dynamics(k, added_mass=self.added_mass[i],
                               motor_strength=self.motor_strength[i], friction=self.friction[i])
            self.tiles[i] = tile
            self._tile_source[i] = (src["kind"], float(src["difficulty"]), src["rng"])
            self._place_maps(i, tile)
        for world, ws in zip(self.worlds, state["worlds"]):
            world.load_physics_state(ws)
        for k, v in state["obs"].items():
            np.copyto(self.obs[k], v)
        if self.cfg.depth_enabled:
            np.copyto(self._depth_buf, state["depth_buf"])
            np.copyto(self.camera_pitch, state["camera_pitch"])
            self.camera_rng.bit_generator.state = state["camera_rng"]
            for i, (w, k) in enumerate(zip(self._world, self._robot)):
                self.worlds[w].set_camera_pitch(k, self.camera_pitch[i])
        self._base()  # the kinematics the next step's contacts and observations reuse

    def _check_state(self, state: dict) -> None:
        ids = np.asarray(state.get("env_ids", []))
        if not np.array_equal(ids, self.env_ids):
            raise ValueError(f"the saved env state is of env ids {ids.tolist()}; these envs are "
                             f"{self.env_ids.tolist()}")
        mine = {f"arrays/{k}": getattr(self, k) for k in self._STATE_ARRAYS}
        mine.update({f"obs/{k}": v for k, v in self.obs.items()})
        mine.update({f"episode_sums/{k}": v for k, v in self.episode_sums.items()})
        saved = {f"arrays/{k}": v for k, v in state["arrays"].items()}
        saved.update({f"obs/{k}": v for k, v in state["obs"].items()})
        saved.update({f"episode_sums/{k}": v for k, v in state["episode_sums"].items()})
        if set(mine) != set(saved):
            raise ValueError(f"the saved env state holds {sorted(set(saved) ^ set(mine))} that "
                             f"these envs do not (or the reverse): another config")
        bad = [k for k, v in saved.items() if np.shape(v) != mine[k].shape]
        if bad:
            raise ValueError(f"the saved env state's {', '.join(bad)} have other shapes than "
                             f"these envs': another config")
        if self.cfg.depth_enabled and state.get("camera_rng") is None:
            raise ValueError("the saved env state holds no depth camera pitches (written "
                             "before they were randomized, or without depth frames)")
        if len(state["pools"]) != len(self.worlds) or any(
                len(p) != w.num_robots for p, w in zip(state["pools"], self.worlds)):
            raise ValueError("the saved env state has another split into Drake worlds "
                             "(robots_per_world)")
        c, saved_c = self.curriculum, state["curriculum"]
        if (list(saved_c["kinds"]) != list(c.kinds) or saved_c["num_levels"] != c.num_levels
                or not np.array_equal(saved_c["kind_index"], c.kind_index)):
            raise ValueError("the saved env state has other curriculum kinds, levels or kinds "
                             "per env (curriculum.kinds, num_levels, kind_weights)")

    # --- internals ---------------------------------------------------------------------------
    def _read_contacts(self, failed: np.ndarray) -> None:
        """foot_force and body_contact of the physics step about to finish the control period,
        from its generalized contact forces (contacts.py) with the kinematics of its start
        (self._q_start), or from ContactResults for the envs whose feet alone do not explain
        them (a trunk, thigh or calf touching) or when cfg.exact_contacts is set. Nothing
        touches in a failed world (failed (N,): its envs)."""
        if self.cfg.exact_contacts:
            exact = np.flatnonzero(~failed)
        else:
            q_start = self._q_start
            if np.array_equal(self._kin_q, q_start):  # computed for this state
                R, foot_b = self._R, self._foot_b
            else:
                R, foot_b = obs_mod.quat_to_matrix(q_start[:, 0:4]), None
            try:
                _, residual = foot_forces_from_generalized(self._tau_contact, R,
                                                           q_start[:, self._qi], self._vi,
                                                           out=self.foot_force, foot_b=foot_b)
            except np.linalg.LinAlgError:  # a singular leg Jacobian (a straight knee)
                residual = np.full(self.num_envs, np.nan)
            self.body_contact[:] = False
            exact = np.flatnonzero(~(residual <= self.cfg.contact_tolerance) & ~failed)
        if failed.any():
            self.foot_force[failed] = 0.0
            self.body_contact[failed] = False
        for w in np.unique(self._world[exact]):  # one pass over each world's contacts
            ids = exact[self._world[exact] == w]
            ff, bc = self.foot_force[ids], self.body_contact[ids]
            self.worlds[w].read_contacts_of(self._robot[ids], ff, bc)
            self.foot_force[ids], self.body_contact[ids] = ff, bc
        self.exact_contact_reads += len(exact)

    def _base(self, reuse: bool = False):
        """(R_WB, p, w_W, v_W) of the current state. Unless reuse=True (the state has not
        changed since the last call), first computes what depends on q: self._R (R_WB),
        self._foot_b (foot centres in the base frame), self._ground_now (the height-map cell
        under the base: valid until the maps change, which happens only in _reset_envs before
        it calls this), and keeps the q they belong to in self._kin_q (the next step's contact
        solve reuses them for its start state)."""
        q, v = self.q_full, self.v_full
        if not reuse:
            self._R = obs_mod.quat_to_matrix(q[:, 0:4])
            self._foot_b = obs_mod.foot_positions_base(q[:, self._qi])
            self._ground_now = self._ground(q[:, 4:7])
            self._kin_q[:] = q
        return self._R, q[:, 4:7], v[:, 0:3], v[:, 3:6]

    def _ground(self, p: np.ndarray) -> np.ndarray:
        """(N,) terrain height of each env's height-map cell under base position p (N, 3)."""
        return sample_maps(self.height_maps, self.grid, p[:, 0:1], p[:, 1:2])[:, 0]

    def _evaluate(self, actions, applied, failed):
        cfg = self.cfg
        R, p, omega_w, v_w = self._base()
        q_j, qd_j = self.q_full[:, self._qi], self.v_full[:, self._vi]
        foot_w = np.einsum("nij,nkj->nki", R, self._foot_b) + p[:, None, :]
        foot_vel = (foot_w - self.foot_pos) / cfg.control_dt
        self.foot_pos[:] = foot_w
        contact = obs_mod.norm(self.foot_force, axis=2) > 1.0
        touchdown = contact & (self.contact_time == 0.0)
        air_at_td = np.where(touchdown, self.air_time, 0.0)
        self.contact_time = np.where(contact, self.contact_time + cfg.control_dt, 0.0)
        self.air_time = np.where(contact, 0.0, self.air_time + cfg.control_dt)
        on_edge = sample_maps(self.edge_maps, self.grid, foot_w[..., 0], foot_w[..., 1])
        ground = self._ground_now
        roll, pitch = obs_mod.roll_pitch_of(R)
        tc = cfg.termination
        line = self.goal[:, :2] - self.start_xy
        rel = p[:, :2] - self.start_xy
        lateral = np.abs(line[:, 0] * rel[:, 1] - line[:, 1] * rel[:, 0]) / np.maximum(
            obs_mod.norm(line, axis=1), 1e-6)
        # A solver failure or a non-finite state is the simulator's fault, not the policy's: the
        # episode is cut (no penalty, no demotion, its value bootstrapped) and counted.
        broken = failed | ~np.logical_and.reduce(np.isfinite(self._qv), axis=1)
        # In END_REASONS[1:] order (broken, body_contact, tilt, low_base, off_course).
        self._causes = [broken, self._trunk_ends,
                        (np.abs(roll) > tc.max_roll) | (np.abs(pitch) > tc.max_pitch),
                        (p[:, 2] - ground < tc.min_base_height) | (p[:, 2] < tc.min_base_z),
                        lateral > tc.lateral_margin]
        terminated = ~broken & np.logical_or.reduce(self._causes[1:])
        time_out = ((self.t >= cfg.episode_length - 1e-9) & ~terminated) | broken
        self.broken_episodes += int(broken.sum())
        q_star = joint_targets(applied, self._pd)
        torque = obs_mod.clip(self._pd.kp * self.motor_strength * (q_star - q_j)
                              - self._pd.kd * self.motor_strength * qd_j, -EFFORT_LIMIT,
                              EFFORT_LIMIT)
        d_goal = obs_mod.norm(self.goal[:, :2] - p[:, :2], axis=1)
        s = rew.StepData(
            t=self.t, episode_length=cfg.episode_length, task_start=cfg.task_start, base_pos=p,
            base_vel=v_w, base_vel_b=np.einsum("nji,nj->ni", R, v_w),
            base_omega_b=np.einsum("nji,nj->ni", R, omega_w),
            gravity_b=-R[:, 2, :], goal=self.goal, goal_dist=d_goal, q=q_j, qd=qd_j,
            q_default=DEFAULT_Q, q_soft_limits=self._q_soft_limits,
            action_range=self.action_bounds, action=actions,
            last_action=self.last_action, torque=torque,
            foot_force=self.foot_force, foot_contact=contact, foot_vel=foot_vel,
            foot_on_edge=on_edge, contact_time=self.contact_time,
            air_time_at_touchdown=air_at_td, touchdown=touchdown,
            body_contact=self.body_contact[:, 1], trunk_contact=self.body_contact[:, 0],
            terminated=terminated,
            params=cfg.reward_params)
        self._per_term.clear()
        total = rew.compute_rewards(cfg.rewards, s, cfg.control_dt, self._per_term)
        if not np.all(np.isfinite(total)):  # a broken state: keep every finite term
            total[:] = 0.0
            for k, r in self._per_term.items():
                np.nan_to_num(r, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
                total += r
        for k, r in self._per_term.items():
            self.episode_sums[k] += r
        return terminated | time_out, time_out, total

    def _finish_episodes(self, ended, time_out) -> dict[str, float]:
        p = self.q_full[ended, 4:7]
        d = np.linalg.norm(self.goal[ended, :2] - p[:, :2], axis=1)
        # The first true cause in END_REASONS order; 0 = the time limit.
        reason = np.select([c[ended] for c in self._causes], np.arange(1, len(END_REASONS)), 0)
        # A success ends at the time limit within success_radius of the target: a fall (or a
        # broken simulation) next to the target is not one.
        success = (d < self.cfg.success_radius) & (reason == 0)
        frac = np.array([traversed_fraction(self.tiles[i], self.start_xy[i], p[k, :2],
                                            self.goal[i]) for k, i in enumerate(ended)])
        frac[~np.isfinite(frac)] = 0.0  # a non-finite (broken) state traversed nothing known
        failed = ~time_out[ended]
        kinds = [self.curriculum.kind_of(i) for i in ended]
        if self.cfg.curriculum.eval_difficulty < 0:
            # A broken episode (the simulator's fault) moves no level: it was cut short, so its
            # traversed fraction would demote it.
            judged = ~self._causes[0][ended]
            self.curriculum.update(ended[judged], frac[judged], failed[judged])
        self.last_success[ended] = success
        self.last_traversed[ended] = frac
        self.last_distance[ended] = d
        self.last_end_state[ended] = self._qv[ended]
        self.last_end_reason[ended] = reason
        info = {f"rew_{k}": float(np.mean(v[ended])) for k, v in self.episode_sums.items()}
        info["success"] = float(np.mean(success))
        info["traversed"] = float(np.mean(frac))
        info["length_s"] = float(np.mean(self.t[ended]))
        for k, name in enumerate(END_REASONS):  # how the episodes ended, as shares
            info[f"end/{name}"] = float(np.mean(reason == k))
        for kind in set(kinds):
            m = np.array([k == kind for k in kinds])
            info[f"success/{kind}"] = float(np.mean(success[m]))
            info[f"n/success/{kind}"] = int(m.sum())  # its weight (leeps_drake.episode_info)
        for v in self.episode_sums.values():
            v[ended] = 0.0
        return info

    def _grow_pool(self, i: int, num_boxes: int) -> EnvRobot:
        """Rebuilds env i's Drake world with room for num_boxes terrain boxes in env i's pool.
        Every robot of the world gets its tile (if its pool holds it), dynamics and state back;
        the reset that calls this then gives env i its new tile, dynamics and state."""
        w, span = self._world[i], self._spans[self._world[i]]
        old = self.worlds[w]
        sizes = [old.pool_size(k) for k in range(old.num_robots)]
        sizes[self._robot[i]] = pool_room(num_boxes)
        depth = self.cfg.depth if self.cfg.depth_enabled else None
        world = self.worlds[w] = EnvWorld(self.cfg.scene, sizes, depth,
                                          self.cfg.randomization.added_mass_inertia)
        for j in range(span.start, span.stop):
            k = self._robot[j]
            self.instances[j] = world.robot(k)
            if self.tiles[j] is not None and self.tiles[j].num_boxes <= sizes[k]:
                world.set_tile(k, self.tiles[j])
            world.set_dynamics(k, added_mass=self.added_mass[j],
                               motor_strength=self.motor_strength[j], friction=self.friction[j])
            if self.cfg.depth_enabled:
                world.set_camera_pitch(k, self.camera_pitch[j])
            world.set_state(k, self.q_full[j], self.v_full[j])
        return self.instances[i]

    def _place_maps(self, i: int, tile) -> None:
        """Copies the tile's maps into env i's slot of the shared grid (floor beyond them)."""
        g, t = self.grid, tile.grid
        if (t.x0, t.y0, t.ny, t.resolution) != (g.x0, g.y0, g.ny, g.resolution) or t.nx > g.nx:
            raise ValueError(f"tile '{tile.kind}' has a grid {t} that does not fit the env's {g}")
        self.height_maps[i, :t.nx] = tile.height
        self.height_maps[i, t.nx:] = FLOOR_Z
        self.ceiling_maps[i, :t.nx] = np.minimum(tile.ceiling, 1e3)
        self.ceiling_maps[i, t.nx:] = 1e3
        self.edge_maps[i] = obs_mod.edge_mask(self.height_maps[i],
                                              self.cfg.reward_params.edge_threshold)

    def curriculum_log(self) -> dict[str, float]:
        """Mean and highest level per terrain kind, for logging."""
        c = self.curriculum
        out = {}
        for k, kind in enumerate(c.kinds):
            levels = c.levels[c.kind_index == k]
            if len(levels):
                out[f"level/{kind}"] = float(levels.mean())
                out[f"max_level/{kind}"] = float(levels.max())
        return out

    def _reset_envs(self, ids) -> None:
        cfg, rc, rng = self.cfg, self.cfg.randomization, self.rng
        for i in ids:
            inst = self.instances[i]
            kind = self.curriculum.kind_of(i)
            level = self.curriculum.levels[i]
            refresh = (self.tiles[i] is None or self.tiles[i].kind != kind
                       or self._tile_level[i] != level
                       or self._episodes_on_tile[i] >= cfg.curriculum.tile_refresh_episodes)
            if refresh:
                difficulty = (cfg.curriculum.eval_difficulty if cfg.curriculum.eval_difficulty >= 0
                              else self.curriculum.tile_difficulty(i))
                self._tile_source[i] = (kind, float(difficulty), rng.bit_generator.state)
                tile = make_tile(kind, difficulty, rng)
                if tile.num_boxes > inst.pool_size:
                    inst = self._grow_pool(i, tile.num_boxes)
                inst.world.set_tile(inst.k, tile)
                self.tiles[i] = tile
                self._tile_level[i] = level
                self._episodes_on_tile[i] = 0
                self._place_maps(i, tile)
            self._episodes_on_tile[i] += 1
            tile = self.tiles[i]
            self.added_mass[i] = rng.uniform(*rc.added_mass)
            self.motor_strength[i] = rng.uniform(*rc.motor_strength, size=12)
            self.friction[i] = rng.uniform(*rc.friction)
            self.latency[i] = rng.integers(rc.latency_steps[0], rc.latency_steps[1] + 1)
            inst.world.set_dynamics(inst.k, added_mass=self.added_mass[i],
                                    motor_strength=self.motor_strength[i],
                                    friction=self.friction[i])
            if cfg.depth_enabled:
                noise = np.radians(rc.camera_pitch_noise)
                self.camera_pitch[i] = CAMERA_PITCH + self.camera_rng.uniform(-noise, noise)
                inst.world.set_camera_pitch(inst.k, self.camera_pitch[i])
            x, y, z, yaw = tile.start_xyz_yaw
            x += rng.uniform(-rc.xy_noise, rc.xy_noise)
            y += rng.uniform(-rc.xy_noise, rc.xy_noise)
            yaw += rng.uniform(-rc.yaw_noise, rc.yaw_noise)
            qj = DEFAULT_Q + rng.uniform(-rc.joint_noise, rc.joint_noise, size=12)
            q = standing_q([x, y, z + cfg.scene.spawn_height], yaw, qj)
            inst.set_state(q, np.zeros(NV))
            self.q_full[i] = q
            self.v_full[i] = 0.0
            self.goal[i] = course_target(tile, cfg.target_distance)
            self.start_xy[i] = (x, y)
            self.t[i] = 0.0
            self._steps[i] = 0
            self.last_action[i] = 0.0
            self._action_buf[i] = 0.0
            self.contact_time[i] = 0.0
            # As if each foot had just swung: a foot on the ground at the first step is not a
            # too-short swing.
            self.air_time[i] = cfg.reward_params.min_swing
            self.foot_force[i] = 0.0
            for v in self.episode_sums.values():  # (a reset() mid-episode: the Gym wrapper)
                v[i] = 0.0
        R, p, _, _ = self._base()
        self.foot_pos[ids] = np.einsum("nij,nkj->nki", R[ids], self._foot_b[ids]) + p[ids, None, :]

    def _observe(self, reset_mask) -> None:
        cfg = self.cfg
        # _evaluate (after the physics) or _reset_envs (after resets) computed the kinematics;
        # recomputed if q changed since (a caller that moved a robot by hand).
        R, p, omega_w, v_w = self._base(reuse=np.array_equal(self._kin_q, self.q_full))
        yaw = obs_mod.yaw_of(R)
        q_j, qd_j = self.q_full[:, self._qi], self.v_full[:, self._vi]
        goal_dir, dist = obs_mod.goal_in_yaw_frame(p[:, :2], yaw, self.goal[:, :2])
        time_left = 1.0 - self.t / cfg.episode_length
        obs = self.obs
        obs_mod.write_proprio(obs["proprio"], R, omega_w, q_j, qd_j, self.last_action, goal_dir,
                              dist, time_left)
        ground = self._ground_now
        contact = obs_mod.norm(self.foot_force, axis=2) > 1.0
        # Base height clipped as the scan dots are, so a ScanDotSensor's dot at the base gives
        # the same value in any Drake diagram (systems/policy.py).
        sc = cfg.scan
        height = obs_mod.clip(p[:, 2] - ground - sc.terrain_offset, sc.terrain_min,
                              sc.terrain_max) + sc.terrain_offset
        obs_mod.write_priv(obs["priv"], R, v_w, contact, height, self.goal[:, 2] - p[:, 2])
        index = scan_index(self.height_maps, self.grid, p, yaw, self._scan_apex_pts)
        P = len(self._scan_pts)
        terrain_scan(self.height_maps, self.grid, p, yaw, self._scan_pts, offset=sc.terrain_offset,
                     clip=(sc.terrain_min, sc.terrain_max), out=obs["scan"], index=index[:, :P])
        apex_scan(self.ceiling_maps, self.grid, p, yaw, self._apex_pts,
                  clip=(sc.apex_min, sc.apex_max), out=obs["apex"], index=index[:, P:])
        obs_mod.write_factors(obs["factors"], self.added_mass, self.motor_strength, self.friction,
                              self.latency)
        obs_mod.push_history(self._history, obs["proprio"])
        if np.any(reset_mask):
            # A fresh episode's history is its first frame repeated (EP).
            self._history[reset_mask] = obs["proprio"][reset_mask][:, None, :]
        if cfg.depth_enabled:
            self._observe_depth(reset_mask)

    def _observe_depth(self, reset_mask) -> None:
        """Renders the envs whose frame is due; obs["depth"] is the frame latency_frames old."""
        due = np.flatnonzero(reset_mask | (self._steps % self._depth_every == 0))
        if len(due):
            raw = np.stack([self.instances[i].render_depth() for i in due])
            frames = preprocess_depth(raw, self.cfg.depth).reshape(len(due), -1)
            buf = self._depth_buf
            fresh = reset_mask[due]
            buf[due[fresh]] = frames[fresh][:, None, :]  # a new episode starts with a full buffer
            old = due[~fresh]
            buf[old, :-1] = buf[old, 1:]
            buf[old, -1] = frames[~fresh]
        self.obs["depth"][:] = self._depth_buf[:, 0]
