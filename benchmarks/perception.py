"""Perception costs: scan dots (batched fast path, QueryObject path) and depth frames.

    python benchmarks/perception.py [--envs 64] [--repeats 5]

Prints medians over `repeats` timed blocks (after a warm-up), each goal beside its measurement.
Fast path: every env has its own generated tile (random kind, difficulty 1) on TILE_GRID.
QueryObject path and depth: the combined "course" tile (via add_tile_geometry) plus the A1, so
the plant's body_poses vector has its real length; the base walks along the course.
"""
import argparse
import time

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.robot import add_a1, standing_positions
from leeps_drake.systems.depth_camera import (DepthCameraConfig, add_depth_camera,
                                              preprocess_depth, render_depth)
from leeps_drake.systems.scan_dots import (ScanDotConfig, add_scan_dot_sensor, apex_scan,
                                           scan_points, terrain_scan)
from leeps_drake.terrain.drake_geometry import add_tile_geometry
from leeps_drake.terrain.generators import GENERATORS, make_tile
from leeps_drake.terrain.tile import TILE_GRID


def median_us(fn, n, repeats):
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t) / n)
    return 1e6 * float(np.median(times))


def build(tile, with_scan, with_camera):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.005)
    handles = add_a1(plant)
    if with_camera:
        # Visual boxes by hand: add_tile_geometry's perception 'diffuse' is a numpy array, which
        # RenderEngineVtk rejects (it wants an Rgba).
        for k, (c, size, R) in enumerate(zip(tile.box_centers, tile.box_sizes,
                                             tile.box_rotations)):
            plant.RegisterVisualGeometry(plant.world_body(), RigidTransform(RotationMatrix(R), c),
                                         Box(*size), f"box{k}", [0.7, 0.7, 0.7, 1.0])
    else:
        add_tile_geometry(plant, tile, friction=1.0)
    plant.Finalize()
    scan = add_scan_dot_sensor(builder, plant, scene_graph, handles.base_body,
                               grid=tile.grid) if with_scan else None
    camera = add_depth_camera(builder, scene_graph, plant=plant,
                              camera_frame=handles.camera_frame)[0] if with_camera else None
    diagram = builder.Build()
    return diagram, diagram.CreateDefaultContext(), plant, handles, scan, camera


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    N = args.envs

    # Fast path: every env its own map on TILE_GRID, terrain (208) + apex (33 by default) per env-step.
    kinds = [k for k in GENERATORS if k != "course"]
    tiles = [make_tile(kinds[i % len(kinds)], 1.0, rng) for i in range(N)]
    assert all(t.grid == TILE_GRID for t in tiles)
    heights = np.stack([t.height for t in tiles])
    ceilings = np.stack([t.ceiling for t in tiles])
    terrain_pts, apex_pts = scan_points(ScanDotConfig())
    xyz = np.c_[rng.uniform(0, 6, N), rng.uniform(-1, 1, N), np.full(N, 0.3)]
    yaw = rng.uniform(-np.pi, np.pi, N)
    out_t, out_a = np.empty((N, len(terrain_pts))), np.empty((N, len(apex_pts)))

    def fast():
        terrain_scan(heights, TILE_GRID, xyz, yaw, terrain_pts, out=out_t)
        apex_scan(ceilings, TILE_GRID, xyz, yaw, apex_pts, out=out_a)

    us = median_us(fast, 200, args.repeats) / N
    print(f"scan dots, fast path ({N} envs, {len(terrain_pts)}+{len(apex_pts)} points): "
          f"{us:7.2f} us per env-step   (goal <= 20 us)")

    # QueryObject path: one diagram, the base moves every step.
    course = make_tile("course", 1.0, rng)
    diagram, context, plant, handles, scan, _ = build(course, True, False)
    plant_context = plant.GetMyContextFromRoot(context)
    scan_context = scan.GetMyContextFromRoot(context)
    qs = [standing_positions(plant, handles, [x, 0.0, 0.3])
          for x in np.linspace(0, course.target[0], 50)]
    terrain_port, apex_port = scan.GetOutputPort("terrain_scan"), scan.GetOutputPort("apex_scan")
    t = time.perf_counter()
    terrain_port.Eval(scan_context)
    init_ms = 1e3 * (time.perf_counter() - t)
    step = iter(range(10 ** 9))

    def query_path():
        plant.SetPositions(plant_context, qs[next(step) % len(qs)])
        terrain_port.Eval(scan_context)
        apex_port.Eval(scan_context)

    def set_only():
        plant.SetPositions(plant_context, qs[next(step) % len(qs)])

    us_q, us_set = median_us(query_path, 200, args.repeats), median_us(set_only, 200, args.repeats)
    print(f"scan dots, QueryObject path ({course.num_boxes} boxes): {us_q:7.1f} us per step "
          f"incl. {us_set:.1f} us SetPositions   (goal <= 200 us); "
          f"first evaluation (rasterize) {init_ms:.1f} ms")

    # Depth: render (invalidated by a new pose each frame), then preprocess.
    cfg = DepthCameraConfig()
    diagram, context, plant, handles, _, camera = build(course, False, True)
    plant_context = plant.GetMyContextFromRoot(context)
    camera_context = camera.GetMyContextFromRoot(context)
    t = time.perf_counter()
    raw = render_depth(camera, camera_context)
    first_ms = 1e3 * (time.perf_counter() - t)

    def render():
        plant.SetPositions(plant_context, qs[next(step) % len(qs)])
        render_depth(camera, camera_context)

    def full():
        plant.SetPositions(plant_context, qs[next(step) % len(qs)])
        preprocess_depth(render_depth(camera, camera_context), cfg)

    ms_raw = median_us(render, 30, args.repeats) / 1e3
    ms_pre = median_us(lambda: preprocess_depth(raw, cfg), 200, args.repeats) / 1e3
    ms_full = median_us(full, 30, args.repeats) / 1e3
    print(f"depth {cfg.width}x{cfg.height} raw render: {ms_raw:6.3f} ms per frame; "
          f"preprocess to {cfg.out_width}x{cfg.out_height}: {ms_pre:6.3f} ms; "
          f"render + preprocess: {ms_full:6.3f} ms   (goal <= 2.5 ms); "
          f"first render {first_ms:.0f} ms")


if __name__ == "__main__":
    main()
