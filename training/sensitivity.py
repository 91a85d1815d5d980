"""How much a teacher's action depends on each observation group it is given.

    python -m training.sensitivity --policy runs/teacher2/teacher.pt [--kind stairs]
        [--difficulty 0.5] [--envs 8] [--seconds 3] [--seed 0] [--out sensitivity.json]

Runs --envs episodes of the deterministic policy (the Gaussian mean, with the true x^p_t and
z_t, as training/gait.py) on fresh tiles of one kind and difficulty and keeps every step's
normalized observations. Then, one group at a time, it gives each kept state another kept
state's values of that group (a random permutation of the rows) and prints the mean |change|
of the action [action units] and its ratio to the mean |action|: 0 for a group the actor
ignores (the history only feeds the estimator and the adaptation module here) or one that is
the same in every state (the apex dots under open sky). For the factor
group it also prints the spread of the factor latent z_t over the states: a factor encoder that
has collapsed to a constant leaves the actor blind to mass, motor strength, friction and
latency, whatever their values.
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from training.gait import (episode_arguments, fixed_difficulty_env,  # noqa: E402
                           load_policy_or_exit)


def sensitivity(checkpoint, kind: str = "flat", difficulty: float = 0.0, envs: int = 8,
                seconds: float = 3.0, seed: int = 0) -> dict:
    """{group: {"change": mean |delta action|, "ratio": that / mean |action|}, plus
    "z_std" (mean over latent dims of the std of z_t over the states; None without a factor
    encoder), "states", "action_abs"}."""
    import torch

    cfg = checkpoint.env_config
    env = fixed_difficulty_env(checkpoint, kind, difficulty, envs, seed)
    teacher = checkpoint.teacher
    groups = list(teacher.obs_sizes)
    obs = env.reset()
    kept = {g: [] for g in groups}
    alive = np.ones(envs, bool)
    for _ in range(int(round(seconds / cfg.control_dt))):
        with torch.no_grad():
            o = {g: torch.as_tensor(x) for g, x in
                 teacher.normalize({g: obs[g] for g in groups}).items()}
            a = teacher.act(o, estimated_priv=False, adapted_latent=False).numpy()
        for g in groups:
            kept[g].append(o[g][torch.from_numpy(alive)].clone())
        obs, _, done, _ = env.step(a)
        alive &= ~done
        if not alive.any():
            break
    states = {g: torch.cat(v) for g, v in kept.items()}
    n = len(states[groups[0]])
    if n < 2:
        raise ValueError(f"only {n} state(s) kept: raise --seconds or --envs")
    gen = torch.Generator().manual_seed(seed)
    out = {"states": n}
    with torch.no_grad():
        base = teacher.act(states, estimated_priv=False, adapted_latent=False)
        out["action_abs"] = float(base.abs().mean())
        for g in groups:
            shuffled = dict(states, **{g: states[g][torch.randperm(n, generator=gen)]})
            change = (teacher.act(shuffled, estimated_priv=False, adapted_latent=False)
                      - base).abs().mean()
            out[g] = {"change": float(change), "ratio": float(change) / out["action_abs"]}
        ac = getattr(teacher, "actor_critic", None)
        has_z = ac is not None and getattr(ac, "factor_encoder", None) is not None
        out["z_std"] = float(ac.encode_factors(states).std(0).mean()) if has_z else None
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    episode_arguments(ap)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    try:
        ckpt = load_policy_or_exit(args.policy, "sensitivity.py")
        r = sensitivity(ckpt, args.kind, args.difficulty, args.envs, args.seconds, args.seed)
    except ValueError as e:
        raise SystemExit(f"sensitivity.py: error: {e}")
    print(f"{args.policy}: iteration {ckpt.iteration}; {args.kind} d = {args.difficulty}, "
          f"{args.envs} episodes, {r['states']} states; mean |action| {r['action_abs']:.3f}")
    print("| group shuffled | mean abs change of the action | / mean abs action |\n|---|---|---|")
    for g in ckpt.teacher.obs_sizes:
        print(f"| {g} | {r[g]['change']:.2e} | {r[g]['ratio']:.4f} |")
    if r["z_std"] is not None:
        print(f"factor latent z_t: std over the states {r['z_std']:.2e} (mean over its dims)")
    if args.out:
        args.out.write_text(json.dumps({"policy": str(args.policy), "iteration": ckpt.iteration,
                                        "kind": args.kind, "difficulty": args.difficulty, **r},
                                       indent=1))


if __name__ == "__main__":
    main()
