"""Env-steps/s of one training worker's envs driven by a trained teacher, per robots-per-world.

    python benchmarks/teacher_env.py [--policy runs/teacher/last.pt] [--robots-per-world 1 5 10 20]
        [--envs 20] [--steps 500] [--repeats 2]

What a rollout worker sees in training: `--envs` LeepsEnv envs on the checkpoint's env config
and curriculum (worker 0's kinds and levels), actions sampled from the teacher's Gaussian (as in
training), auto-resets and new tiles included. Prints env-steps/s (policy inference included)
and the time per env-step of each part: policy, physics (the worlds' steps, their contact
solves included), contacts, observations and rewards, resets, and of resets the tile pouring
(`EnvWorld.set_tile`). The robots-per-world
settings run in turn, `--repeats` rounds; pause a training run first (kill -STOP), the figures
are per process on an otherwise idle machine.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import torch  # before pydrake, as train.py imports them
import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from leeps_drake.env import LeepsEnv  # noqa: E402
from leeps_drake.env_instance import EnvWorld  # noqa: E402


def run(ckpt, curriculum_state, num_envs: int, robots_per_world: int, steps: int,
        warmup: int = 100, seed: int = 0) -> dict:
    cfg = dataclasses.replace(ckpt.env_config, num_envs=num_envs,
                              robots_per_world=robots_per_world)
    env = LeepsEnv(cfg, env_ids=np.arange(num_envs))
    n = min(num_envs, len(curriculum_state["levels"]))
    env.curriculum.kind_index[:n] = curriculum_state["kind_index"][:n]
    env.curriculum.levels[:n] = curriculum_state["levels"][:n]
    teacher = ckpt.teacher
    noise = torch.Generator().manual_seed(seed)
    poured = [0.0]
    set_tile = EnvWorld.set_tile

    def timed_set_tile(world, k, tile):
        t0 = time.perf_counter()
        set_tile(world, k, tile)
        poured[0] += time.perf_counter() - t0

    EnvWorld.set_tile = timed_set_tile
    try:
        obs = env.reset()
        policy = 0.0
        for i in range(warmup + steps):
            if i == warmup:
                for k in env.timing:
                    env.timing[k] = 0.0
                poured[0], policy, exact0 = 0.0, 0.0, env.exact_contact_reads
                t_start = time.perf_counter()
            t0 = time.perf_counter()
            a = teacher.act_on_env(obs, noise)
            policy += time.perf_counter() - t0
            obs, *_ = env.step(a.numpy())
        wall = time.perf_counter() - t_start
    finally:
        EnvWorld.set_tile = set_tile
    m = num_envs * steps
    us = {k: 1e6 * v / m for k, v in env.timing.items()}
    return {"rate": m / wall, "policy": 1e6 * policy / m, **us, "set_tile": 1e6 * poured[0] / m,
            "exact": (env.exact_contact_reads - exact0) / m}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=REPO / "runs/teacher/last.pt")
    ap.add_argument("--robots-per-world", type=int, nargs="+", default=[1, 5, 10, 20])
    ap.add_argument("--envs", type=int, default=20)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args(argv)
    if args.steps < 1:
        raise SystemExit("teacher_env.py: error: --steps must be >= 1")
    torch.set_num_threads(1)  # as in a rollout worker
    from leeps_drake.systems.policy import load_policy_checkpoint
    from training.checkpoint import load_checkpoint
    if not args.policy.is_file():
        raise SystemExit(f"teacher_env.py: error: policy file {args.policy} does not exist")
    ckpt = load_policy_checkpoint(args.policy)
    state = load_checkpoint(args.policy, "teacher")["extra"]["curriculum"][0]
    print(f"{args.policy} (iteration {ckpt.iteration}); {args.envs} envs, {args.steps} steps "
          f"after 100 warm-up, sampled actions; per env-step [us]")
    print(f"{'per world':>9} {'env-steps/s':>11} {'policy':>7} {'physics':>8} {'contacts':>8} "
          f"{'obs_rew':>7} {'reset':>6} {'(tiles)':>7} {'exact':>6}")
    for _ in range(args.repeats):
        for k in args.robots_per_world:
            r = run(ckpt, state, args.envs, k, args.steps)
            print(f"{k:9d} {r['rate']:11.0f} {r['policy']:7.0f} {r['physics']:8.0f} "
                  f"{r['contacts']:8.0f} {r['obs_rew']:7.0f} {r['reset']:6.0f} "
                  f"{r['set_tile']:7.0f} {r['exact']:6.2f}", flush=True)


if __name__ == "__main__":
    main()
