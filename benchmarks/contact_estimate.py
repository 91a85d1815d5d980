"""How the env's foot-force estimate (contacts.py) compares with ContactResults under a teacher.

    python benchmarks/contact_estimate.py [--policy runs/teacher2/teacher.pt] [--envs 20]
        [--steps 400] [--robots-per-world 10]

One training worker's envs (worker 0's kinds and levels from the checkpoint, actions sampled
from the teacher's Gaussian, auto-resets) with `exact_contacts` on, so that every env-step's foot
forces and body contacts come from ContactResults. After each step the estimate is computed from
the same step's generalized contact forces and start state, as LeepsEnv._read_contacts does.
Printed over env-steps after 20 warm-up steps (foot-force errors leave out the env-steps that end
an episode: the reset zeroes the env's foot forces):
- how often the estimate's residual exceeds contact_tolerance (the env then reads
  ContactResults: its fallback rate), overall and per kind;
- for the env-steps it accepts (residual <= tolerance) with no body contact, the largest error of
  a foot force against ContactResults;
- for the env-steps in which ContactResults shows a trunk, thigh or calf touching, how many the
  estimate accepts as feet-only: the env then reports no body contact, and the load goes to the
  feet;
- for the fallbacks with no body contact, the residual and foot-force error, and what accepting
  them below a larger tolerance would accept.
This is not a timing: it runs beside training. `foot_contact.py` asks the neighbouring question,
per kind at its mean training level: why env-steps go to ContactResults (two terrain pieces under
a foot, sunk feet); this asks what the env gets when they do not.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import torch  # before pydrake, as train.py imports them
import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from leeps_drake import observations as obs_mod  # noqa: E402
from leeps_drake.contacts import foot_forces_from_generalized  # noqa: E402
from leeps_drake.env import LeepsEnv  # noqa: E402

WARMUP = 20


def collect(ckpt, curriculum_state, num_envs: int, robots_per_world: int, steps: int,
            seed: int = 0) -> dict[str, np.ndarray]:
    """(per env-step arrays: kind, residual, trunk and leg contact (ContactResults), the
    estimate's largest foot-force error [N] (NaN where the step ended an episode)), and the
    contact tolerance."""
    cfg = dataclasses.replace(ckpt.env_config, num_envs=num_envs,
                              robots_per_world=robots_per_world, exact_contacts=True)
    env = LeepsEnv(cfg, env_ids=np.arange(num_envs))
    n = min(num_envs, len(curriculum_state["levels"]))
    env.curriculum.kind_index[:n] = curriculum_state["kind_index"][:n]
    env.curriculum.levels[:n] = curriculum_state["levels"][:n]
    noise = torch.Generator().manual_seed(seed)
    obs = env.reset()
    out = {k: [] for k in ("kind", "residual", "trunk", "leg", "error")}  # error NaN: reset
    for i in range(WARMUP + steps):
        kinds = [env.curriculum.kind_of(k) for k in range(num_envs)]  # of this step's episodes
        obs, _, done, _ = env.step(ckpt.teacher.act_on_env(obs, noise).numpy())
        if i < WARMUP:
            continue
        q0 = env._q_start  # the step's start state, as _read_contacts uses it
        f, r = foot_forces_from_generalized(env._tau_contact.copy(),
                                            obs_mod.quat_to_matrix(q0[:, 0:4]),
                                            q0[:, env._qi], env._vi)
        out["kind"].append(kinds)
        out["residual"].append(r)
        out["trunk"].append(env.body_contact[:, 0].copy())
        out["leg"].append(env.body_contact[:, 1].copy())
        # A reset zeroes the env's foot forces (LeepsEnv._reset_envs): no error for those.
        out["error"].append(np.where(done, np.nan, np.abs(f - env.foot_force).max(axis=(1, 2))))
    arrays = {k: np.concatenate([np.asarray(x) for x in v]) for k, v in out.items()}
    return arrays, cfg.contact_tolerance


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=REPO / "runs/teacher2/teacher.pt")
    ap.add_argument("--envs", type=int, default=20)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--robots-per-world", type=int, default=10)
    args = ap.parse_args(argv)
    if args.steps < 1 or args.envs < 1:
        raise SystemExit("contact_estimate.py: error: --steps and --envs must be >= 1")
    if not args.policy.is_file():
        raise SystemExit(f"contact_estimate.py: error: policy file {args.policy} does not exist")
    torch.set_num_threads(1)  # as in a rollout worker
    from leeps_drake.systems.policy import load_policy_checkpoint
    from training.checkpoint import load_checkpoint
    ckpt = load_policy_checkpoint(args.policy)
    state = load_checkpoint(args.policy, "teacher")["extra"]["curriculum"][0]
    d, tol = collect(ckpt, state, args.envs, args.robots_per_world, args.steps)
    r, err, kind = d["residual"], d["error"], d["kind"]
    body = d["trunk"] | d["leg"]
    fallback = ~(r <= tol)
    accepted = ~fallback & ~body
    def pct(x, p):
        x = x[np.isfinite(x)]
        return np.percentile(x, p).round(2) if len(x) else "-"
    print(f"{args.policy} (iteration {ckpt.iteration}); {args.envs} envs, {args.steps} steps "
          f"after {WARMUP}, sampled actions: {len(r)} env-steps; contact_tolerance {tol} N")
    print(f"fallback (residual > tolerance): {fallback.mean():.3f} of env-steps; a body touches "
          f"(ContactResults) in {body.mean():.3f}, in {body[fallback].mean():.3f} of the "
          f"fallbacks")
    print(f"accepted, no body contact ({accepted.mean():.3f} of env-steps): largest foot-force "
          f"error [N] median / 99th percentile / max {pct(err[accepted], [50, 99, 100])}")
    missed = body & ~fallback
    print(f"body contact accepted as feet-only: {missed.sum()} of {body.sum()} env-steps "
          f"({missed.sum() / max(body.sum(), 1):.3f}); trunk {(missed & d['trunk']).sum()} of "
          f"{d['trunk'].sum()}, thigh or calf {(missed & d['leg']).sum()} of {d['leg'].sum()}; "
          f"their largest foot-force error [N] median / max {pct(err[missed], [50, 100])}")
    spare = fallback & ~body
    print(f"fallbacks with no body contact ({spare.mean():.3f} of env-steps): residual [N] "
          f"median / 90th / 99th {pct(r[spare], [50, 90, 99])}, largest foot-force error [N] "
          f"{pct(err[spare], [50, 90, 99])}")
    for t2 in (1.0, 2.0, 5.0):
        take = ~(r <= tol) & (r <= t2)
        print(f"  a tolerance of {t2} N would also accept {(take & ~body).mean():.3f} of "
              f"env-steps (largest foot-force error 99th percentile "
              f"{pct(err[take & ~body], 99)} N) and {(take & body).sum()} more body-contact "
              f"env-steps")
    print(f"{'kind':16s} {'env-steps':>9} {'fallback':>8} {'body':>6} {'missed':>7}")
    for k in sorted(set(kind)):
        m = kind == k
        print(f"{k:16s} {m.sum():9d} {fallback[m].mean():8.2f} {body[m].mean():6.2f} "
              f"{(missed & m).sum():4d}/{(body & m).sum()}")


if __name__ == "__main__":
    main()
