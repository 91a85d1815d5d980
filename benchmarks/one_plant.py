"""K A1s in ONE MultibodyPlant (one Simulator, one AdvanceTo per control step) against K separate
Simulators stepped in turn: physics steps/s per robot, by how hard the robots move.

    python benchmarks/one_plant.py [--robots 16] [--amplitudes 0,0.3,0.6,1.0] [--steps 200]

Both sides use the env's world (leeps_drake.env_instance: built-in PD, flat tile as Convex hulls
in a pool of --pool boxes, the rest parked below the floor); in the shared plant robot k and its
pool sit 12 m apart along y. Each control step every robot gets joint targets q_default +
0.25 * U(-A, A) (A = amplitude; A = 0 stands still, A = 1 topples the robots), the same sequence
on both sides. This is the measurement behind the choice of one Simulator per env; the training
env does not use a shared plant (yet). Medians of 3 repeats after a warm-up.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, ProximityProperties
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.config import SceneConfig
from leeps_drake.env_instance import PARK_Z, box_hull
from leeps_drake.robot import add_a1, standing_positions
from leeps_drake.scene import plant_config
from leeps_drake.systems.pd_controller import joint_targets
from leeps_drake.terrain.generators import make_tile
from leeps_drake.terrain.heightmap import FLOOR_SIZE, FLOOR_Z

SPACING = 12.0  # [m] between robots (and their tiles) in the shared plant


class World:
    """`robots` A1s, each with its own tile pool, in one plant and one Simulator."""

    def __init__(self, robots: int, pool: int, scene: SceneConfig):
        ph = scene.physics
        builder = DiagramBuilder()
        plant, _ = AddMultibodyPlant(plant_config(ph), builder)
        props = ProximityProperties()
        AddContactMaterial(friction=CoulombFriction(ph.friction, ph.friction), properties=props)
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(
            [0.0, 0.0, FLOOR_Z - 0.5]), Box(FLOOR_SIZE, FLOOR_SIZE, 1.0), "floor", props)
        tile = make_tile("flat", 0.0, np.random.default_rng(0))
        if pool < tile.num_boxes:
            raise SystemExit(f"one_plant.py: error: --pool {pool} is smaller than the flat "
                             f"tile's {tile.num_boxes} boxes")
        self.handles = []
        for k in range(robots):
            self.handles.append(add_a1(plant, kp=scene.pd.kp, kd=scene.pd.kd, model_name=f"a1_{k}"))
            shift = np.array([0.0, SPACING * k, 0.0])
            for j in range(pool):
                shape = (box_hull(tile.box_centers[j] + shift, tile.box_sizes[j],
                                  tile.box_rotations[j]) if j < tile.num_boxes else
                         box_hull(np.array([0.1 * (j % 32), 0.1 * (j // 32), PARK_Z]) + shift,
                                  np.full(3, 0.01), np.eye(3)))
                plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), shape,
                                                f"terrain_{k}_{j}", props)
        plant.Finalize()
        self.sim = Simulator(builder.Build())
        ctx = self.sim.get_mutable_context()
        pc = plant.GetMyMutableContextFromRoot(ctx)
        x, y, z, yaw = tile.start_xyz_yaw
        q = plant.GetDefaultPositions().copy()
        for k, h in enumerate(self.handles):
            qk = standing_positions(plant, h, [x, y + SPACING * k, z + scene.spawn_height], yaw)
            s = h.base_body.floating_positions_start()
            q[s:s + 7] = qk[s:s + 7]
            q[h.q_indices(plant)] = qk[h.q_indices(plant)]
        plant.SetPositions(pc, q)
        self._x_des = np.zeros(24)
        self._x_des[:12] = joint_targets(np.zeros(12), scene.pd)
        self._ports = [plant.get_desired_state_input_port(h.model).FixValue(pc, self._x_des)
                       for h in self.handles]
        self._plant, self._pc, self._pd = plant, pc, scene.pd
        self._t, self._dt = 0.0, 0.02
        self.sim.Initialize()

    def step(self, actions: np.ndarray) -> None:
        for port, a in zip(self._ports, actions):
            self._x_des[:12] = joint_targets(a, self._pd)
            port.GetMutableData().set_value(self._x_des)
        self._t += self._dt
        self.sim.AdvanceTo(self._t)
        self._plant.GetPositionsAndVelocities(self._pc)


def timed(worlds, robots: int, steps: int, amplitude: float, seed: int) -> float:
    """Wall seconds of `steps` control steps of every world, the actions drawn per robot."""
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        actions = rng.uniform(-amplitude, amplitude, size=(robots, 12))
        k = 0
        for w in worlds:
            n = len(w.handles)
            w.step(actions[k:k + n])
            k += n
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=16)
    ap.add_argument("--amplitudes", default="0,0.3,0.6,1.0")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--pool", type=int, default=32)
    args = ap.parse_args(argv)
    scene = SceneConfig()
    print(f"{args.robots} A1s, flat tile, pool {args.pool} boxes, physics dt "
          f"{scene.physics.time_step} s, {args.steps} control steps per repeat, median of 3")
    print(" amplitude  one plant [steps/s]  separate [steps/s]  one / separate")
    for amplitude in (float(a) for a in args.amplitudes.split(",")):
        # Fresh worlds per amplitude: the robots start standing every time.
        shared = [World(args.robots, args.pool, scene)]
        separate = [World(1, args.pool, scene) for _ in range(args.robots)]
        timed(shared, args.robots, 50, amplitude, 0)
        timed(separate, args.robots, 50, amplitude, 0)
        one, sep = [], []
        for r in range(3):
            one.append(timed(shared, args.robots, args.steps, amplitude, r + 1))
            sep.append(timed(separate, args.robots, args.steps, amplitude, r + 1))
        a = args.robots * args.steps / np.median(one)
        b = args.robots * args.steps / np.median(sep)
        print(f" {amplitude:9.2f}  {a:19.0f}  {b:18.0f}  {a / b:14.2f}")


if __name__ == "__main__":
    main()
