"""Policy steps/s of the training env against the bare plant, per core and on 2 processes; RSS
per env.

    python benchmarks/env_speed.py [--quick] [--envs 16 64] [--kind flat] [--actions zero]
        [--depth] [--robots-per-world N] [--malloc auto|tcmalloc|system] [--rounds 40]
        [--chunk 20]

Goals (issue 4): env >= 0.85x the bare plant per core; >= 1.8x one bare plant on 2 processes,
beside the machine's own 2-core scaling on a busy loop; <= 20 MB per env.

"env" = LeepsEnv with N envs (every observation group of the teacher and every reward term of
nonzero weight computed, contact estimates, auto-resets and new tiles; random actions U(-1, 1)
or, with --actions zero, standing). Depth frames are off unless --depth (the teacher reads
none; the student's env renders them at depth.update_rate).
"bare" = one MultibodyPlant with the A1 (built-in PD, same gains), the same tile
(terrain.drake_geometry.add_tile_geometry), the same physics time step and plant settings as the
env's worlds (scene.plant_config without sampled output ports,
scene.point_contact_scene_graph_config), stepped as the worlds step: the plant's discrete
update applied by hand (EnvWorld._advance), its desired-state port rewritten each control
period with the targets of a fresh random action. "reset as the env resets" = the same plant
put back at its standing start at rest when a control period ends an episode by the env's rule
(roll or pitch past TerminationConfig's limits, the base below min_base_height over the ground
or below min_base_z, the trunk box's lowest corner within 5 mm of the ground as a geometric
stand-in for trunk contact, or the 8 s time-out; no start noise or randomization): under
random actions the plain bare plant leaves its tile within seconds and lies on the pit floor,
which is cheaper to simulate than robots put back on their start; it is the per-core goal's
like-for-like reference.
Beside them, in the same rounds: a second bare plant (another seed: the method's own spread), n
bare plants in turn (Drake's own cost of n worlds in one process), the bare plant stepped by
Simulator.AdvanceTo (as a Drake user steps it) and on its tile's overlapping pieces fused back
into one box each (what the cut ground costs).

"interleaved, 1 process": a fresh process holds only these and steps them in turn, in chunks
of --chunk env steps and as many robot-steps of each plant (a one-robot plant takes --chunk x
n steps: every chunk lasts about as long), in reversed order every other round, for --rounds
rounds. Printed: quartiles over rounds of each ratio taken round by round, and the ratio of the
totals (all rounds' robot-steps over all their time: the median of per-round ratios leaves out
the rounds in which every env resets at once). The env's step is split into physics (its
worlds' steps and contact solves, state reads: LeepsEnv.timing["physics"]) and the rest
(contact estimates and ContactResults reads, observations, rewards, resets), each per env-step
over the reference's step.
"interleaved, 2 processes": two fresh worker processes with n/2 envs each start each chunk
together (the slower one's time counts); this process times the bare plant and the reset plant
while both wait, over as many robot-steps as one process's chunk; in each round the children
also run a busy loop, one alone and then both together: the machine's 2-core scaling in the
same seconds (2 x alone time / together time).
RSS: a fresh process builds n envs over every terrain kind (the course too; pools are sized per
kind, so these are the largest), levels drawn from all ten, steps them for 450 policy steps on
random actions (episodes end and tiles change), and reports RSS after imports, the increase per
env and the whole process per env; and the same for n/2 envs in another fresh process, so that
the increase from n/2 to n envs gives the margin per env apart from the process's fixed costs
(with depth frames ~96 MB at the first frame: Mesa's llvmpipe, 54.5 MB of it libLLVM's pages).
--quick runs tiny counts as a smoke check; its figures mean nothing.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import multiprocessing as mp
import queue
import re
import time

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from leeps_drake.config import TERRAIN_KINDS
from leeps_drake.env import CurriculumConfig, EnvConfig, LeepsEnv
from leeps_drake.malloc import MALLOCS, reexec_with
from leeps_drake.malloc import describe as describe_malloc
from leeps_drake.robot import TRUNK_SIZE, add_a1, standing_positions
from leeps_drake.scene import plant_config, point_contact_scene_graph_config
from leeps_drake.systems.pd_controller import joint_targets
from leeps_drake.terrain.drake_geometry import add_tile_geometry
from leeps_drake.terrain.generators import make_tile
from leeps_drake.terrain.layout import merge_coplanar, stack


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        return int(re.search(r"VmRSS:\s+(\d+)", f.read()).group(1)) / 1024.0


class BarePlant:
    """The A1 and the tile in a bare MultibodyPlant diagram, stepped one control period at a
    time with fresh random joint targets."""

    def __init__(self, config: EnvConfig, kind: str, seed: int = 0, amplitude: float = 1.0,
                 uncut: bool = False, by_hand: bool = False, resets: bool = False):
        sc = config.scene
        tile = make_tile(kind, 0.0, np.random.default_rng(seed))
        if uncut:  # the tile's overlapping pieces fused back (layout.MAX_PIECE)
            c, s, R = stack(merge_coplanar(list(zip(tile.box_centers, tile.box_sizes,
                                                    tile.box_rotations))))
            tile = dataclasses.replace(tile, box_centers=c, box_sizes=s, box_rotations=R)
        self.num_boxes = tile.num_boxes
        builder = DiagramBuilder()
        # The env's worlds' plant settings: no sampled output ports (it reads none).
        plant, scene_graph = AddMultibodyPlant(plant_config(sc.physics, sampled_outputs=False),
                                               builder)
        scene_graph.set_config(point_contact_scene_graph_config())  # as the worlds' too
        h = add_a1(plant, kp=sc.pd.kp, kd=sc.pd.kd)
        add_tile_geometry(plant, tile, friction=sc.physics.friction)
        plant.Finalize()
        self.diagram = builder.Build()
        self.sim = Simulator(self.diagram)
        self.ctx = self.sim.get_mutable_context()
        self._next = self.diagram.AllocateDiscreteVariables()
        self._h, self._steps = sc.physics.time_step, 0
        self._advance = self._step_by_hand if by_hand else self._step
        self.step = self._step_and_reset if resets else self._advance
        self._plant, self._pc = plant, plant.GetMyMutableContextFromRoot(self.ctx)
        x, y, z, yaw = tile.start_xyz_yaw
        self._q0 = standing_positions(plant, h, [x, y, z + sc.spawn_height], yaw)
        plant.SetPositions(self._pc, self._q0)
        self._tile, self._termination = tile, config.termination
        self._heights, self._trunk = tile.height.tolist(), TRUNK_SIZE.tolist()
        self._episode_steps = int(round(config.episode_length / config.control_dt))
        self._since_reset, self.episodes = 0, 0
        self._x_des = np.zeros(24)
        self._x_des[:12] = joint_targets(np.zeros(12), sc.pd)
        self._port = plant.get_desired_state_input_port(h.model).FixValue(self._pc,
                                                                          self._x_des)
        self._pd, self._dt = sc.pd, config.control_dt
        self._rng = np.random.default_rng(seed)
        self._amplitude = amplitude
        self.sim.Initialize()

    def _targets(self) -> None:
        a = self._amplitude
        self._x_des[:12] = joint_targets(self._rng.uniform(-a, a, 12), self._pd)
        self._port.GetMutableData().set_value(self._x_des)

    def _step(self) -> None:
        self._targets()
        self.sim.AdvanceTo(self.ctx.get_time() + self._dt)

    def _step_and_reset(self) -> None:
        """One control period; then, as the env ends an episode (LeepsEnv._evaluate), the robot
        back to its standing start at rest if it fell (roll or pitch past the env's limits,
        the base lower than its min_base_height over the ground under it or than min_base_z,
        or the trunk box's
        lowest corner within 5 mm of that ground: a geometric stand-in for the env's
        trunk-contact end) or its episode timed out."""
        self._advance()
        self._since_reset += 1
        # In Python floats, so that the reference's own check costs a few us (numpy's scalar
        # calls and sample_maps took ~45 us, a tenth of a step).
        w, x, y, z, px, py, pz = self._plant.GetPositions(self._pc)[0:7].tolist()
        scale = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w * scale, x * scale, y * scale, z * scale
        r20, r21, r22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
        g = self._tile.grid  # the nearest cell, clamped to the grid (scan_dots.map_index)
        i = min(max(round((px - g.x0) / g.resolution), 0), g.nx - 1)
        j = min(max(round((py - g.y0) / g.resolution), 0), g.ny - 1)
        ground = self._heights[i][j]
        lowest = pz - 0.5 * (abs(r20) * self._trunk[0] + abs(r21) * self._trunk[1]
                             + abs(r22) * self._trunk[2])
        tc = self._termination
        if (abs(math.atan2(r21, r22)) > tc.max_roll
                or abs(math.asin(min(max(-r20, -1.0), 1.0))) > tc.max_pitch
                or pz - ground < tc.min_base_height or pz < tc.min_base_z
                or lowest - ground < 0.005
                or self._since_reset >= self._episode_steps):
            episodes = self.episodes + 1
            self.restart()
            self.episodes = episodes

    def restart(self) -> None:
        """Back to the standing start at rest with the episode counters zeroed (after the
        warm-up, so that the first timed episode is a whole one)."""
        self._plant.SetPositions(self._pc, self._q0)
        self._plant.SetVelocities(self._pc, np.zeros(self._plant.num_velocities()))
        self._since_reset, self.episodes = 0, 0

    def _step_by_hand(self) -> None:
        self._targets()
        for _ in range(int(round(self._dt / self._h))):  # as EnvWorld._advance steps
            self.diagram.CalcForcedDiscreteVariableUpdate(self.ctx, self._next)
            self.ctx.SetDiscreteState(self._next)
            self._steps += 1
            self.ctx.SetTime(self._steps * self._h)


def timed(step, steps: int) -> float:
    """Wall seconds of `steps` calls of step()."""
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return time.perf_counter() - t0


def env_stepper(env, num_envs: int, seed: int = 1, amplitude: float = 1.0):
    """step() of the env with fresh uniform actions; step.episodes[0] counts the episodes it
    ended."""
    rng = np.random.default_rng(seed)
    episodes = [0]

    def step():
        done = env.step(rng.uniform(-amplitude, amplitude, size=(num_envs, 12))
                        .astype(np.float32))[2]
        episodes[0] += int(np.count_nonzero(done))
    step.episodes = episodes
    return step


def _busy(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def busy_count(seconds: float) -> int:
    """Iterations of _busy that take about `seconds` here."""
    t0 = time.perf_counter()
    _busy(200_000)
    return int(200_000 * seconds / max(time.perf_counter() - t0, 1e-6))


TIMEOUT = 1800.0  # [s] for a child's result: a child that died would leave the parent waiting


def _get(out, what: str):
    try:
        return out.get(timeout=TIMEOUT)
    except queue.Empty:
        raise SystemExit(f"env_speed.py: error: no result from the {what} child in "
                         f"{TIMEOUT:.0f} s (did it fail?)") from None


def quartiles(x) -> np.ndarray:
    return np.percentile(x, [25, 50, 75])


def fmt(q: np.ndarray) -> str:
    return f"{q[1]:.2f} (IQR {q[0]:.2f}-{q[2]:.2f})"


def _interleaved_child(config: EnvConfig, kind: str, chunk: int, rounds: int, warmup: int,
                       amplitude: float, out) -> None:
    env = LeepsEnv(config)
    env.reset()
    n = config.num_envs
    plant = lambda seed, **kw: BarePlant(config, kind, seed=seed, amplitude=amplitude,  # noqa
                                         by_hand=kw.pop("by_hand", True), **kw)
    plants = [plant(k) for k in range(n)]
    reset = plant(2, resets=True)
    env_step = env_stepper(env, n, amplitude=amplitude)
    sim, uncut = plant(3, by_hand=False), plant(4, uncut=True)
    # The env next to the bare plant in either order and the reset plant next to the env; the
    # second bare plant three chunks away from the bare one, so that its spread is no smaller
    # than the env's would be from timing alone.
    steps = {"bare": (plant(0).step, 1), "env": (env_step, n), "reset": (reset.step, 1),
             "twin": (plant(1).step, 1), "bareN": (lambda: [p.step() for p in plants], n),
             "sim": (sim.step, 1), "uncut": (uncut.step, 1)}
    for step, _ in steps.values():
        timed(step, warmup)
    reset.restart()
    env_step.episodes[0] = 0
    # Every chunk the same robot-steps (chunk * n), so about the same wall time. (Equal step
    # counts gave the bare plant ~15 ms windows against the env's 0.3-1.1 s, which catch the
    # machine's interruptions less.)
    calls = {k: chunk * n // count for k, (_, count) in steps.items()}
    seconds = {k: [] for k in steps}
    physics = []  # [s] of the env's physics per round
    for r in range(rounds):
        for k in (list(steps) if r % 2 == 0 else list(steps)[::-1]):
            p0 = env.timing["physics"]
            seconds[k].append(timed(steps[k][0], calls[k]))
            if k == "env":
                physics.append(env.timing["physics"] - p0)
    out.put(({k: np.array(v) for k, v in seconds.items()}, np.array(physics), chunk * n,
             (n * rounds * chunk / max(env_step.episodes[0], 1),
              rounds * calls["reset"] / max(reset.episodes, 1), reset.num_boxes,
              uncut.num_boxes)))


def interleaved(ctx, config: EnvConfig, kind: str, chunk: int, rounds: int, warmup: int,
                amplitude: float) -> dict:
    """The 1-process lines (module docstring): per round, each one's seconds per robot-step;
    ratios of rates round by round (quartiles) and of the totals."""
    out = ctx.Queue()
    p = ctx.Process(target=_interleaved_child, args=(config, kind, chunk, rounds, warmup,
                                                     amplitude, out))
    p.start()
    seconds, physics, robot_steps, info = _get(out, "interleaved")
    p.join()
    per = {k: v / robot_steps for k, v in seconds.items()}  # [s] per robot-step, per round

    def ratio(ref, of):  # (quartiles over rounds of rate `of` / rate `ref`, of the totals)
        return quartiles(per[ref] / per[of]), float(per[ref].sum() / per[of].sum())
    phys = physics / robot_steps
    return {"ratio": ratio, "rate": {k: float(np.median(1.0 / v)) for k, v in per.items()},
            "split": {ref: (quartiles(phys / per[ref]), quartiles((per["env"] - phys) / per[ref]))
                      for ref in ("bare", "reset")},
            "info": info}


def _paired_chunk_child(config: EnvConfig, env_ids, chunk: int, rounds: int, warmup: int,
                        amplitude: float, busy: int, first: bool, go, out) -> None:
    env = LeepsEnv(config, env_ids=env_ids)
    env.reset()
    step = env_stepper(env, config.num_envs, seed=int(env_ids[0]) + 1, amplitude=amplitude)
    timed(step, warmup)
    for _ in range(rounds):
        go.wait()
        out.put(timed(step, chunk))
        go.wait()  # the busy loop in the first child alone
        if first:
            t0 = time.perf_counter()
            _busy(busy)
            out.put(time.perf_counter() - t0)
        go.wait()  # the busy loop in both
        t0 = time.perf_counter()
        _busy(busy)
        out.put(time.perf_counter() - t0)


def interleaved_two_process(ctx, config: EnvConfig, kind: str, chunk: int, rounds: int,
                            warmup: int, amplitude: float) -> dict:
    """The 2-process lines (module docstring). Call it before this process builds anything
    else."""
    half = config.num_envs // 2
    cfg = dataclasses.replace(config, num_envs=half)
    m = half * chunk  # a bare chunk as long as one child's: the robot-steps of its chunk
    bare = BarePlant(config, kind, amplitude=amplitude, by_hand=True)
    reset = BarePlant(config, kind, seed=2, amplitude=amplitude, by_hand=True, resets=True)
    t_bare = timed(bare.step, m) / m
    busy = busy_count(m * t_bare)  # a busy chunk about as long as a bare one
    go, out = ctx.Barrier(3, timeout=TIMEOUT), ctx.Queue()
    children = [ctx.Process(target=_paired_chunk_child, args=(
        cfg, np.arange(k * half, (k + 1) * half), chunk, rounds, warmup, amplitude, busy, k == 0,
        go, out)) for k in range(2)]
    for c in children:
        c.start()
    timed(bare.step, warmup)
    timed(reset.step, warmup)
    reset.restart()

    def envs() -> float:
        go.wait()
        wall = max(_get(out, "2-process"), _get(out, "2-process"))
        go.wait()
        alone = _get(out, "busy loop")
        go.wait()
        both = max(_get(out, "busy loop"), _get(out, "busy loop"))
        scaling.append(2.0 * alone / both)
        return 2 * half * chunk / wall
    e, b, b_reset, scaling = [], [], [], []
    for r in range(rounds):
        if r % 2 == 0:
            e.append(envs())
            b.append(m / timed(bare.step, m))
            b_reset.append(m / timed(reset.step, m))
        else:
            b_reset.append(m / timed(reset.step, m))
            b.append(m / timed(bare.step, m))
            e.append(envs())
    for c in children:
        c.join()
    e, b, b_reset = np.array(e), np.array(b), np.array(b_reset)
    total = lambda x: len(x) / np.sum(1.0 / x)  # noqa: E731  (equal work per round)
    return {"bare": quartiles(e / b), "bare_total": total(e) / total(b),
            "reset": quartiles(e / b_reset), "reset_total": total(e) / total(b_reset),
            "rates": (float(np.median(b)), float(np.median(b_reset)), float(np.median(e))),
            "busy": quartiles(scaling)}


def _rss_child(conn, config: EnvConfig, steps: int) -> None:
    before = rss_mb()
    env = LeepsEnv(config)
    env.reset()
    step = env_stepper(env, config.num_envs)
    timed(step, steps)
    conn.send((before, rss_mb(), step.episodes[0], max(i.pool_size for i in env.instances)))
    conn.close()


def rss(ctx, config: EnvConfig, steps: int) -> tuple:
    """(RSS after imports [MB], after building the envs and `steps` steps [MB], episodes
    ended, the largest pool) in a fresh process."""
    parent, child = ctx.Pipe()
    p = ctx.Process(target=_rss_child, args=(child, config, steps))
    p.start()
    result = parent.recv()
    p.join()
    return result


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny counts: a smoke check only")
    ap.add_argument("--kind", default="flat", help="terrain kind of every env and the bare plant")
    ap.add_argument("--envs", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--rounds", type=int, default=40, help="rounds of the interleaved lines")
    ap.add_argument("--chunk", type=int, default=20,
                    help="policy steps per chunk of the interleaved lines")
    ap.add_argument("--robots-per-world", type=int, default=None,
                    help="envs per Drake world (default: EnvConfig's)")
    ap.add_argument("--actions", choices=["random", "zero"], default="random",
                    help="random: U(-1, 1); zero: every robot stands, so the env and the bare "
                    "plants simulate the same states")
    ap.add_argument("--depth", action="store_true",
                    help="the env renders depth frames too (the student's observations)")
    ap.add_argument("--malloc", choices=MALLOCS, default="auto",
                    help="the allocator of this process and every one it starts "
                    "(leeps_drake/malloc.py; auto: tcmalloc if installed)")
    args = ap.parse_args()
    if args.rounds < 1 or args.chunk < 1:
        ap.error("--rounds and --chunk must be >= 1")
    if any(n < 2 or n % 2 for n in args.envs):
        ap.error("every --envs must be even and >= 2 (the 2-process lines split them in halves)")
    if args.kind not in TERRAIN_KINDS:
        ap.error(f"unknown terrain kind '{args.kind}' (known: {', '.join(TERRAIN_KINDS)})")
    reexec_with(args.malloc)  # the bare plants, the envs and the workers on one allocator
    rss_steps = 450
    if args.quick:
        args.envs, args.rounds, args.chunk, rss_steps = [2, 4], min(args.rounds, 4), 5, 20
    warmup = 50
    ctx = mp.get_context("spawn")
    base = EnvConfig(curriculum=CurriculumConfig(kinds=[args.kind]), depth_enabled=args.depth)
    if args.robots_per_world is not None:
        base = dataclasses.replace(base, robots_per_world=args.robots_per_world)
    amp = 1.0 if args.actions == "random" else 0.0
    print(f"terrain {args.kind}; physics time_step {base.scene.physics.time_step} s, policy "
          f"step {base.control_dt} s; {args.actions} actions; depth frames "
          f"{'on, ' + str(base.depth.update_rate) + ' Hz' if args.depth else 'off'}; up to "
          f"{base.robots_per_world} envs per Drake world; {args.rounds} rounds of "
          f"{args.chunk} env steps after {warmup} warm-up; malloc: "
          f"{describe_malloc(args.malloc)}")
    # The 2-process lines first, while this process holds nothing else.
    two = {n: interleaved_two_process(ctx, dataclasses.replace(base, num_envs=n), args.kind,
                                      args.chunk, args.rounds, warmup, amp) for n in args.envs}
    for n in args.envs:
        m = interleaved(ctx, dataclasses.replace(base, num_envs=n), args.kind, args.chunk,
                        args.rounds, warmup, amp)
        ratio, rate = m["ratio"], m["rate"]
        env_len, reset_len, boxes, uncut_boxes = m["info"]
        (q, tot), (qr, totr) = ratio("bare", "env"), ratio("reset", "env")
        print(f"\n{n} envs, 1 process: {rate['env']:.0f} env-steps/s; the bare plant "
              f"{rate['bare']:.0f} steps/s, reset as the env resets {rate['reset']:.0f} "
              f"(episodes of {reset_len:.0f} steps there, {env_len:.0f} in the env)")
        print(f"  env / the bare plant reset as the env resets: {fmt(qr)}, totals {totr:.2f}  "
              f"(goal >= 0.85 per core)")
        print(f"  env / the bare plant: {fmt(q)}, totals {tot:.2f}; a second bare plant / it "
              f"{fmt(ratio('bare', 'twin')[0])} (the method's own spread)")
        for ref, name in (("reset", "the reset plant's"), ("bare", "the bare plant's")):
            ph, rest = m["split"][ref]
            print(f"  per env-step over {name} step: physics {fmt(ph)}, the rest {fmt(rest)}")
        print(f"  {n} bare plants in turn / the bare plant {fmt(ratio('bare', 'bareN')[0])}; "
              f"the env / them {fmt(ratio('bareN', 'env')[0])}")
        print(f"  the bare plant by Simulator.AdvanceTo / by hand {fmt(ratio('bare', 'sim')[0])}"
              f"; on its tile's {boxes} boxes fused into {uncut_boxes} / on the {boxes} "
              f"{fmt(ratio('bare', 'uncut')[0])}")
        t = two[n]
        b, br, e = t["rates"]
        print(f"{n} envs, 2 processes of {n // 2}: {e:.0f} env-steps/s; the bare plant {b:.0f} "
              f"steps/s, reset {br:.0f}")
        print(f"  env / the bare plant reset as the env resets: {fmt(t['reset'])}, totals "
              f"{t['reset_total']:.2f}; env / the bare plant: {fmt(t['bare'])}, totals "
              f"{t['bare_total']:.2f}  (goal >= 1.8); the busy loop's 2-process scaling in "
              f"the same rounds {fmt(t['busy'])}")
    kinds = CurriculumConfig(kinds=list(TERRAIN_KINDS),
                             max_init_level=base.curriculum.num_levels - 1)
    for n in args.envs:
        before, after, ended, pool = rss(ctx, dataclasses.replace(base, num_envs=n,
                                                                  curriculum=kinds), rss_steps)
        half = rss(ctx, dataclasses.replace(base, num_envs=n // 2, curriculum=kinds),
                   rss_steps)[1]
        print(f"RSS, {n} envs over every kind, levels 0-9 ({rss_steps} steps, "
              f"{ended} episodes ended, pools up to {pool} boxes): {before:.0f} MB after "
              f"imports, +{(after - before) / n:.1f} MB per env, the whole process "
              f"{after / n:.1f} MB per env  (goal <= 20); from {n // 2} to {n} envs "
              f"+{(after - half) / (n - n // 2):.1f} MB per env")


if __name__ == "__main__":
    main()
