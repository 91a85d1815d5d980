"""Seconds per DAgger update of a student checkpoint, and its depth backbone's per-step inference.

    python benchmarks/dagger_update.py [--policy runs/student1/last.pt] [--envs 20]
        [--steps 120] [--repeats 5] [--threads 1] [--frame-every 5]

The update exactly as `training/dagger_runner.py` calls it (`DaggerTrainer.update`: BPTT through
the GRU over one window, Adam, gradient clipping) on a synthetic window of the run's size (`--envs`
x `--steps` of unit-normal observations, ~0.4% episode ends, each env's depth frame held for
`--frame-every` steps as the env holds it between renders; timing does not depend on the values
otherwise), and the recurrent depth backbone on one step of `--envs` envs in inference mode, as the
runner's collection calls it every env-step, without and with `HeldFrames` (the CNN only for the
envs whose frame is new, as the collection runs it since 2026-12-25) over the window's steps.
Prints the median and the minimum over the repeats
and the last update's loss (the same on two code versions if their numerics agree). For an A/B
run it from a worktree of the other revision: `PYTHONPATH=<worktree> python
<worktree>/benchmarks/dagger_update.py`, in turns. Pause a training run first (kill -STOP).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from leeps_drake.policies.depth_backbone import HeldFrames  # noqa: E402
from training.dagger import DaggerConfig, DaggerTrainer, DaggerWindow, load_student  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=REPO / "runs/student1/last.pt")
    ap.add_argument("--envs", type=int, default=20)
    ap.add_argument("--steps", type=int, default=120)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (the runner's 1)")
    ap.add_argument("--frame-every", type=int, default=5,
                    help="steps each depth frame is held (5: 10 Hz frames at 50 Hz steps)")
    args = ap.parse_args(argv)
    for name in ("envs", "steps", "repeats", "threads", "frame_every"):
        if getattr(args, name) < 1:
            raise SystemExit(f"dagger_update.py: error: --{name.replace('_', '-')} must be >= 1")
    if not args.policy.is_file():
        raise SystemExit(f"dagger_update.py: error: policy file {args.policy} does not exist")
    torch.set_num_threads(args.threads)
    student, payload = load_student(args.policy)
    student.train()
    trainer = DaggerTrainer(student, DaggerConfig(num_steps_per_window=args.steps))
    T, N, sizes = args.steps, args.envs, payload["obs_sizes"]
    g = torch.Generator().manual_seed(0)
    obs = {k: torch.randn(T, N, sizes[k], generator=g) for k in student.input_groups}
    # Each env holds its depth frame for `frame_every` steps (the camera's 10 Hz), from its own
    # phase, as the env delivers them.
    every, depth = args.frame_every, student.depth_backbone.cfg.depth_group
    held = (torch.arange(T).unsqueeze(1) + torch.randint(0, every, (N,), generator=g)) // every
    obs[depth] = obs[depth][held * every % T, torch.arange(N)] if every > 1 else obs[depth]
    window = DaggerWindow(obs, torch.randn(T, N, payload["num_actions"], generator=g).clamp(-1, 1),
                          torch.rand(T, N, generator=g) < 0.004,
                          student.depth_backbone.initial_hidden(N))
    trainer.update(window)  # warm-up
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        stats = trainer.update(window)
        times.append(time.perf_counter() - t0)
    times.sort()
    step_obs = {k: v[0] for k, v in obs.items()}
    hidden = student.depth_backbone.initial_hidden(N)
    calls = 50 * args.repeats
    with torch.inference_mode():
        for _ in range(20):
            student.depth_backbone(step_obs, hidden)
        t0 = time.perf_counter()
        for _ in range(calls):
            student.depth_backbone(step_obs, hidden)
        per_call = (time.perf_counter() - t0) / calls
        held_frames = HeldFrames(student.depth_backbone)
        seq = obs[depth]
        for t in range(20):
            held_frames(seq[t % T])
        t0 = time.perf_counter()
        for t in range(calls):
            step_obs[depth] = seq[t % T]
            student.depth_backbone(step_obs, hidden, held_frames(seq[t % T]))
        per_held = (time.perf_counter() - t0) / calls
    print(f"{args.policy}: {N} envs x {T} steps, {args.threads} thread(s); update median "
          f"{times[len(times) // 2]:.3f} s (min {times[0]:.3f}, {args.repeats} repeats), last "
          f"loss {stats['action_loss']:.6f}; depth backbone, one step of {N} envs: "
          f"{1e3 * per_call:.2f} ms, through HeldFrames over the window's held frames "
          f"{1e3 * per_held:.2f} ms")


if __name__ == "__main__":
    main()
