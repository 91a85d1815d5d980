"""One training env's Drake world: plant + A1 + PdController + a reshapeable terrain box pool.

Drake Diagrams cannot be pickled, so each worker builds its own instances from a config. The
diagram is built once and reused across episodes: a reset writes the state, and a new tile is
poured into a fixed pool of terrain boxes with `SceneGraph.ChangeShape` on the context (as
`Convex` hulls, because ChangeShape ignores a new pose for anchored geometry, but a hull's
vertices can sit anywhere). Motor strength changes the plant's PD gains (no per-context gains in
pydrake 1.51; one plant per env makes it per env); trunk mass is a context parameter; friction
is set on the feet (the terrain keeps mu = 1 and Drake combines 2*a*b/(a+b)).
"""
from __future__ import annotations

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import (AddContactMaterial, Box, Convex, GeometryInstance, InMemoryMesh,
                              PerceptionProperties, ProximityProperties, Rgba, RoleAssign)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import CoulombFriction
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.config import SceneConfig
from leeps_drake.robot import BASE_BODY, CALF_NAMES, THIGH_NAMES, set_motor_strength
from leeps_drake.scene import add_plant_and_robot
from leeps_drake.systems.pd_controller import add_pd_controller
from leeps_drake.terrain.heightmap import FLOOR_SIZE, FLOOR_Z
from leeps_drake.terrain.tile import Tile

PARK_Z = -50.0  # [m] unused pool boxes wait far below the floor, culled by the broadphase
_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * 0.5
# The 12 outward triangles of _CORNERS (1-based OBJ indices); the OBJ reader needs faces.
_FACES = "".join(f"f {a} {b} {c}\n" for a, b, c in (
    (1, 2, 4), (1, 4, 3), (5, 7, 8), (5, 8, 6), (1, 5, 6), (1, 6, 2),
    (3, 4, 8), (3, 8, 7), (1, 3, 7), (1, 7, 5), (2, 6, 8), (2, 8, 4)))

# Contact slots returned by EnvInstance.read_contacts.
FOOT_SLOTS = 4


def box_hull(center, size, rotation) -> Convex:
    """A box as an 8-vertex Convex whose vertices are in the world frame."""
    verts = (_CORNERS * size) @ np.asarray(rotation).T + center
    obj = "".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in verts) + _FACES
    return Convex(InMemoryMesh(mesh_file=MemoryFile(obj, ".obj", "box")))


def _perception() -> PerceptionProperties:
    props = PerceptionProperties()
    props.AddProperty("phong", "diffuse", Rgba(0.7, 0.6, 0.5, 1.0))
    return props


def _add_sensor_only(builder, scene_graph, plant, handles, depth_config):
    from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams
    from pydrake.systems.sensors import RgbdSensor

    from leeps_drake.systems.depth_camera import depth_render_camera
    if not scene_graph.HasRenderer(depth_config.renderer_name):
        scene_graph.AddRenderer(depth_config.renderer_name,
                                MakeRenderEngineVtk(RenderEngineVtkParams()))
    frame = handles.camera_frame
    sensor = builder.AddNamedSystem("depth_camera", RgbdSensor(
        plant.GetBodyFrameIdOrThrow(frame.body().index()), frame.GetFixedPoseInBodyFrame(),
        depth_render_camera(depth_config)))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return sensor


def combined_friction_to_foot(mu: float, terrain_mu: float = 1.0) -> float:
    """Foot friction that makes Drake's combined 2ab/(a+b) equal mu against terrain_mu."""
    if not 0.0 < mu < 2.0 * terrain_mu:
        raise ValueError(f"friction {mu} must lie in (0, {2 * terrain_mu})")
    return mu * terrain_mu / (2.0 * terrain_mu - mu)


class EnvInstance:
    """A reusable Drake world for one env. Not thread-safe; not picklable (build per worker)."""

    def __init__(self, config: SceneConfig, pool_size: int, depth=None):
        """depth: a DepthCameraConfig to mount the D435i (RgbdSensor, RenderEngineVtk) and give
        the terrain pool a perception role; None renders nothing."""
        self.config = config
        builder = DiagramBuilder()
        plant, sg, handles = add_plant_and_robot(builder, config)
        self.plant, self.scene_graph, self.handles = plant, sg, handles
        props = ProximityProperties()
        AddContactMaterial(friction=CoulombFriction(1.0, 1.0), properties=props)
        # A box floor, not a HalfSpace (see heightmap.FLOOR_SIZE).
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(
            [0.0, 0.0, FLOOR_Z - 0.5]), Box(FLOOR_SIZE, FLOOR_SIZE, 1.0), "floor", props)
        self._pool = []
        for k in range(pool_size):
            self._pool.append(plant.RegisterCollisionGeometry(
                plant.world_body(), RigidTransform(), self._parked(k), f"terrain_{k}", props))
        # Perception twins of the pool (reshaped together) exist only when a camera renders.
        self._visual_pool = []
        if depth is not None:
            floor = GeometryInstance(RigidTransform([0.0, 0.0, FLOOR_Z - 0.5]),
                                     Box(FLOOR_SIZE, FLOOR_SIZE, 1.0), "floor_visual")
            floor.set_perception_properties(_perception())
            plant.RegisterVisualGeometry(plant.world_body(), floor)
            for k in range(pool_size):
                g = GeometryInstance(RigidTransform(), self._parked(k), f"terrain_visual_{k}")
                g.set_perception_properties(_perception())
                self._visual_pool.append(plant.RegisterVisualGeometry(plant.world_body(), g))
        plant.Finalize()
        self.depth_sensor = None
        if depth is not None:
            # Only the C++ RgbdSensor joins the diagram; the env renders it on demand.
            self.depth_sensor = _add_sensor_only(builder, sg, plant, handles, depth)
        pd = add_pd_controller(builder, plant, handles, config.pd)
        builder.ExportInput(pd.get_input_port(), "action")
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.sg_context = sg.GetMyMutableContextFromRoot(self.context)
        self._action = self.diagram.get_input_port(0).FixValue(self.context, np.zeros(12))
        self._pool_used = 0
        self._source = plant.get_source_id()
        self._q_default = plant.GetDefaultPositions()
        self._nominal_mass = handles.base_body.default_mass()
        self._contact_port = plant.get_contact_results_output_port()
        self._tau_contact_port = plant.get_generalized_contact_forces_output_port(handles.model)
        # Body index -> contact slot: feet 0..3, trunk 4, thighs/calves 5.
        self._slot = {b.index(): k for k, b in enumerate(handles.foot_bodies)}
        self._slot[plant.GetBodyByName(BASE_BODY, handles.model).index()] = 4
        for n in THIGH_NAMES + CALF_NAMES:
            self._slot[plant.GetBodyByName(n, handles.model).index()] = 5
        self._foot_geoms = [g for b in handles.foot_bodies
                            for g in plant.GetCollisionGeometriesForBody(b)]
        self._foot_props = [sg.model_inspector().GetProximityProperties(g)
                            for g in self._foot_geoms]
        self._depth_context = (self.depth_sensor.GetMyContextFromRoot(self.context)
                               if self.depth_sensor is not None else None)
        self._time_step = plant.time_step()
        self._physics_steps = 0
        self.simulator.Initialize()

    def render_depth(self) -> np.ndarray:
        """Raw depth (H, W) [m] of the D435i at the current state (renders now)."""
        return np.array(self.depth_sensor.depth_image_32F_output_port().Eval(
            self._depth_context).data[:, :, 0])

    @staticmethod
    def _parked(k: int) -> Convex:
        return box_hull(np.array([0.1 * (k % 32), 0.1 * (k // 32), PARK_Z]), np.full(3, 0.01),
                        np.eye(3))

    @property
    def pool_size(self) -> int:
        """How many terrain boxes this world holds."""
        return len(self._pool)

    # --- per-episode configuration -------------------------------------------------------
    def set_tile(self, tile: Tile) -> None:
        """Pours the tile's boxes into the pool; parks the rest (only boxes that change)."""
        n = tile.num_boxes
        if n > len(self._pool):
            raise ValueError(f"tile '{tile.kind}' has {n} boxes; the env pool holds "
                             f"{len(self._pool)} (raise env.terrain_pool_size)")
        for k in range(max(n, self._pool_used)):
            shape = (box_hull(tile.box_centers[k], tile.box_sizes[k], tile.box_rotations[k])
                     if k < n else self._parked(k))
            self.scene_graph.ChangeShape(self.sg_context, self._source, self._pool[k], shape)
            if self._visual_pool:
                self.scene_graph.ChangeShape(self.sg_context, self._source,
                                             self._visual_pool[k], shape)
        self._pool_used = n

    def set_dynamics(self, *, added_mass: float, motor_strength: np.ndarray,
                     friction: float) -> None:
        self.handles.base_body.SetMass(self.plant_context, self._nominal_mass + added_mass)
        set_motor_strength(self.handles, motor_strength)
        mu = combined_friction_to_foot(friction)
        for g, base_props in zip(self._foot_geoms, self._foot_props):
            props = ProximityProperties(base_props)
            props.UpdateProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
            self.scene_graph.AssignRole(self.sg_context, self._source, g, props,
                                        RoleAssign.kReplace)

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        self.plant.SetPositions(self.plant_context, q)
        self.plant.SetVelocities(self.plant_context, v)

    # --- stepping --------------------------------------------------------------------------
    def step(self, action: np.ndarray, duration: float) -> bool:
        """Holds `action` (12, policy order) for `duration` seconds. False if the solver failed."""
        # A fresh GetMutableData() per write: a stored reference would not invalidate the
        # plant's caches (drake_bench.md addendum).
        self._action.GetMutableData().set_value(action)
        # Targets on the integer grid of physics steps: t + duration accumulated in floats
        # lands a hair off the plant's step times and then runs 0 or 2 steps (8 in 20 000).
        self._physics_steps += int(round(duration / self._time_step))
        try:
            self.simulator.AdvanceTo(self._physics_steps * self._time_step)
        except RuntimeError:
            return False
        return True

    def positions_velocities(self) -> np.ndarray:
        return self.plant.GetPositionsAndVelocities(self.plant_context)

    def generalized_contact_forces(self) -> np.ndarray:
        """(18,) the robot's generalized contact forces of the last step (sampled port; see
        contacts.py): [moment (3), force (3) on the base, world frame; joint torques]."""
        return self._tau_contact_port.Eval(self.plant_context)

    def read_contacts(self, foot_force: np.ndarray, body_contact: np.ndarray) -> None:
        """Fills foot_force (4, 3) [N] (force on each foot, world frame) and body_contact (2,):
        [trunk touches something, a thigh or calf touches something], from ContactResults (every
        touching pair counts). LeepsEnv reads this only for envs whose generalized contact
        forces the feet alone do not explain (contacts.py)."""
        foot_force[:] = 0.0
        body_contact[:] = False
        results = self._contact_port.Eval(self.plant_context)
        slot = self._slot
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            a, b = slot.get(info.bodyA_index(), -1), slot.get(info.bodyB_index(), -1)
            if b >= 0 and b < FOOT_SLOTS:
                foot_force[b] += info.contact_force()
            elif a >= 0 and a < FOOT_SLOTS:
                foot_force[a] -= info.contact_force()
            for s in (a, b):
                if s >= FOOT_SLOTS:
                    body_contact[s - FOOT_SLOTS] = True
