"""Physics cost per robot-step of N robots in other world layouts: as LeepsEnv holds them (worlds of
up to --robots-per-world robots, each on its own tile) against robots that take turns in a few
A1s standing on a few tiles (the lead in benchmarks/results/robots_in_turn.txt, 2026-12-25).

    python benchmarks/world_layouts.py [--robots 28] [--kind rough] [--layouts 1x4 1x7 2x7]
        [--rounds 16]

"own": the N robots split into EnvWorlds of at most R as LeepsEnv splits them (np.array_split:
28 at R = 10 is 10, 9, 9), each robot on a tile of its own, stepped as LeepsEnv steps them
(actions, the generalized contact forces of the last physics step, that step; no ContactResults
reads).
"WxS": W EnvWorlds of S A1s on S tiles of their own; the N robots' states are split into
ceil(N / (W S)) groups per world, and each group in turn is written into its world's A1s
(SetPositionsAndVelocities), stepped as above and read back, with every A1's 12 PD gains
written before its turn (what a per-robot motor strength would cost: gains are the model's in
pydrake 1.51; the PdControllerGains built beforehand, as a per-episode draw would build them
once an episode). Robots of different groups share the tiles: that layout needs robots grouped by
terrain cell (kind and level), which leeps_drake does not do; this measures what it could buy.
Every robot: random actions U(-1, 1), back at its tile's start when its base drops below 0.2 m
or after 400 steps, or when its world's solve fails (counted, printed). Rounds of 10 steps of
every layout in turn (reversed every other round); printed: the median microseconds per
robot-step and the quartiles over rounds of own's time over the layout's. One process: run it
with training paused.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pydrake.multibody.tree import PdControllerGains

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from env_speed import timed  # noqa: E402 (benchmarks/, this script's folder)
from leeps_drake.config import TERRAIN_KINDS  # noqa: E402
from leeps_drake.env import EnvConfig  # noqa: E402
from leeps_drake.env_instance import EnvWorld, standing_q  # noqa: E402
from leeps_drake.malloc import reexec_with  # noqa: E402
from leeps_drake.terrain.generators import make_tile  # noqa: E402


class Layout:
    """EnvWorlds of sizes[w] A1s, each A1 on its own tile, taking `groups` robot states in turn
    (groups 1: the robots are the A1s, as in LeepsEnv)."""

    def __init__(self, config: EnvConfig, tiles, sizes, groups: int, seed: int):
        self.scene, self.groups = config.scene, groups
        self.rng = np.random.default_rng(seed)
        pool = max(t.num_boxes for t in tiles)
        self.worlds, self.tiles = [], []
        for w, size in enumerate(sizes):
            world = EnvWorld(config.scene, [pool] * size)
            first = sum(sizes[:w])
            mine = [tiles[(first + s) % len(tiles)] for s in range(size)]
            for s, tile in enumerate(mine):
                world.set_tile(s, tile)
                world.set_state(s, self._start(tile), np.zeros(18))
            self.worlds.append(world)
            self.tiles.append(mine)
        self.states = [np.tile(np.array(w.plant.GetPositionsAndVelocities(w.plant_context)),
                               (groups, 1)) for w in self.worlds]
        self.since = [np.zeros((groups, size), dtype=int) for size in sizes]
        self.qv = [np.zeros((size, 37)) for size in sizes]
        self.tau = [np.zeros((size, 18)) for size in sizes]
        self.failures = 0
        kp, kd = config.scene.pd.kp, config.scene.pd.kd
        self.gains = [[PdControllerGains(p=kp * s, d=kd * s) for _ in range(12)]
                      for s in (0.95, 1.05)]
        self.turn = 0
        self.num_robots = sum(sizes) * groups

    def _start(self, tile) -> np.ndarray:
        x, y, z, yaw = tile.start_xyz_yaw
        return standing_q([x, y, z + self.scene.spawn_height], yaw)

    def step(self) -> None:
        for w, world in enumerate(self.worlds):
            pl, pc = world.plant, world.plant_context
            for g in range(self.groups):
                if self.groups > 1:
                    pl.SetPositionsAndVelocities(pc, self.states[w][g])
                    self.turn ^= 1
                    for h in world.handles:
                        for a, gain in zip(h.actuators, self.gains[self.turn]):
                            a.set_controller_gains(gain)
                qv, since = self.qv[w], self.since[w][g]
                ok = (world.begin_step(self.rng.uniform(-1.0, 1.0, (len(qv), 12)), 0.02)
                      and world.generalized_contact_forces(self.tau[w]) and world.finish_step())
                world.read_state(qv)
                since += 1
                if not ok:  # every robot of the world back at its start
                    self.failures += 1
                    since[:] = 400
                for s in np.flatnonzero((qv[:, 6] < 0.2) | (since >= 400)):
                    world.set_state(s, self._start(self.tiles[w][s]), np.zeros(18))
                    since[s] = 0
                if self.groups > 1:
                    self.states[w][g] = pl.GetPositionsAndVelocities(pc)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=28, help="N (a teacher worker's 28 envs)")
    ap.add_argument("--kind", default="rough")
    ap.add_argument("--difficulty", type=float, default=0.4)
    ap.add_argument("--robots-per-world", type=int, default=None,
                    help="R of 'own' (default: EnvConfig's)")
    ap.add_argument("--layouts", nargs="+", default=["1x4", "1x7", "2x7"],
                    help="WxS: W worlds of S A1s")
    ap.add_argument("--rounds", type=int, default=16)
    args = ap.parse_args()
    if args.kind not in TERRAIN_KINDS:
        ap.error(f"unknown terrain kind '{args.kind}' (known: {', '.join(TERRAIN_KINDS)})")
    specs = [s.split("x") for s in args.layouts]
    if not all(len(s) == 2 and all(x.isdigit() and int(x) >= 1 for x in s) for s in specs):
        ap.error(f"--layouts takes WxS pairs of whole numbers >= 1 such as 1x4, got "
                 f"{' '.join(args.layouts)}")
    specs = [(int(w), int(s)) for w, s in specs]
    if args.robots < 1 or args.rounds < 1:
        ap.error("--robots and --rounds must be >= 1")
    if args.robots_per_world is not None and args.robots_per_world < 1:
        ap.error("--robots-per-world must be >= 1")
    if not 0.0 <= args.difficulty <= 1.0:
        ap.error(f"--difficulty must lie in [0, 1], got {args.difficulty}")
    reexec_with("auto")
    config = EnvConfig()
    R = args.robots_per_world or config.robots_per_world
    rng = np.random.default_rng(0)
    tiles = [make_tile(args.kind, args.difficulty, rng) for _ in range(args.robots)]
    n = args.robots
    own = [len(p) for p in np.array_split(np.arange(n), -(-n // R))]  # as LeepsEnv splits
    layouts = {f"own ({', '.join(map(str, own))})": Layout(config, tiles, own, 1, 1)}
    for w, s in specs:
        g = -(-n // (w * s))
        layouts[f"{w}x{s}, {g} groups"] = Layout(config, tiles, [s] * w, g, 2 + w + s)
    print(f"{n} robots, {args.kind} d = {args.difficulty}, random actions, {args.rounds} rounds "
          f"of 10 steps; per robot-step, median; own / it: quartiles over rounds")
    for lay in layouts.values():
        for _ in range(30):
            lay.step()
    seconds = {k: [] for k in layouts}
    for r in range(args.rounds):
        for k in (list(layouts) if r % 2 == 0 else list(layouts)[::-1]):
            seconds[k].append(timed(layouts[k].step, 10) / (10 * layouts[k].num_robots))
    own_s = np.array(next(iter(seconds.values())))
    for k, v in seconds.items():
        q = np.percentile(own_s / np.array(v), [25, 50, 75])
        print(f"  {k:22s} {1e6 * np.median(v):6.0f} us   own / it {q[1]:.2f} "
              f"(IQR {q[0]:.2f}-{q[2]:.2f}); solver failures {layouts[k].failures}")


if __name__ == "__main__":
    main()
