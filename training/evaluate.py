"""Success rates of a teacher checkpoint per terrain kind and difficulty (paper Fig. 4 style).

    python training/evaluate.py --policy runs/teacher/last.pt [--kinds flat,stairs]
        [--difficulties 0,0.5,1] [--episodes 16] [--stochastic] [--out runs/teacher/eval.json]

Every episode runs the deterministic policy (the Gaussian mean, on the privileged latent) in the
training env with its domain randomization, on a fresh tile at the given difficulty, one episode
per env; --stochastic adds the policy's Gaussian noise to that mean. Success = the base ends
within the env's success_radius (0.5 m) of the target. Prints a markdown table (with the median
final distance to the target and why episodes ended: the time limit, a broken simulation, or
a termination cause) and writes JSON.
"""
import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


def evaluate(checkpoint, kind: str, difficulty: float, episodes: int, num_envs: int,
             seed: int = 123, stochastic: bool = False) -> dict:
    """The first episode of every env counts (envs that fail early would otherwise finish
    more episodes than the ones that run the full 8 s). stochastic: add the policy's Gaussian
    noise to its mean action."""
    import torch

    from leeps_drake.env import END_REASONS, LeepsEnv
    env_cfg = checkpoint.env_config
    cur = dataclasses.replace(env_cfg.curriculum, kinds=[kind], eval_difficulty=difficulty,
                              tile_refresh_episodes=1, kind_weights={})
    teacher = checkpoint.teacher
    std = teacher.actor_critic.log_std.detach().exp()
    noise = torch.Generator().manual_seed(seed)
    successes, traversed, distance, reasons = [], [], [], []
    round_ = 0
    while len(successes) < episodes:
        n = min(num_envs, episodes - len(successes))
        cfg = dataclasses.replace(env_cfg, num_envs=n, seed=seed + round_, curriculum=cur)
        env = LeepsEnv(cfg)
        obs = env.reset()
        finished = np.zeros(n, bool)
        while not finished.all():
            with torch.no_grad():
                a = teacher.act(teacher.normalize({g: obs[g] for g in teacher.obs_sizes}),
                                estimated_priv=False, adapted_latent=False)
                if stochastic:
                    a = a + std * torch.randn(a.shape, generator=noise)
            obs, _, done, _ = env.step(a.numpy())
            first = done & ~finished
            successes += env.last_success[first].tolist()
            traversed += env.last_traversed[first].tolist()
            distance += env.last_distance[first].tolist()
            reasons += [END_REASONS[r] for r in env.last_end_reason[first]]
            finished |= done
        round_ += 1
    return {"kind": kind, "difficulty": difficulty, "episodes": len(successes),
            "success": float(np.mean(successes)), "traversed": float(np.mean(traversed)),
            "median_distance": float(np.nanmedian(distance)) if np.isfinite(distance).any()
            else None,
            "ended": {r: reasons.count(r) / len(reasons) for r in END_REASONS if r in reasons}}


def _fmt(x) -> str:
    return "--" if x is None else f"{x:.2f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, required=True)
    ap.add_argument("--kinds", default=None, help="comma list; default: the run's kinds")
    ap.add_argument("--difficulties", default="0,0.5,1")
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--num-envs", type=int, default=8)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--stochastic", action="store_true",
                    help="add the policy's Gaussian noise to its mean action")
    args = ap.parse_args(argv)
    from leeps_drake.systems.policy import load_policy_checkpoint
    if not args.policy.is_file():
        raise SystemExit(f"evaluate.py: error: policy file {args.policy} does not exist")
    try:
        ckpt = load_policy_checkpoint(args.policy)
    except ValueError as e:
        raise SystemExit(f"evaluate.py: error: {e}")
    trained = {"iteration": ckpt.iteration, "samples": ckpt.samples}
    print(f"{args.policy}: iteration {trained['iteration']}, {trained['samples']} samples")
    kinds = args.kinds.split(",") if args.kinds else list(ckpt.env_config.curriculum.kinds)
    diffs = [float(d) for d in args.difficulties.split(",")]
    rows = []
    print("| kind | difficulty | episodes | success | traversed | median distance (m) | ended |\n"
          "|---|---|---|---|---|---|---|")
    for kind in kinds:
        for d in diffs:
            t0 = time.perf_counter()
            r = evaluate(ckpt, kind, d, args.episodes, args.num_envs,
                         stochastic=args.stochastic)
            r["wall_s"] = time.perf_counter() - t0
            rows.append(r)
            print(f"| {kind} | {d:.2f} | {r['episodes']} | {r['success']:.2f} | "
                  f"{r['traversed']:.2f} | {_fmt(r['median_distance'])} | "
                  + ", ".join(f"{k} {v:.2f}" for k, v in r["ended"].items()) + " |", flush=True)
    if args.out:
        args.out.write_text(json.dumps({"policy": str(args.policy), **trained,
                                        "stochastic": args.stochastic, "results": rows},
                                       indent=1))


if __name__ == "__main__":
    main()
