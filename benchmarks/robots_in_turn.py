"""What one robot's physics step costs when a process steps many robots in turn.

    python benchmarks/robots_in_turn.py [--actions random|zero] [--rounds 24] [--chunk 20]

env_speed.py's per-core goal compares a batch of envs with one bare plant: one A1 on its tile,
stepped on its own. Here the env's own worlds (EnvWorld, the robots placed, randomized and reset
by LeepsEnv, settled for 30 steps, then stepped directly: no observation, reward or contact
work, no contact-force or state reads, and no resets, so a robot that falls stays down) and bare
plants are stepped in chunks of --chunk policy steps, all in this process, with the bare plant
on Boxes (the goal's reference) timed before and after every other chunk (bare, v1, bare, v2,
..., bare; the variants' order reversed every round). Printed per robot step, and as the ratio
to the mean of the two reference chunks around it. Variants: the bare plant on Convex hulls
(what the worlds' pools hold); 1, 4 and 16 one-robot worlds; two 8-robot worlds (16 envs, the
default), with and without domain randomization and reset noise, and with every robot given the
same actions, and (random actions only) with only 0, 1 or 4 robots of each world moving, the
rest given zero actions (a world's contact problem is one SAP solve: what does one moving robot
cost the others?); 16 bare plants in turn.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform

REPO = Path(__file__).resolve().parents[1]
for path in (REPO, REPO / "benchmarks"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

from env_speed import BarePlant, timed  # noqa: E402
from leeps_drake.env import CurriculumConfig, EnvConfig, LeepsEnv  # noqa: E402
from leeps_drake.env_config import RandomizationConfig  # noqa: E402
from leeps_drake.env_instance import box_hull  # noqa: E402
from leeps_drake.terrain import drake_geometry  # noqa: E402

REFERENCE = "bare plant (Boxes)"
NO_RANDOMIZATION = RandomizationConfig(added_mass=[0.0, 0.0], motor_strength=[1.0, 1.0],
                                       friction=[1.0, 1.0], latency_steps=[0, 0], xy_noise=0.0,
                                       yaw_noise=0.0, joint_noise=0.0)


def hull_bare_plant(config: EnvConfig, amplitude: float) -> BarePlant:
    """The bare plant with its tile's boxes registered as Convex hulls (the floor stays a Box)."""
    register = drake_geometry._register

    def as_hull(plant, body, X_BG, shape, name, friction, rgba):
        if isinstance(shape, Box) and "floor" not in name:
            size = np.array([shape.width(), shape.depth(), shape.height()])
            shape = box_hull(X_BG.translation(), size, X_BG.rotation().matrix())
            X_BG = RigidTransform()
        return register(plant, body, X_BG, shape, name, friction, rgba)
    drake_geometry._register = as_hull
    try:
        return BarePlant(config, "flat", amplitude=amplitude)
    finally:
        drake_geometry._register = register


def world_stepper(config: EnvConfig, amplitude: float, rng, same_actions: bool = False,
                  moving: int | None = None):
    """(step, robots): the env's worlds built, reset and settled by LeepsEnv, then stepped
    directly (EnvWorld.step) with fresh uniform actions. moving: only the first `moving` robots
    of each world get them (in the settling steps too), the rest zero actions (standing)."""
    env = LeepsEnv(config)
    env.reset()
    still = (np.zeros(config.num_envs, bool) if moving is None
             else np.concatenate([np.arange(w.num_robots) >= moving for w in env.worlds]))
    for _ in range(30):
        a = rng.uniform(-amplitude, amplitude, (config.num_envs, 12))
        a[still] = 0.0
        env.step(a)
    worlds = env.worlds

    def step():
        a = rng.uniform(-amplitude, amplitude, 12)
        for w in worlds:
            actions = (np.tile(a, (w.num_robots, 1)) if same_actions
                       else rng.uniform(-amplitude, amplitude, (w.num_robots, 12)))
            if moving is not None:
                actions[moving:] = 0.0
            w.step(actions, config.control_dt)
    return step, config.num_envs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--actions", choices=["random", "zero"], default="random")
    ap.add_argument("--rounds", type=int, default=24)
    ap.add_argument("--chunk", type=int, default=20)
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.chunk < 1:
        raise SystemExit("robots_in_turn.py: error: --rounds and --chunk must be >= 1")
    amp = 1.0 if args.actions == "random" else 0.0
    base = EnvConfig(curriculum=CurriculumConfig(kinds=["flat"]))
    rng = np.random.default_rng(0)
    plants = [BarePlant(base, "flat", seed=k, amplitude=amp) for k in range(16)]
    ref_step = BarePlant(base, "flat", amplitude=amp).step
    variants = {
        "bare plant (Convex hulls)": (hull_bare_plant(base, amp).step, 1),
        "16 bare plants in turn": (lambda: [p.step() for p in plants], 16),
    }
    for m in (1, 4, 16):
        variants[f"{m} one-robot world(s)"] = world_stepper(
            dataclasses.replace(base, num_envs=m, robots_per_world=1), amp, rng)
    sixteen = dataclasses.replace(base, num_envs=16)
    variants["2 eight-robot worlds"] = world_stepper(sixteen, amp, rng)
    variants["2 eight-robot worlds, no DR"] = world_stepper(
        dataclasses.replace(sixteen, randomization=NO_RANDOMIZATION), amp, rng)
    variants["2 eight-robot worlds, no DR, same actions"] = world_stepper(
        dataclasses.replace(sixteen, randomization=NO_RANDOMIZATION), amp, rng,
        same_actions=True)
    if args.actions == "random":
        # A world's contact problem is solved as one: what does one moving robot cost the rest?
        for m in (0, 1, 4):
            variants[f"2 eight-robot worlds, {m} of 8 moving"] = world_stepper(
                sixteen, amp, rng, moving=m)
    names = list(variants)
    for step, _ in [(ref_step, 1)] + list(variants.values()):
        timed(step, args.chunk)

    def chunk_time(step, robots) -> float:
        return timed(step, args.chunk) / (args.chunk * robots)
    ref, per_robot, ratio = [], {k: [] for k in names}, {k: [] for k in names}
    for r in range(args.rounds):
        # The reference before and after every variant: bare, v1, bare, v2, ..., bare.
        before = chunk_time(ref_step, 1)
        ref.append(before)
        for k in (names if r % 2 == 0 else names[::-1]):
            t = chunk_time(*variants[k])
            after = chunk_time(ref_step, 1)
            per_robot[k].append(t)
            ratio[k].append(t / (0.5 * (before + after)))
            ref.append(after)
            before = after
    print(f"flat, {args.actions} actions, {args.rounds} rounds of {args.chunk} policy steps; "
          f"per robot step, median; ratio to the bare plant (Boxes) timed just before and after "
          f"it: median (IQR)")
    print(f"  {REFERENCE:42s} {np.median(ref) * 1e6:7.0f} us")
    for k in names:
        q = np.percentile(ratio[k], [25, 50, 75])
        print(f"  {k:42s} {np.median(per_robot[k]) * 1e6:7.0f} us  {q[1]:.2f} "
              f"({q[0]:.2f}-{q[2]:.2f})")


if __name__ == "__main__":
    main()
