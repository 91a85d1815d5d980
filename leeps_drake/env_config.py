"""Configuration of the batched training environment (leeps_drake/env.py's LeepsEnv).

Rewards are weights by term name (leeps_drake/rewards.py); every other knob is a field with its
unit. Loaded with leeps_drake.config.load_config; validate() runs after loading.
"""
from dataclasses import dataclass, field

from leeps_drake import rewards as rew
from leeps_drake.checks import check, check_interval, check_number
from leeps_drake.config import SceneConfig
from leeps_drake.systems.depth_camera import DepthCameraConfig
from leeps_drake.systems.scan_dots import ScanDotConfig
from leeps_drake.terrain.generators import GENERATORS
from leeps_drake.terrain.heightmap import GridSpec
from leeps_drake.terrain.tile import TILE_GRID


def default_reward_weights() -> dict[str, float]:
    return {
        "task": 10.0, "exploration": 1.0, "stall": -1.0, "termination": -10.0,
        "feet_contact_forces": -0.01, "slip": -0.1, "swing": -1.0, "check_contact": -0.5,
        "stumble": -1.0, "collision": -1.0, "trunk_collision": 0.0, "feet_edge": -1.0,
        "action_rate": -0.01, "dof_error": -0.05, "hip_pos": -0.5, "dof_pos_limits": -10.0,
        "action_saturation": -0.1, "torques": -1e-4,
        "lin_vel_z": -1.0, "ang_vel_xy": -0.05, "orientation": -1.0,
    }


# How added trunk mass enters the dynamics (RandomizationConfig.added_mass_inertia,
# EnvWorld.set_dynamics): "scaled", a denser trunk (Drake's SetMass keeps the unit inertia, so
# the inertia grows with the mass: x1.64 at +3 kg on the A1's 4.7 kg trunk); "point", a payload
# at the trunk's centre of mass (legged_gym and extreme-parkour add to the mass only: the
# rotational inertia about the COM is unchanged).
ADDED_MASS_INERTIA = ("scaled", "point")


@dataclass
class RandomizationConfig:
    """Per-episode domain randomization and reset noise (anchor_facts.md section 9)."""

    added_mass: list[float] = field(default_factory=lambda: [0.0, 3.0])  # [kg] trunk, EP
    # "scaled": the trunk's inertia grows with its mass (Drake's SetMass keeps the unit inertia:
    # x1.32 at the mean +1.5 kg; every run and checkpoint so far, runs/teacher2 included);
    # "point": a payload at the trunk's COM, its rotational inertia there unchanged (legged_gym,
    # EP: they add to the mass only)
    added_mass_inertia: str = "scaled"
    motor_strength: list[float] = field(default_factory=lambda: [0.8, 1.2])  # [-] per joint
    # [-] the feet's combined friction against the terrain's (scene.physics.friction): below
    # twice the terrain's, which Drake's combined 2ab/(a+b) cannot reach
    friction: list[float] = field(default_factory=lambda: [0.6, 1.5])
    latency_steps: list[int] = field(default_factory=lambda: [0, 1])  # [control steps]
    xy_noise: float = 0.2  # [m] start position, uniform +-
    yaw_noise: float = 0.3  # [rad] start heading, uniform +-
    joint_noise: float = 0.1  # [rad] start joint angles, uniform +-
    # [deg] the depth camera's pitch about its mount's, uniform +-, per episode (EP: +-5 deg per
    # env); drawn only with depth frames on, so the teacher's episodes do not change
    camera_pitch_noise: float = 5.0

    def validate(self):
        check_interval("randomization.added_mass", self.added_mass)
        check(self.added_mass_inertia in ADDED_MASS_INERTIA,
              f"unknown randomization.added_mass_inertia {self.added_mass_inertia!r}; known: "
              f"{', '.join(ADDED_MASS_INERTIA)}")
        check_interval("randomization.motor_strength", self.motor_strength, low=0.0,
                       low_open=True)
        check_interval("randomization.friction", self.friction, low=0.0, low_open=True)
        check_interval("randomization.latency_steps", self.latency_steps, low=0, integer=True)
        for name in ("xy_noise", "yaw_noise", "joint_noise", "camera_pitch_noise"):
            check_number(f"randomization.{name}", getattr(self, name), low=0.0)


@dataclass
class TerminationConfig:
    max_roll: float = 1.0  # [rad]
    max_pitch: float = 1.5  # [rad] (EP); climbing a 0.7 m barrier pitches the base ~1.1 rad
    # [m] base above the ground under it. Under the lowest tunnel roof (0.16 m) the trunk
    # (0.057 m half height) must keep its centre below 0.103 m; at 0.12 the top tunnel levels
    # could not be passed at all.
    min_base_height: float = 0.08
    # [m] a base lower than this (tile frame: every course surface is at z >= 0, pits lie below)
    # also ends the episode as low_base: a fall into a pit, which the height over the pit floor
    # does not catch (EP ends at base z < -0.25). Without it a robot walking the pit floor to
    # the time-out was promoted by its progress along x.
    min_base_z: float = -0.25
    lateral_margin: float = 1.5  # [m] farther than this off the start-target line is off course
    # A trunk touching the terrain ends the episode (legged_gym). False: it does not (EP, whose
    # climbs brush the trunk over a barrier's edge); the trunk_collision reward term prices it.
    trunk_contact: bool = True
    # Whether an episode's time-out is flagged in infos["time_outs"] (the value bootstrap of
    # rsl_rl and legged_gym; Gymnasium's `truncated`). Every actor and critic input here holds
    # the time left (proprio.time_left), so the 8 s limit is part of the task and a time-out is
    # a terminal state: bootstrapping it gives the last state the value r / (1 - gamma) of its
    # own reward (runs/teacher2's critic: V 7.7 with 0.02 s left against 4.4 with 8 s), the last
    # step's reward ~100 times its weight. False: only broken episodes (a solver failure, a
    # non-finite state) are flagged. runs/teacher2 trained with True (teacher.yaml).
    bootstrap_time_outs: bool = False

    def validate(self):
        for name in ("max_roll", "max_pitch", "lateral_margin"):
            check_number(f"termination.{name}", getattr(self, name), low=0.0, low_open=True)
        for name in ("min_base_height", "min_base_z"):
            check_number(f"termination.{name}", getattr(self, name))


@dataclass
class CurriculumConfig:
    kinds: list[str] = field(default_factory=lambda: ["flat", "rough", "slope", "stairs"])
    num_levels: int = 10
    max_init_level: int = 0  # paper: robots start at the easiest level
    tile_refresh_episodes: int = 4  # new random tile every k episodes (or on a level change)
    # Width [levels] of the band around each level that a new tile's difficulty is drawn from
    # (terrain/curriculum.py); 0: the level's own difficulty. Not applied at eval_difficulty.
    level_jitter: float = 0.0
    # Share of the envs per kind, relative (kind -> weight; a kind not named weighs 1; a named
    # kind not in `kinds` has no effect). Empty or all equal: equal blocks. Each worker process
    # splits its own envs this way (and gives every weighted kind at least one).
    kind_weights: dict[str, float] = field(default_factory=dict)
    # >= 0: every tile at this difficulty and no level changes (evaluation); < 0: curriculum.
    eval_difficulty: float = -1.0
    # An episode that terminated early (a fall, trunk contact, ...) after traversing > 60 % of
    # the course: True promotes it (legged_gym), False demotes it (terrain/curriculum.py).
    promote_failed: bool = True

    def validate(self):
        # An unknown kind would otherwise surface only when an env of that block first resets
        # (inside a worker process, or never if no env is assigned to it).
        unknown = [k for k in self.kinds if k not in GENERATORS]
        if unknown:
            raise ValueError(f"unknown terrain kind(s) {', '.join(unknown)} in curriculum.kinds; "
                             f"known: {', '.join(GENERATORS)}")
        if not self.kinds:
            raise ValueError("curriculum.kinds is empty")
        check_number("curriculum.num_levels", self.num_levels, low=1, integer=True)
        check_number("curriculum.max_init_level", self.max_init_level, low=0,
                     high=self.num_levels - 1, integer=True)
        check_number("curriculum.tile_refresh_episodes", self.tile_refresh_episodes, low=1,
                     integer=True)
        check(self.eval_difficulty <= 1.0,
              f"curriculum.eval_difficulty must be < 0 (the curriculum) or in [0, 1], got "
              f"{self.eval_difficulty!r}")
        if not 0.0 <= float(self.level_jitter) < float("inf"):
            raise ValueError(f"curriculum.level_jitter must be finite and >= 0, got "
                             f"{self.level_jitter!r}")
        # A known kind that the curriculum does not use may keep a weight (YAML overrides merge
        # maps, so a run narrowed to fewer kinds cannot drop it); an unknown one is a typo.
        stray = [k for k in self.kind_weights if k not in GENERATORS]
        if stray:
            raise ValueError(f"unknown terrain kind(s) {', '.join(stray)} in "
                             f"curriculum.kind_weights; known: {', '.join(GENERATORS)}")
        bad = [k for k, w in self.kind_weights.items() if not 0.0 <= float(w) < float("inf")]
        if bad:
            raise ValueError(f"curriculum.kind_weights must be finite and >= 0; got "
                             f"{', '.join(f'{k}: {self.kind_weights[k]}' for k in bad)}")

    def weights(self) -> list[float] | None:
        """One weight per kind, or None for equal blocks."""
        if not self.kind_weights:
            return None
        return [float(self.kind_weights.get(k, 1.0)) for k in self.kinds]


@dataclass
class EnvConfig:
    """The training environment."""

    num_envs: int = 16
    seed: int = 0
    scene: SceneConfig = field(default_factory=SceneConfig)
    control_dt: float = 0.02  # [s] policy period (50 Hz)
    episode_length: float = 8.0  # [s] T_episode
    task_start: float = 6.0  # [s] T_task
    success_radius: float = 0.5  # [m] an episode that runs to its time limit and ends within
    # this of the target is a success
    # > 0: each episode's target lies this far [m] along the course axis from the tile's start
    # point (on the ground there) instead of at the tile's own target (~6-6.6 m out on single
    # obstacles). 3.0 on flat is the task of the Stable-Baselines3 reference (issue 5). On other
    # kinds the target may then sit on or before the obstacle (a point over a pit moves along the
    # axis to the nearest walkable ground: curriculum.course_target), and the curriculum judges
    # the traversal of that shorter course only. Must exceed success_radius.
    target_distance: float = 0.0
    history_length: int = 10  # proprio frames for the adaptation/estimation modules
    # Terrain boxes per env at the start. An env whose tile needs more is rebuilt with room for
    # it (rounded up to POOL_GROWTH): every pool box costs physics time, parked or not (16 envs:
    # 227-239 us per env-step with 160 boxes, 215 with 48, 206-208 with 8).
    terrain_pool_size: int = 16
    # Envs per Drake world (one plant and one Context stepping them together; env_instance.py;
    # a solver failure resets the whole world). 20 envs driven by the teacher (iteration
    # 19120, benchmarks/results/teacher_env.txt): 1868-1959 env-steps/s with 10 per world,
    # 1842-1924 with 5, 1611-1656 with 1 and 1548-1703 with 20. With depth frames use 1: a camera
    # renders its whole world (8 robots: 8.3 ms a frame on stairs, 1 robot: 2.6 ms), so 16 envs
    # stepped 0.13x the bare plant with 10 per world and 0.25x with 1 (training/configs/
    # student.yaml; benchmarks/results/env_speed.txt, 2026-12-25).
    robots_per_world: int = 10
    scan: ScanDotConfig = field(default_factory=ScanDotConfig)
    rewards: dict[str, float] = field(default_factory=default_reward_weights)
    reward_params: rew.RewardParams = field(default_factory=rew.RewardParams)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    # Depth frames (obs group "depth", out_height * out_width, normalized) for DAgger: rendered
    # for every env at depth.update_rate, delayed by depth.latency_frames frames.
    depth_enabled: bool = False
    depth: DepthCameraConfig = field(default_factory=DepthCameraConfig)
    # Foot forces come from the generalized contact forces (contacts.py); an env whose feet
    # alone leave a residual above contact_tolerance [N] (a trunk, thigh or calf touching) is
    # read from ContactResults. So a body contact carrying less than about that force goes
    # unseen (no termination, no collision penalty). exact_contacts: always read
    # ContactResults (a body pair counts above env_instance.BODY_CONTACT_FORCE, 0.1 N; ~25 us
    # more per env-step).
    contact_tolerance: float = 0.25
    exact_contacts: bool = False

    def validate(self):
        rew.check_weights(self.rewards)
        check_number("num_envs", self.num_envs, low=1, integer=True)
        check_number("control_dt", self.control_dt, low=0.0, low_open=True)
        check_number("episode_length", self.episode_length, low=0.0, low_open=True)
        check_number("task_start", self.task_start, low=0.0)
        check_number("success_radius", self.success_radius, low=0.0, low_open=True)
        check_number("history_length", self.history_length, low=1, integer=True)
        check_number("terrain_pool_size", self.terrain_pool_size, low=0, integer=True)
        check_number("contact_tolerance", self.contact_tolerance, low=0.0)
        d = self.target_distance
        if d != 0.0 and not self.success_radius < d < float("inf"):
            raise ValueError(f"target_distance must be 0 (the tile's own target) or finite and "
                             f"beyond success_radius {self.success_radius} m; got {d}")
        if self.task_start >= self.episode_length:
            raise ValueError("task_start must be < episode_length")
        if self.robots_per_world < 1:
            raise ValueError(f"robots_per_world must be >= 1, got {self.robots_per_world}")
        if round(self.control_dt / self.scene.physics.time_step, 6) % 1:
            raise ValueError("control_dt must be a multiple of scene.physics.time_step")
        mu = self.scene.physics.friction
        lo, hi = self.randomization.friction
        if not 0.0 < lo <= hi < 2.0 * mu:
            raise ValueError(f"randomization.friction {self.randomization.friction} must lie in "
                             f"(0, {2.0 * mu}): twice the terrain's scene.physics.friction {mu}")
        if self.depth_enabled and round(1.0 / (self.depth.update_rate * self.control_dt), 6) % 1:
            raise ValueError("depth.update_rate must divide the policy rate 1/control_dt")


COURSE_LENGTH = 26.0  # [m] of map along x when the curriculum includes the combined course


def env_grid(kinds) -> GridSpec:
    """The map grid shared by all envs: TILE_GRID, or longer along x for the course."""
    g = TILE_GRID
    if "course" not in kinds:
        return g
    return GridSpec(g.x0, g.y0, int(round(COURSE_LENGTH / g.resolution)) + 1, g.ny,
                    g.resolution)
