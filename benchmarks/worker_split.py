"""Collection seconds per iteration of the teacher's rollout workers: the same envs split over
2 worker processes against more (4 x 14 envs on 2 cores: more processes than cores).

    python benchmarks/worker_split.py --policy <a copy of runs/teacher2/last.pt>
        [--config runs/teacher2/config.yaml] [--splits 2 4] [--rounds 4] [--iterations 12]

Why: in training the faster of two workers waits ~11% of the collection for the slower (the
imbalance is per iteration: resets, tiles, falls); with more processes than cores a worker that
finishes early leaves its core to the others. Against that, each process's policy inference runs
on fewer envs per call. Every split holds the checkpoint's envs with the same terrain kind and
level per env (its curriculum state, the envs in order), acts with its weights and normalizer,
and runs `--iterations` chunks per round as training's workers do (`ChunkedRolloutWorkers`, the
run's malloc); the splits alternate round by round. Prints per split the median wall seconds
of `collect()` per iteration, env-steps/s, and the workers' mean reply time over the wall time
(with more processes than cores a reply includes time spent descheduled). Pause a training run
first (kill -STOP): the figures are for an otherwise idle machine.
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import sys
import time
from pathlib import Path

import torch  # noqa: F401  (before pydrake, as train.py imports them)
import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from leeps_drake.config import load_config  # noqa: E402
from leeps_drake.env import LeepsEnv  # noqa: E402
from training.checkpoint import load_checkpoint  # noqa: E402
from training.train import TrainRunConfig, make_rollout_env  # noqa: E402


def layout_env(config, kind_index: np.ndarray, levels: np.ndarray, num_envs: int,
               env_ids) -> LeepsEnv:
    """A worker's env whose envs take their kind and level from the whole run's layout
    (picklable with functools.partial). A pool sized for another kind grows at the first reset
    (LeepsEnv._grow_pool), in the warm-up."""
    env = LeepsEnv(dataclasses.replace(config, num_envs=num_envs), env_ids=env_ids)
    ids = np.asarray(env_ids)
    env.curriculum.kind_index[:] = kind_index[ids]
    env.curriculum.levels[:] = levels[ids]
    return env


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, required=True)
    ap.add_argument("--config", type=Path, default=REPO / "runs/teacher2/config.yaml")
    ap.add_argument("--splits", type=int, nargs="+", default=[2, 4])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--iterations", type=int, default=12)
    ap.add_argument("--warmup", type=int, default=3)
    args = ap.parse_args(argv)
    if min(args.splits) < 2 or args.rounds < 1 or args.iterations < 1 or args.warmup < 0:
        raise SystemExit("worker_split.py: error: --splits must be >= 2, --rounds and --iterations "
                         ">= 1, --warmup >= 0")
    if not args.policy.is_file():
        raise SystemExit(f"worker_split.py: error: policy file {args.policy} does not exist")
    try:
        cfg = load_config(TrainRunConfig, args.config)
        payload = load_checkpoint(args.policy, "teacher")
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f"worker_split.py: error: {e}")
    states = payload["extra"]["curriculum"]
    kinds = np.concatenate([np.asarray(s["kind_index"], dtype=int) for s in states])
    levels = np.concatenate([np.asarray(s["levels"], dtype=int) for s in states])
    n = cfg.env.num_envs
    if len(kinds) != n:
        raise SystemExit(f"worker_split.py: error: {args.policy} holds {len(kinds)} envs' "
                         f"levels; {args.config} has num_envs {n}")
    factory = functools.partial(layout_env, cfg.env, kinds, levels)
    T = cfg.teacher.ppo.num_steps_per_env
    weights, norm = payload["model"], payload["normalizer"]
    iteration = int(payload["iteration"])
    print(f"{args.policy} (iteration {iteration}); {n} envs x {T} steps per iteration, "
          f"{args.iterations} iterations per round after {args.warmup} warm-up, "
          f"{args.rounds} rounds; malloc {cfg.malloc}")
    pools = {w: make_rollout_env(dataclasses.replace(cfg, workers=w), factory)
             for w in args.splits}
    walls = {w: [] for w in args.splits}
    busy = {w: [] for w in args.splits}
    try:
        for w, pool in pools.items():
            for _ in range(args.warmup):
                pool.collect(weights, norm, iteration)
                iteration += 1
        for r in range(args.rounds):
            for w, pool in pools.items():
                for _ in range(args.iterations):
                    t0 = time.perf_counter()
                    pool.collect(weights, norm, iteration)
                    wall = time.perf_counter() - t0
                    walls[w].append(wall)
                    busy[w].append(np.mean(pool.busy_seconds) / wall)
                    iteration += 1
                print(f"round {r + 1}, {w} workers: median "
                      f"{np.median(walls[w][-args.iterations:]):.3f} s per iteration", flush=True)
    finally:
        for pool in pools.values():
            pool.close()
    print(f"{'workers':>7} {'envs each':>9} {'median s':>8} {'mean s':>7} {'env-steps/s':>11} "
          f"{'reply/wall':>10} {'x first':>7}")
    first = np.median(walls[args.splits[0]])
    for w in args.splits:
        med = float(np.median(walls[w]))
        print(f"{w:7d} {n / w:9.1f} {med:8.3f} {np.mean(walls[w]):7.3f} {n * T / med:11.0f} "
              f"{np.median(busy[w]):10.2f} {first / med:7.3f}")


if __name__ == "__main__":
    main()
