"""The training envs' Drake worlds: K A1s, each with a PdController and its own reshapeable
terrain box pool, in one plant, one diagram and one Context (`EnvWorld`); `EnvRobot` is one
env's view of its robot.

Drake Diagrams cannot be pickled, so each worker builds its own worlds from a config. A world is
built once and reused across episodes: a reset writes a robot's state, and a new tile is poured
into that robot's pool of terrain boxes with `SceneGraph.ChangeShape` on the context (as `Convex`
hulls, because ChangeShape ignores a new pose for anchored geometry, but a hull's vertices can
sit anywhere). Robot k and its terrain sit ROBOT_SPACING * k along +y; every state and tile
crosses that offset here, so callers see each robot in its own tile's frame. Motor strength
changes the robot's actuator PD gains (per actuator, so per robot; pydrake 1.51 has no
per-context gains); trunk mass is a context parameter; friction is set on the robot's feet (the
terrain keeps mu = 1 and Drake combines 2*a*b/(a+b)).

One plant step steps all K robots: measured in benchmarks/one_plant.py at 1.12-1.57x the physics
throughput of K separate Simulators (16 robots), and one Python call instead of K. A solver
failure fails the whole world.

The plant keeps no sampled outputs (scene.plant_config, sampled_outputs=False): its contact
output ports (generalized contact forces, ContactResults) belong to the physics step that the
current state and actions are about to take, and evaluating them solves that step's contact
problem, which the step then reuses from Drake's cache (bitwise the same states as with sampled
ports, 2-9% less physics time: no step memory to copy, no reaction forces). A control period is
therefore `begin_step` (write the actions, take all but its last physics step), the reads of
that last step's contacts, and `finish_step`; `step` does both for callers that read nothing.

Depth cameras, when asked for, live in a diagram of their own (env_cameras.EnvCameras: why
there) that copies a robot's positions in before its frame.
"""
from __future__ import annotations

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, Convex, ProximityProperties, RoleAssign
from pydrake.math import RigidTransform
from pydrake.multibody.plant import CoulombFriction
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from leeps_drake.config import SceneConfig
from leeps_drake.env_cameras import EnvCameras
from leeps_drake.env_config import ADDED_MASS_INERTIA
from leeps_drake.robot import (BASE_BODY, CALF_NAMES, DEFAULT_Q, THIGH_NAMES, add_a1,
                               set_motor_strength)
from leeps_drake.scene import add_plant, point_contact_scene_graph_config
from leeps_drake.systems.pd_controller import PdController
from leeps_drake.terrain.drake_geometry import BOX_CORNERS
from leeps_drake.terrain.heightmap import FLOOR_SIZE, FLOOR_Z
from leeps_drake.terrain.tile import Tile

PARK_Z = -50.0  # [m] unused pool boxes wait far below the floor, culled by the broadphase

# Contact slots returned by EnvWorld.read_contacts.
FOOT_SLOTS = 4
# [N] A trunk, thigh or calf pair in ContactResults counts as contact only above this force.
# ContactResults lists every penetrating pair, also those the contact solve gives no force
# (separating, 5-10 mm deep: about half of all body pairs under random actions on stairs, rough
# and slope), and the generalized-force estimate (contacts.py) cannot see those; so they flagged
# a body contact only when something else sent the env to the exact read. Extreme-parkour counts
# a collision above 0.1 N too.
BODY_CONTACT_FORCE = 0.1
ROBOT_SPACING = 8.0  # [m] along +y between the robots (and tiles) of a world
NQ, NV = 19, 18  # one robot's positions [quat wxyz, xyz, joints] and velocities [w, v, joints]


def box_hull(center, size, rotation) -> Convex:
    """A box as the Convex hull of its 8 corners, in the world frame (from the points: no OBJ
    text to format and parse, and no rounding of the corners)."""
    verts = (BOX_CORNERS * size) @ np.asarray(rotation).T + center
    return Convex(np.ascontiguousarray(verts.T), "box")


def box_keys(tile: Tile) -> list[bytes]:
    """One key per box of the tile: the bytes of its centre, size and rotation."""
    rows = np.concatenate([tile.box_centers, tile.box_sizes,
                           tile.box_rotations.reshape(-1, 9)], axis=1)
    return [r.tobytes() for r in rows]


def combined_friction_to_foot(mu: float, terrain_mu: float = 1.0) -> float:
    """Foot friction that makes Drake's combined 2ab/(a+b) equal mu against terrain_mu."""
    if not 0.0 < mu < 2.0 * terrain_mu:
        raise ValueError(f"friction {mu} must lie in (0, {2 * terrain_mu})")
    return mu * terrain_mu / (2.0 * terrain_mu - mu)


class EnvWorld:
    """K A1s in one Drake world. Not thread-safe; not picklable (build per worker).

    Per-robot arguments use the robot's own layout: q (19,) = [quat wxyz, base xyz, 12 joints in
    policy order], v (18,) = [w_WB, v_WB (world frame), 12 joint rates], positions in its tile's
    frame.
    """

    def __init__(self, config: SceneConfig, pool_sizes, depth=None,
                 added_mass_inertia: str = "scaled"):
        """pool_sizes: terrain boxes per robot (one entry per robot). depth: a
        DepthCameraConfig to mount a D435i (RgbdSensor, RenderEngineVtk) on every robot, in a
        diagram of its own (env_cameras.EnvCameras) that sees each robot's tile as one perception
        Mesh; None renders nothing. added_mass_inertia: how set_dynamics adds mass to the trunk
        (RandomizationConfig.added_mass_inertia)."""
        if added_mass_inertia not in ADDED_MASS_INERTIA:
            raise ValueError(f"unknown added_mass_inertia {added_mass_inertia!r}; known: "
                             f"{', '.join(ADDED_MASS_INERTIA)}")
        self.config = config
        self._point_mass = added_mass_inertia == "point"
        self.num_robots = K = len(pool_sizes)
        builder = DiagramBuilder()
        plant, sg = add_plant(builder, config, sampled_outputs=False)
        sg.set_config(point_contact_scene_graph_config())  # cheaper ChangeShape (set_tile)
        self.plant, self.scene_graph = plant, sg
        self.handles = [add_a1(plant, kp=config.pd.kp, kd=config.pd.kd, model_name=f"a1_{k}")
                        for k in range(K)]
        self.offsets = np.array([[0.0, ROBOT_SPACING * k, 0.0] for k in range(K)])
        props = ProximityProperties()
        mu = config.physics.friction  # the terrain's (the feet's is set per episode)
        AddContactMaterial(friction=CoulombFriction(mu, mu), properties=props)
        # A box floor, not a HalfSpace (see heightmap.FLOOR_SIZE), under every robot's tile.
        span = ROBOT_SPACING * (K - 1)
        floor_pose = RigidTransform([0.0, 0.5 * span, FLOOR_Z - 0.5])
        floor_box = Box(FLOOR_SIZE, FLOOR_SIZE + span, 1.0)
        plant.RegisterCollisionGeometry(plant.world_body(), floor_pose, floor_box, "floor",
                                        props)
        self._pools = [[plant.RegisterCollisionGeometry(
            plant.world_body(), RigidTransform(), self._parked(k, j), f"terrain_{k}_{j}", props)
            for j in range(n)] for k, n in enumerate(pool_sizes)]
        plant.Finalize()
        # The cameras, if any, render in a diagram of their own (env_cameras.py).
        nq = plant.num_positions()
        # model_q[k]: the plant's q indices of robot k's model instance positions, in its order.
        model_q = [plant.GetPositionsFromArray(h.model, np.arange(nq, dtype=float)).astype(int)
                   for h in self.handles]
        self.cameras = None if depth is None else EnvCameras(
            config, depth, self.offsets, (floor_pose, floor_box), plant.GetPositionNames(),
            model_q, PARK_Z)
        self._writes = 0  # state writes (set_state, load_physics_state): the cameras' stamp
        # One action input (K * 12, robot-major) split to a PdController per robot.
        demux = builder.AddNamedSystem("actions", Demultiplexer([12] * K))
        for k, h in enumerate(self.handles):
            pd = builder.AddNamedSystem(f"pd_controller_{k}", PdController(
                config=config.pd, default_q=h.default_q))
            builder.Connect(demux.get_output_port(k), pd.get_input_port())
            builder.Connect(pd.get_output_port(), plant.get_desired_state_input_port(h.model))
        builder.ExportInput(demux.get_input_port(), "actions")
        self.diagram = builder.Build()
        # Stepped by the plant's discrete update applied by hand, not a Simulator (see
        # _advance): it must be the diagram's one periodic update, at the physics time step.
        self.context = self.diagram.CreateDefaultContext()
        self._next_state = self.diagram.AllocateDiscreteVariables()
        update = self.diagram.GetUniquePeriodicDiscreteUpdateAttribute()
        if update is None or abs(update.period_sec() - plant.time_step()) > 1e-12:
            raise RuntimeError("EnvWorld: the diagram's only periodic discrete update must be "
                               "the plant's step")
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.sg_context = sg.GetMyMutableContextFromRoot(self.context)
        self._action = self.diagram.get_input_port(0).FixValue(self.context, np.zeros(12 * K))
        # What each pool slot holds: a box's key (box_keys), or None while parked.
        self._slot_keys = [[None] * n for n in pool_sizes]
        self._source = plant.get_source_id()
        self._nominal_mass = [h.base_body.default_mass() for h in self.handles]
        # Each trunk's COM and rotational inertia about it, which a point payload keeps.
        self._trunk_com, self._trunk_inertia = [], []
        for h in self.handles:
            M = h.base_body.default_spatial_inertia()
            self._trunk_com.append(M.get_com())
            self._trunk_inertia.append(M.Shift(M.get_com()).CalcRotationalInertia())
        # Robot layout <-> plant: gather[k] indexes the plant's [q; v] for robot k's [q; v];
        # inst_q[k] / inst_v[k] index robot k's layout within its model instance's q / v.
        self._gather = np.zeros((K, NQ + NV), dtype=int)
        self._inst_q = np.zeros((K, NQ), dtype=int)
        self._inst_v = np.zeros((K, NV), dtype=int)
        for k, h in enumerate(self.handles):
            qs, vs = h.base_body.floating_positions_start(), \
                h.base_body.floating_velocities_start_in_v()
            q_idx = np.concatenate([np.arange(qs, qs + 7), h.q_indices(plant)])
            v_idx = np.concatenate([np.arange(vs, vs + 6), h.v_indices(plant)])
            self._gather[k] = np.concatenate([q_idx, nq + v_idx])
            in_q = model_q[k]
            in_v = plant.GetVelocitiesFromArray(
                h.model, np.arange(plant.num_velocities(), dtype=float)).astype(int)
            self._inst_q[k] = [int(np.flatnonzero(in_q == i)[0]) for i in q_idx]
            self._inst_v[k] = [int(np.flatnonzero(in_v == i)[0]) for i in v_idx]
        self._tau_ports = [plant.get_generalized_contact_forces_output_port(h.model)
                           for h in self.handles]
        self._contact_port = plant.get_contact_results_output_port()
        # int(body index) -> (robot, contact slot): feet 0..3, trunk 4, thighs/calves 5; None
        # for the world and terrain. A list: int() and a list read cost half a dict lookup keyed
        # by BodyIndex, for every contact pair of every world pass.
        self._slot: list[tuple[int, int] | None] = [None] * plant.num_bodies()
        for k, h in enumerate(self.handles):
            for j, b in enumerate(h.foot_bodies):
                self._slot[int(b.index())] = (k, j)
            self._slot[int(plant.GetBodyByName(BASE_BODY, h.model).index())] = (k, 4)
            for n in THIGH_NAMES + CALF_NAMES:
                self._slot[int(plant.GetBodyByName(n, h.model).index())] = (k, 5)
        self._foot_geoms = [[g for b in h.foot_bodies
                             for g in plant.GetCollisionGeometriesForBody(b)]
                            for h in self.handles]
        inspector = sg.model_inspector()
        self._foot_props = [[inspector.GetProximityProperties(g) for g in gs]
                            for gs in self._foot_geoms]
        self._time_step = plant.time_step()
        self._physics_steps = 0  # physics steps asked for
        self._steps_taken = 0  # physics steps taken
        self._q_inst = np.zeros(NQ)
        self._v_inst = np.zeros(NV)
        self.diagram.ExecuteInitializationEvents(self.context)

    def robot(self, k: int) -> "EnvRobot":
        return EnvRobot(self, k)

    def pool_size(self, k: int) -> int:
        """How many terrain boxes robot k's pool holds."""
        return len(self._pools[k])

    def render_depth(self, k: int) -> np.ndarray:
        """Raw depth (H, W) [m] of robot k's D435i at the current state (renders now)."""
        return self.cameras.render(k, self.plant.GetPositions(self.plant_context),
                                   (self._steps_taken, self._writes))

    def set_camera_pitch(self, k: int, pitch: float) -> None:
        """Robot k's D435i pitched down by `pitch` [rad] on its mount (robot.camera_pose_in_base;
        the model's own is robot.CAMERA_PITCH)."""
        self.cameras.set_camera_pitch(k, pitch)

    def _parked(self, k: int, j: int) -> Convex:
        return box_hull(np.array([0.1 * (j % 32), 0.1 * (j // 32), PARK_Z]) + self.offsets[k],
                        np.full(3, 0.01), np.eye(3))

    # --- per-episode configuration -------------------------------------------------------
    def set_tile(self, k: int, tile: Tile) -> None:
        """Pours the tile's boxes into robot k's pool; parks the boxes it no longer needs.

        Only slots that change are reshaped: a box the pool already holds (the same centre,
        size and rotation) keeps its slot, wherever the new tile lists it. A ChangeShape's cost
        grows with the world's geometries (Drake's collision filter adds and drops the reshaped
        one against every other): 0.2 ms in a one-robot world, 0.8 ms with 10 robots of 112
        boxes each. Consecutive tiles of one kind share 0-100% of their boxes (flat all, slope
        0.74, stairs 0.68, rough 0.31, tunnel none; benchmarks/tile_swap.py)."""
        n, pool, held = tile.num_boxes, self._pools[k], self._slot_keys[k]
        if n > len(pool):
            raise ValueError(f"tile '{tile.kind}' has {n} boxes; the robot's pool holds "
                             f"{len(pool)} (raise env.terrain_pool_size)")
        keys = box_keys(tile)
        # The slots of each box the pool holds (a list: a tile may hold one box twice).
        slots_of: dict[bytes, list[int]] = {}
        for j, key in enumerate(held):
            if key is not None:
                slots_of.setdefault(key, []).append(j)
        new = []  # indices of the tile's boxes that need a slot
        for i, key in enumerate(keys):
            if not slots_of.get(key):
                new.append(i)
            else:
                slots_of[key].pop()
        # Free slots: the stale ones first (reshaping one saves parking it), then parked ones.
        stale = sorted(j for slots in slots_of.values() for j in slots)
        free = stale + [j for j, key in enumerate(held) if key is None]
        assert len(free) >= len(new), "pool bookkeeping lost a slot"
        for i, j in zip(new, free):
            self._reshape(k, j, box_hull(tile.box_centers[i] + self.offsets[k],
                                         tile.box_sizes[i], tile.box_rotations[i]))
            held[j] = keys[i]
        for j in stale[len(new):]:
            self._reshape(k, j, self._parked(k, j))
            held[j] = None
        self._show(k, tile, keys)

    def pool_layout(self, k: int, tile: Tile) -> np.ndarray:
        """(pool size,) which of `tile`'s boxes each of robot k's pool slots holds (-1: parked),
        after set_tile(k, tile); restore_pool rebuilds that layout in another world."""
        free: dict[bytes, list[int]] = {}
        for i, key in enumerate(box_keys(tile)):
            free.setdefault(key, []).append(i)
        return np.array([-1 if key is None else free[key].pop() for key in self._slot_keys[k]],
                        dtype=np.int64)

    def restore_pool(self, k: int, tile: Tile, layout: np.ndarray) -> None:
        """Gives robot k's pool `tile` in the slots `layout` (pool_layout) names: the same
        geometries hold the same boxes, so the contacts come out in the same order."""
        if len(layout) != len(self._pools[k]):
            raise ValueError(f"a pool layout of {len(layout)} slots for a pool of "
                             f"{len(self._pools[k])}")
        keys = box_keys(tile)
        for j, i in enumerate(int(i) for i in layout):
            if i < 0:
                self._reshape(k, j, self._parked(k, j))
                self._slot_keys[k][j] = None
            else:
                self._reshape(k, j, box_hull(tile.box_centers[i] + self.offsets[k],
                                             tile.box_sizes[i], tile.box_rotations[i]))
                self._slot_keys[k][j] = keys[i]
        self._show(k, tile, keys)

    def physics_state(self) -> dict:
        """The plant's [q; v] (every robot, plant order) and the step counters: with the tiles
        (restore_pool) and dynamics (set_dynamics), all a world steps on from."""
        return {"qv": np.array(self.plant.GetPositionsAndVelocities(self.plant_context)),
                "steps_taken": self._steps_taken, "physics_steps": self._physics_steps}

    def load_physics_state(self, state: dict) -> None:
        self.plant.SetPositionsAndVelocities(self.plant_context, state["qv"])
        self._writes += 1
        self._steps_taken = int(state["steps_taken"])
        self._physics_steps = int(state["physics_steps"])
        self.context.SetTime(self._steps_taken * self._time_step)

    def _reshape(self, k: int, j: int, shape: Convex) -> None:
        self.scene_graph.ChangeShape(self.sg_context, self._source, self._pools[k][j], shape)

    def _show(self, k: int, tile: Tile, keys: list[bytes]) -> None:
        if self.cameras is not None:
            self.cameras.show(k, tile, keys)

    def set_dynamics(self, k: int, *, added_mass: float, motor_strength: np.ndarray,
                     friction: float) -> None:
        h = self.handles[k]
        mass = self._nominal_mass[k] + added_mass
        if self._point_mass:  # a payload at the trunk's COM: its inertia there unchanged
            h.base_body.SetSpatialInertiaInBodyFrame(self.plant_context, (
                SpatialInertia.MakeFromCentralInertia(mass, self._trunk_com[k],
                                                      self._trunk_inertia[k])))
        else:  # the trunk's inertia scales with its mass (its unit inertia kept)
            h.base_body.SetMass(self.plant_context, mass)
        set_motor_strength(h, motor_strength)
        mu = combined_friction_to_foot(friction, self.config.physics.friction)
        for g, base_props in zip(self._foot_geoms[k], self._foot_props[k]):
            props = ProximityProperties(base_props)
            props.UpdateProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
            self.scene_graph.AssignRole(self.sg_context, self._source, g, props,
                                        RoleAssign.kReplace)

    def set_state(self, k: int, q: np.ndarray, v: np.ndarray) -> None:
        """Robot k's state, in its layout and its tile's frame."""
        qi, vi = self._q_inst, self._v_inst
        qi[self._inst_q[k]] = q
        vi[self._inst_v[k]] = v
        qi[self._inst_q[k][4:7]] += self.offsets[k]
        model = self.handles[k].model
        self.plant.SetPositions(self.plant_context, model, qi)
        self.plant.SetVelocities(self.plant_context, model, vi)
        self._writes += 1

    # --- stepping --------------------------------------------------------------------------
    def step(self, actions: np.ndarray, duration: float) -> bool:
        """Holds `actions` (K, 12, policy order) for `duration` seconds. False if the solver
        failed (for every robot of the world)."""
        return self.begin_step(actions, duration) and self.finish_step()

    def begin_step(self, actions: np.ndarray, duration: float) -> bool:
        """Writes `actions` (K, 12, policy order) and takes all but the last physics step of a
        control period of `duration` seconds; the contact reads (generalized_contact_forces,
        read_contacts_of) then belong to that last step, which finish_step takes. False if the
        solver failed (for every robot of the world; call no finish_step then)."""
        # A fresh GetMutableData() per write: a stored reference would not invalidate the
        # plant's caches (drake_bench.md addendum).
        self._action.GetMutableData().set_value(np.ravel(actions))
        n = int(round(duration / self._time_step))
        self._physics_steps += n
        return n == 1 or self._advance(self._physics_steps - 1)

    def finish_step(self) -> bool:
        """Takes the control period's last physics step (its contact problem solved already if
        a contact read came first). False if the solver failed."""
        return self._advance(self._physics_steps)

    def _advance(self, steps: int) -> bool:
        """Takes physics steps until `steps` are taken. The plant's discrete update is the
        diagram's one periodic update (checked at build; the plant, SceneGraph and the PD
        primitives declare no other events, and a test steps a world
        bitwise as a Simulator does), so a step is that update (forced, into a buffer kept for it)
        written to the context, and the clock moved on: what Simulator.AdvanceTo does for it,
        without its event bookkeeping. Bitwise the same states; against AdvanceTo, 1.5-4.8%
        less time per env-step (16 and 28 envs, interleaved in one process), where
        EvalUniquePeriodicDiscreteUpdate saved 0-1%."""
        try:
            while self._steps_taken < steps:
                self.diagram.CalcForcedDiscreteVariableUpdate(self.context, self._next_state)
                self.context.SetDiscreteState(self._next_state)
                self._steps_taken += 1
                self.context.SetTime(self._steps_taken * self._time_step)
        except RuntimeError:
            # Asked for no more than were taken, so that the next period runs one period, not
            # this one's too.
            self._physics_steps = self._steps_taken
            return False
        return True

    def read_state(self, out: np.ndarray) -> None:
        """Fills out (K, 37): every robot's [q; v] in its layout and its tile's frame."""
        np.take(self.plant.GetPositionsAndVelocities(self.plant_context), self._gather, out=out)
        out[:, 4:7] -= self.offsets

    def generalized_contact_forces(self, out: np.ndarray) -> bool:
        """Fills out (K, 18) with each robot's generalized contact forces of the physics step
        about to be taken (see the module docstring and contacts.py) in its v layout: [moment
        (3), force (3) on the base, world frame; joint torques, policy order]. False if its
        contact solve failed (out is then NaN)."""
        try:
            for k, port in enumerate(self._tau_ports):
                out[k] = port.Eval(self.plant_context)[self._inst_v[k]]
        except RuntimeError:
            out[:] = np.nan
            self._physics_steps = self._steps_taken  # that step will not be taken
            return False
        return True

    def read_contacts(self, k: int, foot_force: np.ndarray, body_contact: np.ndarray) -> None:
        """Fills foot_force (4, 3) [N] (force on each of robot k's feet, world frame) and
        body_contact (2,): [its trunk touches something, a thigh or calf touches something],
        from the ContactResults of the physics step about to be taken (a body pair counts if it
        carries more than BODY_CONTACT_FORCE). LeepsEnv reads this only for envs
        whose generalized contact forces the feet alone do not explain (contacts.py)."""
        self.read_contacts_of([k], foot_force[None], body_contact[None])

    def read_contacts_of(self, robots, foot_force: np.ndarray, body_contact: np.ndarray) -> None:
        """read_contacts for several robots in one pass over the world's contacts: row r of
        foot_force (R, 4, 3) and body_contact (R, 2) belongs to robots[r]."""
        row: list[int | None] = [None] * len(self.handles)  # robot -> its row, if asked for
        for r, k in enumerate(robots):
            row[int(k)] = r
        foot_force[:] = 0.0
        body_contact[:] = False
        results = self._contact_port.Eval(self.plant_context)
        slot = self._slot
        loaded = BODY_CONTACT_FORCE ** 2
        for c in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(c)
            sa, sb = slot[int(info.bodyA_index())], slot[int(info.bodyB_index())]
            ra = None if sa is None else row[sa[0]]
            rb = None if sb is None else row[sb[0]]
            if ra is None and rb is None:
                continue
            f = info.contact_force()  # on body B, world frame
            if rb is not None:
                if sb[1] < FOOT_SLOTS:
                    foot_force[rb, sb[1]] += f
                elif f.dot(f) > loaded:
                    body_contact[rb, sb[1] - FOOT_SLOTS] = True
            if ra is not None:
                if sa[1] < FOOT_SLOTS:
                    foot_force[ra, sa[1]] -= f
                elif f.dot(f) > loaded:
                    body_contact[ra, sa[1] - FOOT_SLOTS] = True


class EnvRobot:
    """One env's robot in an EnvWorld (what tests and tools reach through LeepsEnv.instances)."""

    def __init__(self, world: EnvWorld, k: int):
        self.world, self.k = world, k
        self.plant, self.handles = world.plant, world.handles[k]

    @property
    def pool_size(self) -> int:
        return self.world.pool_size(self.k)

    def standing_state(self, xyz, yaw: float = 0.0, q_joints=None) -> np.ndarray:
        """q (19,) in the robot layout: base at xyz (tile frame) with `yaw`, joints q_joints."""
        return standing_q(xyz, yaw, q_joints)

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        self.world.set_state(self.k, q, v)

    def read_contacts(self, foot_force: np.ndarray, body_contact: np.ndarray) -> None:
        """EnvWorld.read_contacts: the contacts of the physics step that the current state and
        actions are about to take (after LeepsEnv.step, the next step's, solved here)."""
        self.world.read_contacts(self.k, foot_force, body_contact)

    def render_depth(self) -> np.ndarray:
        return self.world.render_depth(self.k)


def standing_q(xyz, yaw: float = 0.0, q_joints=None) -> np.ndarray:
    """q (19,) in the robot layout: [quat wxyz of `yaw`, xyz, joints (default pose)]."""
    q = np.empty(NQ)
    q[0:4] = [np.cos(0.5 * yaw), 0.0, 0.0, np.sin(0.5 * yaw)]
    q[4:7] = xyz
    q[7:] = DEFAULT_Q if q_joints is None else q_joints
    return q
