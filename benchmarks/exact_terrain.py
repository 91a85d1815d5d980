"""What exact (Box) terrain would cost a 10-robot world: the two ways around ChangeShape.

    python benchmarks/exact_terrain.py [--steps 150]

The env pours tiles as Convex hulls because SceneGraph.ChangeShape ignores a new pose (Drake
1.51), and Convex contact is inexact near hull ends (benchmarks/hull_contact.py). Boxes are exact,
but a Box cannot be moved once registered. Two ways to still have them, each timed here on 10
A1s (SAP, dt 0.02, random joint targets of amplitude 0.3, robot-steps/s):

* static terrain, legged_gym's way (every tile built once, robots sent to theirs): the world's
  own ground plus N extra anchored Boxes away from the robots;
* a pool of Boxes on free bodies that are locked in place (SetFreeBodyPose, then Joint.Lock),
  16 per robot, against the env's pool of 16 anchored Convex hulls per robot.

Pause a training run first (kill -STOP).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, ProximityProperties
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from leeps_drake.config import SceneConfig  # noqa: E402
from leeps_drake.env_instance import PARK_Z, box_hull  # noqa: E402
from leeps_drake.robot import add_a1, standing_positions  # noqa: E402
from leeps_drake.systems.pd_controller import joint_targets  # noqa: E402
from leeps_drake.terrain.heightmap import FLOOR_Z  # noqa: E402

ROBOTS, POOL, SPACING = 10, 16, 8.0


def world(terrain: str, extra: int = 0):
    """(simulator, desired-state ports, pd config) of ROBOTS A1s on 8 m grounds; terrain:
    "static" (Box grounds + `extra` anchored Boxes elsewhere), "hull" (each robot's pool of POOL
    anchored Convex hulls, the ground first) or "locked" (its pool as Boxes on locked bodies)."""
    sc = SceneConfig()
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=sc.physics.time_step, discrete_contact_approximation="sap",
        sap_near_rigid_threshold=sc.physics.sap_near_rigid_threshold), builder)
    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(1.0, 1.0), properties=props)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0, 0, FLOOR_Z - 0.5]),
                                    Box(400, 400, 1.0), "floor", props)
    pool_model = plant.AddModelInstance("terrain_pool")
    handles, locked = [], []
    for k in range(ROBOTS):
        handles.append(add_a1(plant, kp=sc.pd.kp, kd=sc.pd.kd, model_name=f"a1_{k}"))
        ground = (np.array([3.0, SPACING * k, -0.5]), np.array([8.2, 2.4, 1.0]))
        if terrain == "static":
            plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(ground[0]),
                                            Box(*ground[1]), f"ground{k}", props)
            continue
        for j in range(POOL):
            c, s = ground if j == 0 else (
                np.array([0.1 * j, SPACING * k, PARK_Z]), np.full(3, 0.01))
            if terrain == "hull":
                plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(),
                                                box_hull(c, s, np.eye(3)), f"t{k}_{j}", props)
            else:
                body = plant.AddRigidBody(f"t{k}_{j}", pool_model, SpatialInertia(
                    1.0, np.zeros(3), UnitInertia.SolidBox(1.0, 1.0, 1.0)))
                plant.RegisterCollisionGeometry(body, RigidTransform(), Box(*s), f"t{k}_{j}",
                                                props)
                locked.append((body, RigidTransform(c)))
    rng = np.random.default_rng(0)
    for i in range(extra):  # a field of boxes away from the robots
        c = [rng.uniform(20, 200), rng.uniform(-2, 80), rng.uniform(-0.8, -0.2)]
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(c),
                                        Box(*rng.uniform(0.2, 1.0, 3)), f"x{i}", props)
    plant.Finalize()
    sim = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(pool_model)]
    for (body, X), joint in zip(locked, joints):
        plant.SetFreeBodyPose(context, body, X)
        joint.Lock(context)
    q = plant.GetPositions(context).copy()
    for k, h in enumerate(handles):
        qk = standing_positions(plant, h, [0.0, SPACING * k, 0.3], 0.0)
        s0 = h.base_body.floating_positions_start()
        q[s0:s0 + 7] = qk[s0:s0 + 7]
        q[h.q_indices(plant)] = qk[h.q_indices(plant)]
    plant.SetPositions(context, q)
    ports = [plant.get_desired_state_input_port(h.model).FixValue(context, np.zeros(24))
             for h in handles]
    sim.Initialize()
    return sim, ports, sc.pd


def rate(terrain: str, extra: int, steps: int, amplitude: float = 0.3) -> float:
    sim, ports, pd = world(terrain, extra)
    rng, t, x = np.random.default_rng(1), 0.0, np.zeros(24)
    for i in range(steps + 30):
        if i == 30:
            t0 = time.perf_counter()
        for port in ports:
            x[:12] = joint_targets(rng.uniform(-amplitude, amplitude, 12), pd)
            port.GetMutableData().set_value(x)
        t += 0.02
        sim.AdvanceTo(t)
    return ROBOTS * steps / (time.perf_counter() - t0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=150)
    args = ap.parse_args(argv)
    if args.steps < 1:
        raise SystemExit("exact_terrain.py: error: --steps must be >= 1")
    print(f"{ROBOTS} A1s, random targets (amplitude 0.3), {args.steps} steps; robot-steps/s")
    base = rate("static", 0, args.steps)
    print(f"static Box grounds:                  {base:7.0f}")
    for n in (500, 2000, 5000):
        r = rate("static", n, args.steps)
        print(f"  + {n:4d} anchored Boxes elsewhere:   {r:7.0f}  ({r / base:.2f}x)", flush=True)
    hull = rate("hull", 0, args.steps)
    locked = rate("locked", 0, args.steps)
    print(f"pools of {POOL} anchored Convex hulls:   {hull:7.0f}")
    print(f"pools of {POOL} Boxes on locked bodies:  {locked:7.0f}  "
          f"({locked / hull:.2f}x the hulls)")


if __name__ == "__main__":
    main()
