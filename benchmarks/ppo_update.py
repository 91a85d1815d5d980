"""Seconds per PPO update of the teacher config, per torch thread count, with its FLOP rate.

    python benchmarks/ppo_update.py [--config training/configs/teacher.yaml] [--threads 1 2]
        [--repeats 5]

The update exactly as `training/runner.py` calls it (every epoch and minibatch, the mirror, bounds
and ROA terms and the estimator's steps when the config has them; the adaptation module's update,
every `roa.adaptation_update_every`-th iteration, timed apart) on a synthetic rollout of the
config's size: `env.num_envs` x `ppo.num_steps_per_env` samples of unit-normal observations
(timing does not depend on the values). `torch.utils.flop_counter` counts the floating-point
operations of one update; its GFLOP/s beside a 1024 x 1024 matrix product's on the same threads
says how close the update is to the core's arithmetic limit, i.e. whether it can get faster
without doing less. Pause a training run first (kill -STOP): the figures are for an otherwise
idle machine.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("GOMP_SPINCOUNT", "30000")  # as train.py sets it

import numpy as np  # noqa: E402
import torch  # noqa: E402  (before pydrake, as train.py imports them)
from torch.utils.flop_counter import FlopCounterMode  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from leeps_drake.config import load_config  # noqa: E402
from leeps_drake.env import LeepsEnv  # noqa: E402
from training.normalizer import ObservationNormalizer  # noqa: E402
from training.ppo import PPO, env_mirror  # noqa: E402
from training.storage import RolloutStorage  # noqa: E402
from training.teacher import build_teacher, required_groups  # noqa: E402
from training.train import TrainRunConfig  # noqa: E402


def synthetic_setup(cfg: TrainRunConfig, seed: int = 0):
    """(ppo, storage) of the config on a one-env LeepsEnv's sizes, mirror and action bounds."""
    t = cfg.teacher
    env = LeepsEnv(dataclasses.replace(cfg.env, num_envs=1))
    torch.manual_seed(seed)
    ac, est, ada = build_teacher(env.obs_sizes, env.num_actions, t.policy, t.estimator,
                                 t.adaptation, t.ppo.roa.enabled)
    ppo = PPO(ac, t.ppo, estimator=est, adaptation=ada,
              action_bounds=getattr(env, "action_bounds", None),
              mirror=env_mirror(env, t.ppo), obs_sizes=env.obs_sizes)
    sizes = {g: env.obs_sizes[g] for g in required_groups(ac, est, ada)}
    rng = np.random.default_rng(seed)
    normalizer = ObservationNormalizer(sizes, clip=t.runner.normalizer_clip)
    normalizer.update({g: rng.standard_normal((64, s)).astype(np.float32)
                       for g, s in sizes.items()})
    ppo.set_normalization(normalizer)
    n, steps = cfg.env.num_envs, t.ppo.num_steps_per_env
    storage = RolloutStorage(n, steps, sizes, env.num_actions, ppo.override_sizes())
    for buf in (*storage.obs.values(), storage.actions, storage.means, storage.log_probs,
                storage.values, storage.rewards):
        buf.normal_()
    storage.stds.fill_(0.5)
    storage.step = steps
    storage.compute_returns(torch.zeros(n), t.ppo.gamma, t.ppo.lam)
    return ppo, storage


def matmul_gflops(threads: int, n: int = 1024, repeats: int = 20) -> float:
    """The core's own fp32 rate: an n x n matrix product on `threads` threads."""
    torch.set_num_threads(threads)
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b
    t0 = time.perf_counter()
    for _ in range(repeats):
        a @ b
    return 2 * n ** 3 * repeats / (time.perf_counter() - t0) / 1e9


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=REPO / "training/configs/teacher.yaml")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    if args.repeats < 1 or min(args.threads) < 1:
        raise SystemExit("ppo_update.py: error: --repeats and --threads must be >= 1")
    try:
        cfg = load_config(TrainRunConfig, args.config)
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f"ppo_update.py: error: {e}")
    ppo, storage = synthetic_setup(cfg)
    p = cfg.teacher.ppo
    samples = storage.num_envs * storage.num_steps
    # Past every schedule step (the config's latest rules), and not an iteration whose rollout
    # ends with the adaptation module's update (every roa.adaptation_update_every-th): that one
    # is timed apart.
    iteration = 10 ** 6 + 1
    with FlopCounterMode(display=False) as counter:
        ppo.update(storage, iteration)
    flops = counter.get_total_flops()
    params = sum(q.numel() for q in ppo.actor_critic.parameters())
    print(f"{args.config}: {samples} samples x {p.num_learning_epochs} epochs in "
          f"{p.num_mini_batches} minibatches; actor-critic {params} parameters; mirror "
          f"{'on' if ppo.mirror is not None else 'off'}, estimator "
          f"{'on' if ppo.estimator is not None else 'off'}, ROA "
          f"{'on' if p.roa.enabled else 'off'}; {flops / 1e9:.1f} GFLOP per update")
    print(f"{'threads':>7} {'median s':>9} {'min s':>6} {'GFLOP/s':>8} {'sample-epochs/s':>15} "
          f"{'1024^2 matmul GFLOP/s':>21}")
    for threads in args.threads:
        torch.set_num_threads(threads)
        ppo.update(storage, iteration)  # warm-up
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            ppo.update(storage, iteration)
            times.append(time.perf_counter() - t0)
        med = float(np.median(times))
        print(f"{threads:7d} {med:9.3f} {min(times):6.3f} {flops / med / 1e9:8.1f} "
              f"{samples * p.num_learning_epochs / med:15.0f} {matmul_gflops(threads):21.1f}",
              flush=True)
    if p.roa.enabled:
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            ppo.update_adaptation(storage)
            times.append(time.perf_counter() - t0)
        torch.set_num_threads(args.threads[-1])
        print(f"adaptation module's update (every {p.roa.adaptation_update_every}th iteration, "
              f"{torch.get_num_threads()} threads): {np.median(times):.3f} s median")


if __name__ == "__main__":
    main()
