"""The training envs' depth cameras: an EnvWorld's D435i in a Drake diagram of their own.

A RenderEngineVtk in the physics world's SceneGraph moves its actors at every physics step
(SceneGraph's pose update serves the proximity and render engines together), though frames come
at 10 Hz: a one-robot stairs world stepped in 176 us without a camera and 223 us with one
(interleaved, 30 rounds of 100 steps). So the cameras live in a second diagram (`EnvCameras`):
the same A1s in the same order (so the plant's q has the same layout; checked by name) without
proximity roles, the floor, and for each robot one perception Mesh of its tile's boxes
(terrain.drake_geometry.boxes_mesh: RenderEngineVtk's cost grows with its actors, and one mesh
draws the frame of the separate boxes, to 1 um, at 1.2-2.5x less per frame;
benchmarks/depth_render.py). The world hands over its q before a frame, once per state.

The robots' own visual geometry is in view as on the robot (a low camera sees the front feet).
"""
from __future__ import annotations

import numpy as np
from pydrake.geometry import GeometryInstance, PerceptionProperties, Rgba, Role
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import RgbdSensor

from leeps_drake.config import SceneConfig
from leeps_drake.robot import add_a1, camera_pose_in_base
from leeps_drake.scene import add_plant
from leeps_drake.systems.depth_camera import (DepthCameraConfig, add_vtk_renderer,
                                              depth_render_camera)
from leeps_drake.terrain.drake_geometry import boxes_mesh
from leeps_drake.terrain.tile import Tile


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
    GetPositionNames(), which this plant's must equal. park_z: where an empty terrain mesh waits.
    """

    def __init__(self, config: SceneConfig, depth: DepthCameraConfig, offsets: np.ndarray,
                 floor: tuple, position_names: list[str], park_z: float):
        self.num_robots = K = len(offsets)
        self.offsets = np.asarray(offsets, dtype=float)
        builder = DiagramBuilder()
        plant, sg = add_plant(builder, config, sampled_outputs=False)  # never stepped
        handles = [add_a1(plant, kp=config.pd.kp, kd=config.pd.kd, model_name=f"a1_{k}")
                   for k in range(K)]
        register_perceived(plant, floor[0], floor[1], "floor")
        # Until its first tile, a robot's mesh is one small box far below the floor.
        self._meshes = [register_perceived(plant, RigidTransform(), boxes_mesh(
            (np.array([0.0, 0.0, park_z]) + self.offsets[k])[None], np.full((1, 3), 0.01),
            np.eye(3)[None], f"terrain_{k}"), f"terrain_{k}") for k in range(K)]
        plant.Finalize()
        if plant.GetPositionNames() != list(position_names):
            raise RuntimeError("EnvCameras: the camera plant's positions differ from the "
                               "physics plant's")
        self._source = plant.get_source_id()
        inspector = sg.model_inspector()
        for g in inspector.GetAllGeometryIds(Role.kProximity):  # nothing here touches
            sg.RemoveRole(self._source, g, Role.kProximity)
        add_vtk_renderer(sg, depth.renderer_name)
        self.sensors = []
        for k, h in enumerate(handles):
            f = h.camera_frame
            sensor = builder.AddNamedSystem(f"depth_camera_{k}", RgbdSensor(
                plant.GetBodyFrameIdOrThrow(f.body().index()), f.GetFixedPoseInBodyFrame(),
                depth_render_camera(depth)))
            builder.Connect(sg.get_query_output_port(), sensor.query_object_input_port())
            self.sensors.append(sensor)
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant, self.scene_graph = plant, sg
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.sg_context = sg.GetMyMutableContextFromRoot(self.context)
        self._sensor_contexts = [s.GetMyMutableContextFromRoot(self.context)
                                 for s in self.sensors]
        self._ports = [s.depth_image_32F_output_port() for s in self.sensors]
        self._shown = [None] * K  # the box keys each robot's mesh holds
        self._stamp = None  # the world state whose q the plant holds

    def render(self, k: int, q: np.ndarray, stamp) -> np.ndarray:
        """Raw depth (H, W) [m] of robot k's camera with the world at q (the physics plant's
        positions); q is copied in only when `stamp` (the world's state) changed."""
        if stamp != self._stamp:
            self.plant.SetPositions(self.plant_context, q)
            self._stamp = stamp
        return np.array(self._ports[k].Eval(self._sensor_contexts[k]).data[:, :, 0])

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
        self.sensors[k].SetX_PB(self._sensor_contexts[k], camera_pose_in_base(pitch))
