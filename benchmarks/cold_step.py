"""What a Drake physics step costs after other work: the per-core goal's hot loop against the env.

    python benchmarks/cold_step.py [--rounds 3] [--steps 300]

env_speed.py's per-core goal compares the env with one bare plant stepped back to back. Here one
world of one A1 (an EnvWorld on a flat tile, zero actions: it stands, so every step solves the
same contact problem) is stepped once after each of several kinds of other work, and only that
step is timed (the median over --steps): nothing between steps (the hot loop), a 1 ms sleep,
numpy summing 8 MB, a 2000-iteration Python loop, one step of 16 flat envs under random actions
(LeepsEnv: its own worlds, observations and rewards). Then the env's own worlds: their physics
per env-step inside LeepsEnv.step (timing["physics"]) against the same worlds stepped back to
back from the states the env left (begin_step, the contact solve, finish_step, nothing else).
Run with the trainings paused: the figures are this core's caches and clock, not the code.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from leeps_drake.env import CurriculumConfig, EnvConfig, LeepsEnv  # noqa: E402
from leeps_drake.env_instance import EnvWorld  # noqa: E402
from leeps_drake.terrain.generators import make_tile  # noqa: E402


class StandingWorld:
    """One A1 standing on a flat tile in an EnvWorld, stepped as LeepsEnv steps its worlds."""

    def __init__(self, config: EnvConfig):
        tile = make_tile("flat", 0.0, np.random.default_rng(2))
        self.world = w = EnvWorld(config.scene, [tile.num_boxes])
        w.set_tile(0, tile)
        x, y, z, yaw = tile.start_xyz_yaw
        w.set_state(0, w.robot(0).standing_state([x, y, z + config.scene.spawn_height], yaw),
                    np.zeros(18))
        self._a, self._tau, self._dt = np.zeros((1, 12)), np.zeros((1, 18)), config.control_dt

    def step(self) -> None:
        step_world(self.world, self._a, self._tau, self._dt)


def step_world(world, actions, tau, dt) -> None:
    world.begin_step(actions, dt)
    world.generalized_contact_forces(tau)
    world.finish_step()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=300, help="timed steps per line and round")
    args = ap.parse_args(argv)
    cfg = EnvConfig(curriculum=CurriculumConfig(kinds=["flat"]), num_envs=16)
    env = LeepsEnv(cfg)
    env.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (16, 12)).astype(np.float32)
    one = StandingWorld(cfg)
    big = np.random.default_rng(1).random(1 << 20)  # 8 MB

    def py_loop():
        s = 0
        for i in range(2000):
            s += i * i

    before = {"nothing (hot loop)": lambda: None, "a 1 ms sleep": lambda: time.sleep(0.001),
              "numpy summing 8 MB": big.sum, "a 2000-iteration Python loop": py_loop,
              "a step of 16 envs": lambda: env.step(actions)}
    for _ in range(50):
        one.step()
        env.step(actions)
    print(f"one standing A1 in its EnvWorld: its step's time [us] (median of {args.steps}) "
          f"right after ...; {args.rounds} rounds")
    table = {k: [] for k in before}
    for _ in range(args.rounds):
        for name, work in before.items():
            times = []
            for _ in range(args.steps):
                work()
                t0 = time.perf_counter()
                one.step()
                times.append(time.perf_counter() - t0)
            table[name].append(np.median(times) * 1e6)
    hot = np.median(table["nothing (hot loop)"])
    for name, ts in table.items():
        print(f"  {name:30s} {' '.join(f'{t:6.0f}' for t in ts)}   x{np.median(ts) / hot:.2f}")
    # The env's worlds: inside env.step, and back to back from the states it left.
    taus = [np.zeros((w.num_robots, 18)) for w in env.worlds]
    acts = [np.zeros((w.num_robots, 12)) for w in env.worlds]
    inside, alone = [], []
    for _ in range(args.rounds):
        p0 = env.timing["physics"]
        for _ in range(args.steps // 10):
            env.step(rng.uniform(-1, 1, (16, 12)).astype(np.float32))
        inside.append((env.timing["physics"] - p0) / (args.steps // 10) / env.num_envs)
        for w, span in enumerate(env._spans):
            acts[w][:] = env._action_buf[span, 0]  # the last actions, held
        t0 = time.perf_counter()
        for _ in range(args.steps // 10):
            for world, a, tau in zip(env.worlds, acts, taus):
                step_world(world, a, tau, cfg.control_dt)
        alone.append((time.perf_counter() - t0) / (args.steps // 10) / env.num_envs)
    ratio = np.median(inside) / np.median(alone)
    print(f"16 envs' worlds ({len(env.worlds)}), physics per env-step [us]: inside env.step "
          f"{' '.join(f'{t * 1e6:.0f}' for t in inside)}; stepped back to back "
          f"{' '.join(f'{t * 1e6:.0f}' for t in alone)}  (x{ratio:.2f})")


if __name__ == "__main__":
    main()
