"""Run the A1 on one terrain tile: `python -m leeps_drake.simulate --terrain stairs ...`.

Headless by default; `--html out.html` writes a self-contained Meshcat replay, `--meshcat`
serves it live. `--policy stand` holds the default pose; `--policy PATH` runs a checkpoint: a
teacher (training/train.py's) on scan dots, or a student (training/train_student.py's) on the
depth camera it was trained with.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from leeps_drake.config import TERRAIN_KINDS, SceneConfig, TerrainConfig


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="python -m leeps_drake.simulate", description=__doc__)
    ap.add_argument("--terrain", default="flat", help=f"one of {', '.join(TERRAIN_KINDS)}")
    ap.add_argument("--difficulty", type=float, default=0.0, help="in [0, 1]")
    ap.add_argument("--duration", type=float, default=8.0, help="[s] simulated time")
    ap.add_argument("--policy", default="stand", help="'stand' or a checkpoint path (.pt)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dt", type=float, default=None, help="[s] physics time step")
    ap.add_argument("--meshcat", action="store_true", help="serve a live Meshcat view")
    ap.add_argument("--html", type=Path, default=None, help="write a Meshcat replay here")
    ap.add_argument("--show-scans", action="store_true", help="draw the scan dots")
    ap.add_argument("--depth-png", type=Path, default=None, help="save depth frames here")
    return ap.parse_args(argv)


def _fail(msg: str) -> None:
    print(f"simulate: error: {msg}", file=sys.stderr)
    raise SystemExit(2)


def run(args) -> dict:
    """Builds the scene, runs it, returns a summary (final base position, target, success)."""
    from pydrake.systems.analysis import Simulator

    from leeps_drake.scene import build_scene
    try:
        terrain = TerrainConfig(kind=args.terrain, difficulty=args.difficulty, seed=args.seed)
    except ValueError as e:
        _fail(str(e))
    policy_ckpt = None
    if args.policy != "stand":
        path = Path(args.policy)
        if not path.is_file():
            _fail(f"policy file {path} does not exist")
        from leeps_drake.systems.policy import load_policy_checkpoint
        try:
            policy_ckpt = load_policy_checkpoint(path, students=True)
        except ValueError as e:
            _fail(str(e))
    base_cfg = policy_ckpt.env_config.scene if policy_ckpt is not None else SceneConfig()
    physics = base_cfg.physics if args.dt is None else dataclasses.replace(
        base_cfg.physics, time_step=args.dt)
    config = SceneConfig(physics=physics, pd=base_cfg.pd, terrain=terrain,
                         spawn_height=base_cfg.spawn_height)
    meshcat = None
    if args.meshcat or args.html or args.show_scans:
        from pydrake.geometry import StartMeshcat
        meshcat = StartMeshcat()
    scan_cfg = policy_ckpt.env_config.scan if policy_ckpt is not None else None
    if args.show_scans and scan_cfg is None:
        from leeps_drake.systems.scan_dots import ScanDotConfig
        scan_cfg = ScanDotConfig()
    depth_cfg = None
    if policy_ckpt is not None and policy_ckpt.kind == "student":
        depth_cfg = policy_ckpt.env_config.depth  # the camera it was trained with
    elif args.depth_png is not None:
        from leeps_drake.systems.depth_camera import DepthCameraConfig
        depth_cfg = DepthCameraConfig()
    scene = build_scene(config, meshcat=meshcat, scan_config=scan_cfg, depth_config=depth_cfg,
                        policy=policy_ckpt, show_scans=args.show_scans)
    if meshcat is not None:
        # Look at the course from behind and to the side of the start.
        tx = 0.5 * (scene.tile.start_xyz_yaw[0] + scene.target[0])
        meshcat.SetCameraPose(np.array([tx - 3.5, -4.0, 2.5]), np.array([tx, 0.0, 0.0]))
    sim = Simulator(scene.diagram)
    ctx = sim.get_mutable_context()
    scene.set_start(ctx)
    if policy_ckpt is None:
        scene.diagram.GetInputPort("action").FixValue(ctx, np.zeros(12))
    if args.html and scene.meshcat_visualizer is not None:
        scene.meshcat_visualizer.StartRecording(set_transforms_while_recording=False)
    frames = []
    t, dt_frame = 0.0, 0.1
    sim.Initialize()
    while t < args.duration - 1e-9:
        t = min(t + dt_frame, args.duration)
        sim.AdvanceTo(t)
        if args.depth_png is not None:
            frames.append(np.array(scene.diagram.GetOutputPort("depth").Eval(ctx)))
    if args.html and scene.meshcat_visualizer is not None:
        scene.meshcat_visualizer.StopRecording()
        scene.meshcat_visualizer.PublishRecording()
        args.html.parent.mkdir(parents=True, exist_ok=True)
        args.html.write_text(meshcat.StaticHtml())
    if args.depth_png is not None:
        save_depth_pngs(frames, depth_cfg, args.depth_png)
    pc = scene.plant.GetMyContextFromRoot(ctx)
    p = scene.plant.EvalBodyPoseInWorld(pc, scene.handles.base_body).translation()
    dist = float(np.linalg.norm(p[:2] - scene.target[:2]))
    return {"final_base": p, "target": scene.target, "distance": dist,
            "critical": (scene.tile.critical_name, scene.tile.critical_dimension)}


def save_depth_pngs(frames, config, out_dir: Path) -> None:
    """Processed depth frames (normalized to [-0.5, 0.5]) as grey PNGs, near = dark."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.image import imsave
    out_dir.mkdir(parents=True, exist_ok=True)
    for k, f in enumerate(frames):
        img = np.asarray(f).reshape(config.out_height, config.out_width) + 0.5
        imsave(out_dir / f"depth_{k:04d}.png", np.clip(img, 0.0, 1.0), cmap="gray", vmin=0,
               vmax=1)


def main(argv=None):
    args = parse_args(argv)
    out = run(args)
    name, value = out["critical"]
    print(f"terrain {args.terrain} d={args.difficulty:.2f} ({name} {value:.3f}); "
          f"final base {np.round(out['final_base'], 3).tolist()}, target "
          f"{np.round(out['target'], 3).tolist()}, distance {out['distance']:.2f} m")
    if args.html:
        print(f"wrote {args.html}")


if __name__ == "__main__":
    main()
