"""The training envs' depth cameras: an EnvWorld's D435i in a Drake diagram of their own.

A RenderEngineVtk in the physics world's SceneGraph moves its actors at every physics step
(SceneGraph's pose update serves the proximity and render engines together), though frames come
at 10 Hz: a one-robot stairs world stepped in 176 us without a camera and 223 us with one
(interleaved, 30 rounds of 100 steps). So the cameras live in a second diagram (`EnvCameras`):
one A1 (the same model, its q laid out as each robot's model instance in the physics plant;
checked by name), the floor, and for each robot one perception Mesh of its tile's boxes
(terrain.drake_geometry.boxes_mesh: RenderEngineVtk's cost grows with its actors, and one mesh
draws the frame of the separate boxes, to 1 um, at 1.2-2.5x less per frame;
benchmarks/depth_render.py). To render robot k's frame the A1 takes robot k's q (its tile sits
at the robot's world offset) and the camera robot k's pitch: the K robots of a world share one
engine, one GL context and one set of robot actors, and no robot draws the others (8 m apart,
past the 3 m far plane, they were never in view). The engine lives in the diagram's context
only: a context holds its own clone of the model's engines, and the model's would never draw.

The robot's own visual geometry is in view as on the robot (a low camera sees the front feet):
the front legs below the hips. The rest of the A1 (trunk, hips, rear legs) lies behind the
camera, which sits at the trunk's front (robot.CAMERA_P_BC) looking ahead (pitch 0 +- 5 deg), so
it keeps no perception role here: fewer actors to draw in every frame, the same pixels.
"""
from __future__ import annotations

import numpy as np
from pydrake.geometry import GeometryInstance, PerceptionProperties, Rgba, Role
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import RgbdSensor

from leeps_drake.config import SceneConfig
from leeps_drake.robot import CALF_NAMES, FOOT_NAMES, THIGH_NAMES, add_a1, camera_pose_in_base
from leeps_drake.scene import add_plant
from leeps_drake.systems.depth_camera import (DepthCameraConfig, depth_render_camera,
                                              vtk_engine)
from leeps_drake.terrain.drake_geometry import boxes_mesh
from leeps_drake.terrain.tile import Tile


# The bodies of the A1 that its own camera can see (module doc).
IN_VIEW = tuple(n for n in THIGH_NAMES + CALF_NAMES + FOOT_NAMES if n.startswith("F"))


def register_perceived(plant, X_WG: RigidTransform, shape, name: str):
    """Registers `shape` at X_WG on the world body with a perception role (one colour)."""
    g = GeometryInstance(X_WG, shape, name)
    props = PerceptionProperties()
    props.AddProperty("phong", "diffuse", Rgba(0.7, 0.6, 0.5, 1.0))
    g.set_perception_properties(props)
    return plant.RegisterVisualGeometry(plant.world_body(), g)


class EnvCameras:
    """The D435i of each of K robots over their tiles, rendered on demand. Not thread-safe.

    offsets (K, 3): where each robot's tile sits in the world (EnvWorld.offsets); floor: the
    (pose, shape) of the world's floor box; position_names: the physics plant's
    GetPositionNames(); robot_q (K, 19): the indices in the physics plant's q of each robot's
    model instance positions, which must name this plant's positions. park_z: where an empty
    terrain mesh waits.
    """

    def __init__(self, config: SceneConfig, depth: DepthCameraConfig, offsets: np.ndarray,
                 floor: tuple, position_names: list[str], robot_q: np.ndarray, park_z: float):
        self.num_robots = K = len(offsets)
        self.offsets = np.asarray(offsets, dtype=float)
        self._robot_q = np.asarray(robot_q, dtype=int)
        builder = DiagramBuilder()
        plant, sg = add_plant(builder, config, sampled_outputs=False)  # never stepped
        h = add_a1(plant, kp=config.pd.kp, kd=config.pd.kd, model_name="a1")
        register_perceived(plant, floor[0], floor[1], "floor")
        # Until its first tile, a robot's mesh is one small box far below the floor.
        self._meshes = [register_perceived(plant, RigidTransform(), boxes_mesh(
            (np.array([0.0, 0.0, park_z]) + self.offsets[k])[None], np.full((1, 3), 0.01),
            np.eye(3)[None], f"terrain_{k}"), f"terrain_{k}") for k in range(K)]
        plant.Finalize()
        names = plant.GetPositionNames()
        for k in range(K):
            theirs = [position_names[i].split("::", 1)[-1] for i in self._robot_q[k]]
            if [n.split("::", 1)[-1] for n in names] != theirs:
                raise RuntimeError(f"EnvCameras: the camera plant's positions differ from "
                                   f"robot {k}'s in the physics plant")
        self._source = plant.get_source_id()
        inspector = sg.model_inspector()
        for g in inspector.GetAllGeometryIds(Role.kProximity):  # nothing here touches
            sg.RemoveRole(self._source, g, Role.kProximity)
        robot_frames = {plant.GetBodyFrameIdOrThrow(b.index()): b.name()
                        for b in (plant.get_body(i) for i in plant.GetBodyIndices(h.model))}
        for g in inspector.GetAllGeometryIds(Role.kPerception):
            body = robot_frames.get(inspector.GetFrameId(g))  # None: the floor, the tiles
            if body is not None and body not in IN_VIEW:
                sg.RemoveRole(self._source, g, Role.kPerception)
        f = h.camera_frame
        self.sensor = builder.AddNamedSystem("depth_camera", RgbdSensor(
            plant.GetBodyFrameIdOrThrow(f.body().index()), f.GetFixedPoseInBodyFrame(),
            depth_render_camera(depth)))
        builder.Connect(sg.get_query_output_port(), self.sensor.query_object_input_port())
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant, self.scene_graph = plant, sg
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.sg_context = sg.GetMyMutableContextFromRoot(self.context)
        sg.AddRenderer(self.sg_context, depth.renderer_name, vtk_engine())
        self._sensor_context = self.sensor.GetMyMutableContextFromRoot(self.context)
        self._port = self.sensor.depth_image_32F_output_port()
        # A copy: GetX_PB returns the context's parameter itself, which SetX_PB overwrites.
        X_PB = RigidTransform(self.sensor.GetX_PB(self._sensor_context))
        self._mounts = [X_PB] * K  # each robot's camera pose on its body
        self._mounted = X_PB  # the one the sensor holds
        self._shown = [None] * K  # the box keys each robot's mesh holds
        self._stamp = None  # (robot, world state) whose q the plant holds

    def render(self, k: int, q: np.ndarray, stamp) -> np.ndarray:
        """Raw depth (H, W) [m] of robot k's camera with the world at q (the physics plant's
        positions); robot k's q is copied in only when the robot or `stamp` (the world's
        state) changed."""
        if (k, stamp) != self._stamp:
            self.plant.SetPositions(self.plant_context, q[self._robot_q[k]])
            self._stamp = (k, stamp)
        if self._mounts[k] is not self._mounted:
            self.sensor.SetX_PB(self._sensor_context, self._mounts[k])
            self._mounted = self._mounts[k]
        return np.array(self._port.Eval(self._sensor_context).data[:, :, 0])

    def show(self, k: int, tile: Tile, keys: list[bytes]) -> None:
        """Robot k's camera sees `tile` (its box_keys `keys`): one Mesh, made only when the
        boxes change."""
        if keys == self._shown[k]:
            return
        self.scene_graph.ChangeShape(
            self.sg_context, self._source, self._meshes[k],
            boxes_mesh(tile.box_centers + self.offsets[k], tile.box_sizes, tile.box_rotations,
                       f"terrain_{k}"))
        self._shown[k] = keys

    def mesh_id(self, k: int):
        """The GeometryId of robot k's terrain mesh (read back by tests)."""
        return self._meshes[k]

    def set_camera_pitch(self, k: int, pitch: float) -> None:
        """Robot k's D435i pitched down by `pitch` [rad] on its mount (robot.camera_pose_in_base;
        the model's own is robot.CAMERA_PITCH)."""
        self._mounts[k] = camera_pose_in_base(pitch)
