"""Physics steps/s and real-time factor: our diagram against a bare MultibodyPlant.

    python benchmarks/sim_speed.py [--terrain flat] [--seconds 3] [--repeats 3]

"ours" = scene.build_scene (plant + A1 + PdController LeafSystem + terrain tile), the policy
input fixed once and rewritten every 20 ms; "bare" = a MultibodyPlant with the same A1 (built-in
PD, same gains) and the same tile, its desired-state port fixed once. Same tile, same dt, same
run, interleaved; medians over repeats. Goal: ours >= 0.95x bare.
"""
import argparse
import time

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.config import PhysicsConfig, SceneConfig, TerrainConfig
from leeps_drake.robot import DEFAULT_Q, add_a1
from leeps_drake.scene import build_scene, make_scene_tile
from leeps_drake.terrain.drake_geometry import add_tile_geometry

CONTROL_DT = 0.02


def bare(config: SceneConfig, tile):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=config.physics.time_step, discrete_contact_approximation="sap",
        sap_near_rigid_threshold=config.physics.sap_near_rigid_threshold), builder)
    h = add_a1(plant, kp=config.pd.kp, kd=config.pd.kd)
    add_tile_geometry(plant, tile, friction=config.physics.friction)
    plant.Finalize()
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(ctx)
    fixed = plant.get_desired_state_input_port(h.model).FixValue(
        pc, np.concatenate([DEFAULT_Q, np.zeros(12)]))
    x_des = np.concatenate([DEFAULT_Q, np.zeros(12)])

    def write(k):
        fixed.GetMutableData().set_value(x_des)
    return sim, plant, h, pc, write


def ours(config: SceneConfig, tile):
    scene = build_scene(config, tile=tile)
    sim = Simulator(scene.diagram)
    ctx = sim.get_mutable_context()
    fixed = scene.diagram.GetInputPort("action").FixValue(ctx, np.zeros(12))
    a = np.zeros(12)

    def write(k):
        fixed.GetMutableData().set_value(a)
    return sim, scene.plant, scene.handles, scene.plant.GetMyMutableContextFromRoot(ctx), write


def run_once(factory, config, tile, seconds):
    from leeps_drake.robot import standing_positions
    sim, plant, h, pc, write = factory(config, tile)
    x, y, z, yaw = tile.start_xyz_yaw
    plant.SetPositions(pc, standing_positions(plant, h, [x, y, z + config.spawn_height], yaw))
    sim.Initialize()
    sim.AdvanceTo(0.5)  # settle
    steps = int(round(seconds / CONTROL_DT))
    ctx = sim.get_context()
    t0 = time.perf_counter()
    for k in range(steps):
        write(k)
        sim.AdvanceTo(ctx.get_time() + CONTROL_DT)
    wall = time.perf_counter() - t0
    return seconds / wall, seconds / config.physics.time_step / wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--terrain", default="flat")
    ap.add_argument("--difficulty", type=float, default=0.5)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args()
    print(f"terrain {args.terrain} d={args.difficulty}, {args.seconds} s sim per run, "
          f"median of {args.repeats}")
    print(f"{'dt':>6} {'bare steps/s':>13} {'bare RTF':>9} {'ours steps/s':>13} {'ours RTF':>9} "
          f"{'ours/bare':>9}  {'pairwise ratio min..max':>24}")
    for dt in (0.005, 0.01, 0.02):
        config = SceneConfig(physics=PhysicsConfig(time_step=dt),
                             terrain=TerrainConfig(kind=args.terrain, difficulty=args.difficulty))
        tile = make_scene_tile(config)
        res = {"bare": [], "ours": []}
        for _ in range(args.repeats):
            for name, factory in (("bare", bare), ("ours", ours)):
                res[name].append(run_once(factory, config, tile, args.seconds))
        b = np.median(np.array(res["bare"]), axis=0)
        o = np.median(np.array(res["ours"]), axis=0)
        # Each repeat runs bare then ours back to back: their ratio shows the machine's noise.
        pair = np.array(res["ours"])[:, 1] / np.array(res["bare"])[:, 1]
        print(f"{dt:6.3f} {b[1]:13.0f} {b[0]:9.1f} {o[1]:13.0f} {o[0]:9.1f} {o[1] / b[1]:9.3f}"
              f"  {pair.min():11.3f} .. {pair.max():.3f}")


if __name__ == "__main__":
    main()
