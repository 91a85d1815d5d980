"""Policy steps/s of the training env against the bare plant; 2-process scaling; RSS per env.

    python benchmarks/env_speed.py [--quick] [--steps 200] [--repeats 3] [--kind flat]
        [--actions zero] [--robots-per-world N] [--malloc auto|tcmalloc|system]
        [--rounds 40] [--chunk 20]

"bare*n" = n such bare plants stepped in turn in one process (Drake's own cost of n worlds).
"paired" = the median over rounds of (rate / the bare plant's rate in the same round; for the
chunks rows, the bare plant timed right after): the bare plant's own rate drifts within a run.
"x 1 proc" = the row's rate over the same envs in one process (the 2-process scaling).
"env" = LeepsEnv with N envs in one process (every observation group and reward term computed,
random actions U(-1, 1), auto-resets); "lockstep" = ProcessVecEnv with the N envs split over 2
worker processes, one round trip per step; "chunks" = 2 processes with N/2 envs each that step
on their own, as training's rollout workers do (measured after the interleaved runs).
`--actions zero` makes every robot stand, in the env and in the bare plants alike, so that both
simulate the same states (under random actions the env puts every robot back at its start at
least every 8 s; the bare plant is never reset: see "reset as the env resets").
"bare" = one MultibodyPlant with the A1 (built-in PD, same gains), the same tile
(terrain.drake_geometry.add_tile_geometry), the same physics time step and plant settings as the
env's worlds (scene.plant_config, no sampled output ports; since a9a3b16 also
scene.point_contact_scene_graph_config), stepped by Simulator.AdvanceTo as a Drake user steps
it (the env's worlds apply the plant's discrete update by hand instead,
env_instance.EnvWorld._advance; the bare plant stepped that way is printed beside it and is not
the goals' reference); its desired-state port
is fixed once and rewritten each control step with a fresh GetMutableData().set_value of the
targets of a random action. One policy step = one control period (EnvConfig.control_dt) for
either. All are measured in this run, interleaved, after a warm-up; medians over repeats.

Goals: env >= 0.85x bare per core; 2 processes >= 1.8x bare (one core), judged by the
interleaved lines (the table's runs share one process and its bare plant ran slower there than
alone or interleaved). Printed beside the table's 2-process rows, the ceilings for the second
ratio: the machine's own 2-core scaling on a pure-Python busy loop (1 vs
2 processes, >= 1 s each), and on Drake's own work: the n bare plants split over 2 processes
that step together (as the chunks rows do) against the same n in one process.
"each alone": the env and the bare plant again, each in a fresh process holding nothing else (a
training worker holds only its envs; in the table above they share one process with the n bare
plants and the others, stepped in turn), run one after another, bare first and last.
"interleaved" (measured first): the goal's per-core ratio taken chunk by chunk: a fresh process
holds the env, the bare plant, a second bare plant (another seed) and n bare plants, and steps
them in turn in chunks of --chunk policy steps of the env and as many robot-steps of the others
(a one-robot plant takes --chunk x n steps, so every chunk lasts about as long: since
2026-12-20; before, every chunk took --chunk steps and the bare plant's 15 ms windows missed
interruptions the env's 0.3-1.1 s caught) (bare, env, second, n bare; reversed every round)
for --rounds rounds; printed: the quartiles over rounds of env / bare, second bare / bare (the
method's own spread), n bare plants in turn / bare and env / n bare plants, and the env's
physics (LeepsEnv.timing: its worlds' steps, contact solves and contact-force and state reads)
and the rest of its step, each per env-step over the same round's bare plant step.
"reset as the env resets": under random actions the bare plant, never reset, jitters off its
tile within seconds (flat: it had left the 8 x 2.4 m tile and lay on the pit floor 1 m below
after 600 control steps in a one-off run) and stays there, which is cheaper to simulate than
the env's robots, put back on their start whenever an episode ends (on flat every episode in
the 2026-12-20 runs lasted the full 8 s). This bare plant (BarePlant(resets=True), another
seed, in the same rounds) is put back at its standing start at rest after a control period that
ends an episode by the env's rule: roll or pitch past TerminationConfig's limits, the base below
min_base_height over the ground or below min_base_z, the trunk box's lowest corner within 5 mm
of the ground (a geometric stand-in for trunk contact, which needs contact results), or the 8 s
time-out (no lateral limit, start noise or randomization: on flat with random actions every
episode of both ran its 8 s). Its
mean episode length is printed beside the env's. It is the like-for-like reference of the
per-core goal under random actions; with --actions zero every robot stands still and it is the
bare plant with a time-out.
"interleaved on 2 processes": the same for the 2-process goal: two fresh worker processes with
n/2 envs each (an odd n drops one) start each chunk together (the slower one's time counts),
and this process, holding nothing else yet, times the bare plant and the bare plant reset as
the env resets between their chunks, each over as many steps as one process's chunk has
robot-steps.
RSS per env (goal <= 20 MB): process RSS before/after building and resetting N envs, in a fresh
process. --quick runs tiny counts as a smoke check; its figures mean nothing.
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

from leeps_drake.env import CurriculumConfig, EnvConfig, LeepsEnv, pool_size_for
from leeps_drake.malloc import MALLOCS, reexec_with
from leeps_drake.malloc import describe as describe_malloc
from leeps_drake.robot import TRUNK_SIZE, add_a1, standing_positions
from leeps_drake.scene import plant_config, point_contact_scene_graph_config
from leeps_drake.systems.pd_controller import joint_targets
from leeps_drake.terrain.drake_geometry import add_tile_geometry
from leeps_drake.terrain.generators import make_tile
from leeps_drake.terrain.layout import merge_coplanar, stack
from leeps_drake.vec_env import ProcessVecEnv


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
            self._plant.SetPositions(self._pc, self._q0)
            self._plant.SetVelocities(self._pc, np.zeros(self._plant.num_velocities()))
            self._since_reset = 0
            self.episodes += 1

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


# --- machine scaling and memory, each in fresh processes ---------------------------------------
def _busy(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def _busy_child(count: int, ready, go, out) -> None:
    ready.put(True)
    go.wait()
    t0 = time.perf_counter()
    _busy(count)
    out.put(time.perf_counter() - t0)


def _busy_wall(ctx, count: int, procs: int) -> float:
    """Wall seconds until the last of `procs` processes finishes the loop, started together
    (process start-up and imports are not timed)."""
    ready, go, out = ctx.Queue(), ctx.Event(), ctx.Queue()
    ps = [ctx.Process(target=_busy_child, args=(count, ready, go, out)) for _ in range(procs)]
    for p in ps:
        p.start()
    for _ in ps:
        ready.get()
    go.set()
    walls = [out.get() for _ in ps]
    for p in ps:
        p.join()
    return max(walls)


def busy_loop_scaling(ctx, seconds: float) -> tuple[float, float]:
    """(1-process wall [s], throughput of 2 processes / 1 process) of a pure-Python loop."""
    t0 = time.perf_counter()
    _busy(200_000)
    count = int(200_000 * seconds / max(time.perf_counter() - t0, 1e-6))
    one = _busy_wall(ctx, count, 1)
    two = _busy_wall(ctx, count, 2)
    return one, 2.0 * one / two


def _rss_child(conn, config: EnvConfig) -> None:
    before = rss_mb()
    env = LeepsEnv(config)
    env.reset()
    env.step(np.zeros((config.num_envs, 12)))
    conn.send((before, rss_mb()))
    conn.close()


def _run_together(step, steps: int, warmup: int, repeats: int, barrier, out) -> None:
    """In a child: warm up, then `repeats` timed chunks, each started with the other child."""
    timed(step, warmup)
    walls = []
    for _ in range(repeats):
        barrier.wait()
        walls.append(timed(step, steps))
    out.put(walls)


def _worker_stepper(config: EnvConfig, env_ids, amplitude: float):
    """A 2-process child's envs, reset, and their stepper (seeded by the first env id)."""
    env = LeepsEnv(config, env_ids=env_ids)
    env.reset()
    return env_stepper(env, config.num_envs, seed=int(env_ids[0]) + 1, amplitude=amplitude)


def _chunk_child(config: EnvConfig, env_ids, steps: int, warmup: int, repeats: int,
                 amplitude: float, barrier, out) -> None:
    _run_together(_worker_stepper(config, env_ids, amplitude), steps, warmup, repeats, barrier,
                  out)


def _bare_chunk_child(config: EnvConfig, kind: str, seeds, steps: int, warmup: int,
                      repeats: int, amplitude: float, barrier, out) -> None:
    plants = [BarePlant(config, kind, seed=int(k), amplitude=amplitude) for k in seeds]

    def step():
        for p in plants:
            p.step()
    _run_together(step, steps, warmup, repeats, barrier, out)


def _two_processes(ctx, target, args_of, count: int, steps: int) -> float:
    """Median steps/s of `count` envs or plants over 2 children target(*args_of(k), barrier,
    out), k = 0, 1, whose timed chunks start together; each chunk waits for the slower."""
    barrier, out = ctx.Barrier(2), ctx.Queue()
    ps = [ctx.Process(target=target, args=(*args_of(k), barrier, out)) for k in range(2)]
    for p in ps:
        p.start()
    walls = np.max([out.get() for _ in ps], axis=0)
    for p in ps:
        p.join()
    return float(np.median(count * steps / walls))


def bare_two_process(ctx, config: EnvConfig, kind: str, n: int, steps: int, warmup: int,
                     repeats: int, amplitude: float) -> float:
    """Median steps/s of n bare plants split over 2 processes, each stepping its n/2 in turn,
    started together as chunked_two_process does: Drake's own 2-process scaling on this
    machine, the workload's ceiling for the 2-process rows (the busy loop is pure Python)."""
    half = n // 2
    return _two_processes(ctx, _bare_chunk_child, lambda k: (
        config, kind, range(k * half, (k + 1) * half), steps, warmup, repeats, amplitude),
        2 * half, steps)


def chunked_two_process(ctx, config: EnvConfig, steps: int, warmup: int, repeats: int,
                        amplitude: float) -> float:
    """Median env-steps/s of config.num_envs envs split over 2 processes that step on their own
    (as training's rollout workers do between weight updates: no per-step round trip); each
    repeat starts both together and waits for the slower."""
    half = config.num_envs // 2
    cfg = dataclasses.replace(config, num_envs=half)
    return _two_processes(ctx, _chunk_child, lambda k: (
        cfg, np.arange(k * half, (k + 1) * half), steps, warmup, repeats, amplitude),
        2 * half, steps)


def _alone_child(config: EnvConfig, kind: str, what: str, steps: int, warmup: int,
                 amplitude: float, out) -> None:
    if what == "bare":
        step, count = BarePlant(config, kind, amplitude=amplitude).step, 1
    else:
        env = LeepsEnv(config)
        env.reset()
        step, count = env_stepper(env, config.num_envs, amplitude=amplitude), config.num_envs
    timed(step, warmup)
    out.put(count * steps / timed(step, steps))


def alone_rates(ctx, config: EnvConfig, kind: str, steps: int, warmup: int, repeats: int,
                amplitude: float) -> tuple[list[float], list[float]]:
    """(bare plant rates, env rates): each measured in a fresh process that holds nothing
    else (as a training worker holds only its envs), in turn bare, env, bare, ..., bare: every
    env run has a bare run just before and after it."""
    out = ctx.Queue()

    def run(what):
        p = ctx.Process(target=_alone_child, args=(config, kind, what, steps, warmup,
                                                   amplitude, out))
        p.start()
        rate = out.get()
        p.join()
        return rate
    bare, env = [run("bare")], []
    for _ in range(repeats):
        env.append(run("env"))
        bare.append(run("bare"))
    return bare, env


TIMEOUT = 1800.0  # [s] for a child's result: a child that died would leave the parent waiting


def _get(out, what: str):
    try:
        return out.get(timeout=TIMEOUT)
    except queue.Empty:
        raise SystemExit(f"env_speed.py: error: no result from the {what} child in "
                         f"{TIMEOUT:.0f} s (did it fail?)") from None


def _interleaved_child(config: EnvConfig, kind: str, chunk: int, rounds: int, warmup: int,
                       amplitude: float, out) -> None:
    env = LeepsEnv(config)
    env.reset()
    n = config.num_envs
    plants = [BarePlant(config, kind, seed=k, amplitude=amplitude) for k in range(n)]
    # The env next to the bare plant in either order and the reset plant next to the env; the
    # second bare plant three chunks away from the bare one, so that its spread is no smaller
    # than the env's would be from timing alone.
    reset = BarePlant(config, kind, seed=2, amplitude=amplitude, resets=True)
    env_step = env_stepper(env, n, amplitude=amplitude)
    steps = {"bare": (BarePlant(config, kind, amplitude=amplitude).step, 1),
             "env": (env_step, n),
             "reset": (reset.step, 1),
             "twin": (BarePlant(config, kind, seed=1, amplitude=amplitude).step, 1),
             "bareN": (lambda: [p.step() for p in plants], n)}
    for step, _ in steps.values():
        timed(step, warmup)
    rates = {k: [] for k in steps}
    physics = []  # [s] per env-step, per round
    env_step.episodes[0], reset.episodes = 0, 0
    # Every chunk the same robot-steps (chunk * n), so the same wall time: a one-robot plant
    # takes chunk * n steps where the env takes chunk. (Equal step counts gave the bare plant
    # ~15 ms windows against the env's 0.3-1.1 s, which catch the machine's interruptions less.)
    calls = {k: chunk * n // count for k, (_, count) in steps.items()}
    for r in range(rounds):
        for k in (list(steps) if r % 2 == 0 else list(steps)[::-1]):
            step, count = steps[k]
            p0 = env.timing["physics"]
            dt = timed(step, calls[k])
            rates[k].append(count * calls[k] / dt)
            if k == "env":
                physics.append((env.timing["physics"] - p0) / (chunk * n))
    out.put(({k: np.array(v) for k, v in rates.items()}, np.array(physics),
             (n * rounds * chunk / max(env_step.episodes[0], 1),
              rounds * calls["reset"] / max(reset.episodes, 1))))


def interleaved(ctx, config: EnvConfig, kind: str, chunk: int, rounds: int, warmup: int,
                amplitude: float) -> dict:
    """The env and the bare plant in one fresh process that holds only them, a second bare
    plant (another seed) and n bare plants stepped in turn, stepped in alternating chunks of
    `chunk` policy steps of the env and as many robot-steps of the others (a one-robot plant
    takes chunk * n steps; the order flipped every round, the env next to the bare plant): this
    machine's speed moves by tens of percent within seconds, and a ratio taken chunk by chunk
    compares what ran seconds apart. Returns the quartiles over rounds of env / bare, second
    bare / bare (the method's own spread), n bare / bare (n robots' worth of Drake stepped in
    turn against one plant) and env / n bare, and of the env's physics (LeepsEnv.timing: its
    worlds' steps, contact solves and contact-force and state reads) and the rest of its step,
    each per env-step over the bare plant's step time of the same round."""
    out = ctx.Queue()
    p = ctx.Process(target=_interleaved_child, args=(config, kind, chunk, rounds, warmup,
                                                     amplitude, out))
    p.start()
    rates, physics, lengths = _get(out, "interleaved")
    p.join()
    q = lambda x: np.percentile(x, [25, 50, 75])  # noqa: E731
    bare_s = 1.0 / rates["bare"]  # [s] per bare plant step, per round
    reset_s = 1.0 / rates["reset"]
    env_s = 1.0 / rates["env"]  # [s] per env-step
    return {"env": q(rates["env"] / rates["bare"]), "twin": q(rates["twin"] / rates["bare"]),
            "bareN": q(rates["bareN"] / rates["bare"]), "envN": q(rates["env"] / rates["bareN"]),
            "physics": q(physics / bare_s), "rest": q((env_s - physics) / bare_s),
            "bare": float(np.median(rates["bare"])), "env_rate": float(np.median(rates["env"])),
            "reset_rate": float(np.median(rates["reset"])),
            "env_reset": q(rates["env"] / rates["reset"]),
            "reset_bare": q(rates["reset"] / rates["bare"]),
            "physics_reset": q(physics / reset_s), "rest_reset": q((env_s - physics) / reset_s),
            "lengths": lengths}


def _paired_chunk_child(config: EnvConfig, env_ids, chunk: int, rounds: int, warmup: int,
                        amplitude: float, go, out) -> None:
    step = _worker_stepper(config, env_ids, amplitude)
    timed(step, warmup)
    for _ in range(rounds):
        go.wait()
        out.put(timed(step, chunk))


def interleaved_two_process(ctx, config: EnvConfig, kind: str, chunk: int, rounds: int,
                            warmup: int, amplitude: float) -> tuple[np.ndarray, float]:
    """Quartiles over rounds of (env-steps/s of config.num_envs envs split over 2 processes,
    both starting a chunk together, the slower one's time counting) / (the bare plant's
    steps/s in this process, timed alone while both children wait, over as many steps as one
    child's chunk has robot-steps), in alternating order;
    the bare plant's median rate; and the same two against the bare plant reset as the env
    resets (BarePlant(resets=True)), timed next to it. Call it before this process builds
    anything else."""
    half = config.num_envs // 2
    cfg = dataclasses.replace(config, num_envs=half)
    go, out = ctx.Barrier(3, timeout=TIMEOUT), ctx.Queue()
    children = [ctx.Process(target=_paired_chunk_child, args=(
        cfg, np.arange(k * half, (k + 1) * half), chunk, rounds, warmup, amplitude, go, out))
        for k in range(2)]
    for c in children:
        c.start()
    bare = BarePlant(config, kind, amplitude=amplitude)
    reset = BarePlant(config, kind, seed=2, amplitude=amplitude, resets=True)
    timed(bare.step, warmup)
    timed(reset.step, warmup)

    def envs() -> float:
        go.wait()
        return 2 * half * chunk / max(_get(out, "2-process"), _get(out, "2-process"))
    m = half * chunk  # a bare chunk as long as one child's: the robot-steps of its chunk
    ratios, reset_ratios, bare_rates, reset_rates = [], [], [], []
    for r in range(rounds):
        if r % 2 == 0:
            e = envs()
            b = m / timed(bare.step, m)
            b_reset = m / timed(reset.step, m)
        else:
            b_reset = m / timed(reset.step, m)
            b = m / timed(bare.step, m)
            e = envs()
        ratios.append(e / b)
        reset_ratios.append(e / b_reset)
        bare_rates.append(b)
        reset_rates.append(b_reset)
    for c in children:
        c.join()
    return (np.percentile(ratios, [25, 50, 75]), float(np.median(bare_rates)),
            np.percentile(reset_ratios, [25, 50, 75]), float(np.median(reset_rates)))


def rss_per_env(ctx, config: EnvConfig) -> tuple[float, float]:
    """(RSS before [MB], MB per env) of building and resetting config.num_envs envs."""
    parent, child = ctx.Pipe()
    p = ctx.Process(target=_rss_child, args=(child, config))
    p.start()
    before, after = parent.recv()
    p.join()
    return before, (after - before) / config.num_envs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny counts: a smoke check only")
    ap.add_argument("--steps", type=int, default=200, help="policy steps per timed chunk")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--kind", default="flat", help="terrain kind of every env and the bare plant")
    ap.add_argument("--envs", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--busy-seconds", type=float, default=1.5)
    ap.add_argument("--rounds", type=int, default=40,
                    help="rounds of the interleaved measurement (0: skip it)")
    ap.add_argument("--chunk", type=int, default=20,
                    help="policy steps per chunk of the interleaved measurement")
    ap.add_argument("--robots-per-world", type=int, default=None,
                    help="envs per Drake world (default: EnvConfig's)")
    ap.add_argument("--actions", choices=["random", "zero"], default="random",
                    help="random: U(-1, 1) (the env resets its robots at least every 8 s, "
                    "the bare plant never: see 'reset as the env resets'); zero: every robot "
                    "stands, so env and bare plant simulate the same states")
    ap.add_argument("--malloc", choices=MALLOCS, default="auto",
                    help="the allocator of this process and every one it starts "
                    "(leeps_drake/malloc.py; auto: tcmalloc if installed)")
    args = ap.parse_args()
    if args.rounds < 0 or args.chunk < 1:
        ap.error("--rounds must be >= 0 and --chunk >= 1")
    reexec_with(args.malloc)  # the bare plants, the envs and the workers on one allocator
    if args.quick:
        args.steps, args.repeats, args.envs, args.busy_seconds = 5, 1, [2, 4], 0.2
        args.rounds, args.chunk = min(args.rounds, 4), 5
    warmup = max(args.steps // 4, 2)
    ctx = mp.get_context("spawn")
    base = EnvConfig(curriculum=CurriculumConfig(kinds=[args.kind]))
    if args.robots_per_world is not None:
        base = dataclasses.replace(base, robots_per_world=args.robots_per_world)
    amp = 1.0 if args.actions == "random" else 0.0
    print(f"terrain {args.kind}; physics time_step {base.scene.physics.time_step} s, policy "
          f"step {base.control_dt} s; {args.steps} steps per chunk after {warmup} warm-up, "
          f"median of {args.repeats}; {args.actions} actions; up to {base.robots_per_world} "
          f"envs per Drake world; malloc: {describe_malloc(args.malloc)}")

    # First, while this process holds nothing: the interleaved lines (their bare plant for the
    # 2-process line is timed here).
    inter = {n: interleaved(ctx, dataclasses.replace(base, num_envs=n), args.kind, args.chunk,
                            args.rounds, warmup, amp) for n in args.envs} if args.rounds else {}
    inter2 = {n: interleaved_two_process(ctx, dataclasses.replace(base, num_envs=n), args.kind,
                                         args.chunk, args.rounds, warmup, amp)
              for n in args.envs} if args.rounds else {}
    bare = BarePlant(base, args.kind, amplitude=amp)
    uncut = BarePlant(base, args.kind, amplitude=amp, uncut=True)
    hand = BarePlant(base, args.kind, amplitude=amp, by_hand=True)
    runs = {("bare", 1, 1): bare.step, ("uncut", 1, 1): uncut.step, ("hand", 1, 1): hand.step}
    to_close = []
    for n in args.envs:
        # n bare plants stepped in turn: what Drake alone costs with n worlds in one process.
        plants = [BarePlant(base, args.kind, seed=k, amplitude=amp) for k in range(n)]
        runs[("bareN", n, 1)] = lambda plants=plants: [p.step() for p in plants]
        cfg = dataclasses.replace(base, num_envs=n)
        env = LeepsEnv(cfg)
        env.reset()
        runs[("env", n, 1)] = env_stepper(env, n, amplitude=amp)
        vec = ProcessVecEnv(cfg, num_workers=2, malloc=args.malloc)
        vec.reset()
        to_close.append(vec)
        runs[("env", n, 2)] = env_stepper(vec, n, amplitude=amp)
    try:
        for step in runs.values():
            timed(step, warmup)
        rates = {k: [] for k in runs}
        for _ in range(args.repeats):
            for (name, n, procs), step in runs.items():
                rates[(name, n, procs)].append(n * args.steps / timed(step, args.steps))
    finally:
        for vec in to_close:
            vec.close()
    med = {k: float(np.median(v)) for k, v in rates.items()}
    # Paired: each rate over the bare plant's in the same round, then the median over rounds.
    paired = {k: float(np.median(np.array(v) / np.array(rates[("bare", 1, 1)])))
              for k, v in rates.items()}
    for n in args.envs:
        med[("chunks", n, 2)] = chunked_two_process(
            ctx, dataclasses.replace(base, num_envs=n), args.steps, warmup, args.repeats, amp)
        # the bare plant again, right after: its rate drifts over a run
        after = np.median([args.steps / timed(bare.step, args.steps)
                           for _ in range(args.repeats)])
        paired[("chunks", n, 2)] = med[("chunks", n, 2)] / after
        med[("bareN", n, 2)] = bare_two_process(ctx, base, args.kind, n, args.steps, warmup,
                                                args.repeats, amp)
    alone = {n: alone_rates(ctx, dataclasses.replace(base, num_envs=n), args.kind, args.steps,
                            warmup, args.repeats, amp) for n in args.envs}
    bare_rate = med[("bare", 1, 1)]
    busy_one, busy_scaling = busy_loop_scaling(ctx, args.busy_seconds)

    print(f"\nbare plant (1 A1, 1 process): {bare_rate:9.0f} policy steps/s (its tile in "
          f"{bare.num_boxes} boxes; fused back into {uncut.num_boxes}: "
          f"{med[('uncut', 1, 1)]:.0f} steps/s, {med[('uncut', 1, 1)] / bare_rate:.2f}x)")
    hand_rate = med[("hand", 1, 1)]
    env_rates = ", ".join(f"{n} envs {med[('env', n, 1)] / hand_rate:.2f}x" for n in args.envs)
    print(f"bare plant stepped by hand, as the env's worlds are (no Simulator): {hand_rate:.0f} "
          f"steps/s ({hand_rate / bare_rate:.2f}x); per core against it: {env_rates}")
    print("The table's runs share this process with every other reference, and its bare plant "
          "has run slower here than alone or interleaved: the goals are judged by the "
          "interleaved lines below.")
    print(f"{'envs':>5} {'procs':>5} {'':>8} {'env-steps/s':>12} {'per proc':>9} "
          f"{'x bare':>7} {'paired':>7} {'x bare*n':>9} {'x 1 proc':>8}")
    for (name, n, procs), rate in med.items():
        if name in ("bare", "bareN", "uncut", "hand"):
            continue
        goal = "" if procs == 1 else (
            f"(busy loop {busy_scaling:.2f}x on 2 processes, bare plants "
            f"{med[('bareN', n, 2)] / med[('bareN', n, 1)]:.2f}x)")
        how = {"env": "lockstep" if procs == 2 else "", "chunks": "chunks"}[name]
        print(f"{n:5d} {procs:5d} {how:>8} {rate:12.0f} {rate / procs:9.0f} "
              f"{rate / bare_rate:7.2f} {paired[(name, n, procs)]:7.2f} "
              f"{rate / med[('bareN', n, 1)]:9.2f} {rate / med[('env', n, 1)]:8.2f}  {goal}")
    for n, (b, e) in alone.items():
        b, e = np.array(b), np.array(e)
        pairs = e / (0.5 * (b[:-1] + b[1:]))
        print(f"each alone in a fresh process, in turn: {n} envs {np.median(e):.0f} env-steps/s "
              f"(runs {', '.join(f'{x:.0f}' for x in e)}), bare plant {np.median(b):.0f} "
              f"steps/s (runs {', '.join(f'{x:.0f}' for x in b)}): env / mean of the bare runs "
              f"before and after it {', '.join(f'{x:.2f}' for x in pairs)}, median "
              f"{np.median(pairs):.2f}  (goal >= 0.85 per core)")
    for n, m in inter.items():
        e, t, ph, rest = m["env"], m["twin"], m["physics"], m["rest"]
        print(f"interleaved, in a fresh process ({args.rounds} rounds of {args.chunk} env steps, "
              f"the bare plants' chunks of as many robot-steps): {n} envs / bare plant median "
              f"{e[1]:.2f} (IQR {e[0]:.2f}-{e[2]:.2f}; "
              f"{m['env_rate']:.0f} against {m['bare']:.0f} steps/s)  (goal >= 0.85 per core); a "
              f"second bare plant / the bare plant {t[1]:.2f} (IQR {t[0]:.2f}-{t[2]:.2f}), the "
              f"method's own spread. Per env-step over the bare plant's step: the env's physics "
              f"{ph[1]:.2f} (IQR {ph[0]:.2f}-{ph[2]:.2f}), the rest of its step {rest[1]:.2f} "
              f"(IQR {rest[0]:.2f}-{rest[2]:.2f}). {n} bare plants in turn / the bare plant "
              f"{m['bareN'][1]:.2f} (IQR {m['bareN'][0]:.2f}-{m['bareN'][2]:.2f}); the env / "
              f"them {m['envN'][1]:.2f} (IQR {m['envN'][0]:.2f}-{m['envN'][2]:.2f})")
        er, rb, phr, rr = m["env_reset"], m["reset_bare"], m["physics_reset"], m["rest_reset"]
        le, lr = m["lengths"]
        print(f"  against the bare plant reset as the env resets ({m['reset_rate']:.0f} steps/s, "
              f"{rb[1]:.2f}x the bare plant, IQR {rb[0]:.2f}-{rb[2]:.2f}; episodes of "
              f"{lr:.0f} steps there, {le:.0f} in the env): {n} envs / it median {er[1]:.2f} "
              f"(IQR {er[0]:.2f}-{er[2]:.2f})  (goal >= 0.85 per core); per env-step over its "
              f"step: physics {phr[1]:.2f} (IQR {phr[0]:.2f}-{phr[2]:.2f}), the rest "
              f"{rr[1]:.2f} (IQR {rr[0]:.2f}-{rr[2]:.2f})")
    for n, (q, b, qr, br) in inter2.items():
        print(f"interleaved on 2 processes ({args.rounds} rounds of {args.chunk} env steps; the "
              f"bare plant, {b:.0f} steps/s, timed in turn while both wait, as many robot-steps "
              f"as a process's chunk): {n} envs / one bare plant "
              f"median {q[1]:.2f} (IQR {q[0]:.2f}-{q[2]:.2f})  (goal >= 1.8); / the bare plant "
              f"reset as the env resets ({br:.0f} steps/s) {qr[1]:.2f} "
              f"(IQR {qr[0]:.2f}-{qr[2]:.2f})")
    for n in args.envs:
        r, r2 = med[("bareN", n, 1)], med[("bareN", n, 2)]
        print(f"bare plant x {n} in one process: {r:9.0f} steps/s ({r / bare_rate:.2f}x one "
              f"bare plant): the cost of {n} Drake worlds in turn")
        print(f"bare plant x {n} over 2 processes: {r2:8.0f} steps/s ({r2 / r:.2f}x the same "
              f"{n} in one process, {r2 / bare_rate:.2f}x one bare plant): Drake's own "
              f"2-process scaling here")
    print(f"busy loop: 1 process {busy_one:.2f} s; 2 processes give {busy_scaling:.2f}x the "
          f"throughput")
    n_rss = max(args.envs)
    before, per_env = rss_per_env(ctx, dataclasses.replace(base, num_envs=n_rss))
    print(f"RSS: {before:.0f} MB after imports, +{per_env:.1f} MB per env over {n_rss} envs "
          f"(pools of {max(base.terrain_pool_size, pool_size_for(args.kind))} boxes; goal <= 20)")


if __name__ == "__main__":
    main()
