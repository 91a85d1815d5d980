"""What a depth frame costs: one A1's D435i (RgbdSensor, RenderEngineVtk) over a tile seen as one
merged Mesh (terrain.drake_geometry.boxes_mesh, as env_cameras.EnvCameras shows it) against one
Convex per box (EnvWorld's perception twins of its pool slots until 2026-12-25), interleaved in
rounds; what replacing the mesh costs when a new tile comes; and the training env's own
cameras (env_instance.EnvWorld's EnvCameras: one camera A1 that takes each robot's q before its
frame) for worlds of 1 and 10 robots, frames cycling over the robots as the env renders its due
envs, interleaved in rounds.

    python benchmarks/depth_render.py [--kinds flat,rough,stairs,rock_jumbles,course]
                                      [--rounds 20] [--frames 20]

Both worlds hold the robot standing at the tile's start over the same floor box; every frame is
rendered afresh (the plant's positions are written before it, so the camera's cached image is
stale). LP_NUM_THREADS=2 in the environment gives llvmpipe's default on 2 cores (module doc of
systems/depth_camera.py). Prints per kind the boxes, the median ms per frame each way (IQR over
rounds), the ratio of the two, the largest depth difference between their images, and the median
ms of a ChangeShape to the next tile's mesh with its first frame (once per episode in the env).
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.config import SceneConfig
from leeps_drake.env_cameras import register_perceived
from leeps_drake.env_instance import box_hull, standing_q
from leeps_drake.robot import add_a1
from leeps_drake.scene import add_plant
from leeps_drake.systems.depth_camera import DepthCameraConfig, add_depth_camera
from leeps_drake.terrain.drake_geometry import boxes_mesh
from leeps_drake.terrain.generators import GENERATORS, make_tile
from leeps_drake.terrain.heightmap import FLOOR_SIZE, FLOOR_Z


class CameraWorld:
    """A standing A1 with its D435i over `tile`: one mesh (merged) or a Convex per box."""

    def __init__(self, tile, merged: bool):
        builder = DiagramBuilder()
        scene = SceneConfig()
        plant, sg = add_plant(builder, scene, sampled_outputs=False)
        handles = add_a1(plant, kp=scene.pd.kp, kd=scene.pd.kd)
        floor = RigidTransform([0.0, 0.0, FLOOR_Z - 0.5])
        register_perceived(plant, floor, Box(FLOOR_SIZE, FLOOR_SIZE, 1.0), "floor")
        if merged:
            self.mesh_id = register_perceived(plant, RigidTransform(), boxes_mesh(
                tile.box_centers, tile.box_sizes, tile.box_rotations), "terrain")
        else:
            for j, (c, s, R) in enumerate(zip(tile.box_centers, tile.box_sizes,
                                              tile.box_rotations)):
                register_perceived(plant, RigidTransform(), box_hull(c, s, R), f"terrain_{j}")
        plant.Finalize()
        sensor, _ = add_depth_camera(builder, sg, plant=plant, camera_frame=handles.camera_frame)
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        self.plant, self.sg, self.source = plant, sg, plant.get_source_id()
        self.plant_context = plant.GetMyMutableContextFromRoot(context)
        self.sg_context = sg.GetMyMutableContextFromRoot(context)
        self.port = sensor.depth_image_32F_output_port()
        self.sensor_context = sensor.GetMyContextFromRoot(context)
        x, y, z, yaw = tile.start_xyz_yaw
        q = plant.GetPositions(self.plant_context)
        q[:7] = standing_q([x, y, z + 0.3], yaw)[:7]  # the base (free body first); joints 0
        plant.SetPositions(self.plant_context, q)
        self.q = q

    def frame(self) -> np.ndarray:
        self.plant.SetPositions(self.plant_context, self.q)  # the cached image goes stale
        return np.array(self.port.Eval(self.sensor_context).data[:, :, 0])

    def frames(self, n: int) -> float:
        t0 = time.perf_counter()
        for _ in range(n):
            self.frame()
        return (time.perf_counter() - t0) / n

    def show(self, tile) -> None:
        self.sg.ChangeShape(self.sg_context, self.source, self.mesh_id,
                            boxes_mesh(tile.box_centers, tile.box_sizes, tile.box_rotations))


def env_world_frames(kind: str, difficulty: float, robots: int):
    """An EnvWorld of `robots` robots with depth, each standing on its own tile of `kind`, and a
    function that renders `n` frames cycling over the robots, each after a state write."""
    from leeps_drake.env_instance import EnvWorld
    world = EnvWorld(SceneConfig(), [200] * robots, depth=DepthCameraConfig())
    for k in range(robots):
        tile = make_tile(kind, difficulty, np.random.default_rng(k))
        world.set_tile(k, tile)
        x, y, z, yaw = tile.start_xyz_yaw
        world.set_state(k, standing_q([x, y, z + 0.35], yaw), np.zeros(18))
    frame = [0]

    def frames(n: int) -> float:
        t0 = time.perf_counter()
        for _ in range(n):
            world.load_physics_state(world.physics_state())  # a new state: poses rewritten
            world.render_depth(frame[0] % robots)
            frame[0] += 1
        return (time.perf_counter() - t0) / n
    frames(robots)
    return frames


def quartiles(x) -> str:
    q = np.percentile(x, [25, 50, 75])
    return f"{q[1]:.3f} (IQR {q[0]:.3f}-{q[2]:.3f})"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default="flat,rough,stairs,rock_jumbles,course")
    ap.add_argument("--difficulty", type=float, default=0.5)
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--frames", type=int, default=20, help="frames per world per round")
    args = ap.parse_args()
    kinds = args.kinds.split(",")
    for kind in kinds:
        if kind not in GENERATORS:
            ap.error(f"unknown terrain kind '{kind}' (known: {', '.join(GENERATORS)})")
    lp = os.environ.get("LP_NUM_THREADS", "unset (add_depth_camera makes it 0)")
    print(f"one A1's D435i ({DepthCameraConfig().width} x {DepthCameraConfig().height}), "
          f"RenderEngineVtk; d = {args.difficulty}; {args.rounds} rounds of {args.frames} frames "
          f"per world, ms per frame; LP_NUM_THREADS at the start: {lp}")
    for kind in kinds:
        tile = make_tile(kind, args.difficulty, np.random.default_rng(0))
        merged, boxes = CameraWorld(tile, True), CameraWorld(tile, False)
        diff = float(np.nanmax(np.abs(merged.frame() - boxes.frame())))
        same_hits = bool(np.all(np.isfinite(merged.frame()) == np.isfinite(boxes.frame())))
        t_m, t_b = [], []
        for r in range(args.rounds):
            order = (merged, boxes) if r % 2 == 0 else (boxes, merged)
            times = {id(w): w.frames(args.frames) for w in order}
            t_m.append(1e3 * times[id(merged)])
            t_b.append(1e3 * times[id(boxes)])
        ratio = np.array(t_b) / np.array(t_m)
        other = make_tile(kind, args.difficulty, np.random.default_rng(1))
        swaps = []
        for i in range(10):
            t0 = time.perf_counter()
            merged.show((other, tile)[i % 2])
            merged.frame()
            swaps.append(1e3 * (time.perf_counter() - t0))
        print(f"{kind}: {tile.num_boxes} boxes; one mesh {quartiles(t_m)}, a Convex per box "
              f"{quartiles(t_b)}; per box / mesh {quartiles(ratio)}; largest depth difference "
              f"{diff:.2g} m, the same pixels hit: {same_hits}; a new tile's mesh and its first "
              f"frame {np.median(swaps):.2f} ms")
    for kind in kinds:
        worlds = {k: env_world_frames(kind, args.difficulty, k) for k in (1, 10)}
        t = {k: [] for k in worlds}
        for r in range(args.rounds):
            for k in (list(worlds) if r % 2 == 0 else list(worlds)[::-1]):
                t[k].append(1e3 * worlds[k](args.frames))
        print(f"{kind}, EnvWorld cameras, frames cycling over the robots: 1 robot "
              f"{quartiles(t[1])}, 10 robots sharing one camera A1 {quartiles(t[10])} ms a frame")


if __name__ == "__main__":
    main()
