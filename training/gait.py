"""How a teacher or student checkpoint walks: per joint and per base axis, over its episodes.

    python -m training.gait --policy runs/teacher2/last.pt [--kind flat] [--difficulty 0]
        [--envs 8] [--seconds 3] [--skip 0.5] [--mirrored] [--out gait.json]

Runs --envs episodes of the deterministic policy (the Gaussian mean, as training/evaluate.py) on
fresh tiles of one kind and difficulty, and averages from --skip seconds in to --seconds:

* per joint: the mean and std of q - q_default [rad], the mean action [action units], the
  share of steps with the action beyond the range that moves its target
  (LeepsEnv.action_bounds: the clip or a joint limit) and with q beyond the soft joint limits
  (reward_params.soft_dof_pos_limit);
* the base: mean roll and pitch [rad] and forward speed [m/s];
* the mirror error: the mean over joints and steps of (mu(mirror(o)) - mirror(mu(o)))^2, PPO's
  mirror loss (ppo.mirror_loss_coef) on these states: 0 for a left-right symmetric policy (a
  teacher's only: a depth image has no mirror in the env's layout, so a student's is None).

--mirrored acts with the policy's mirror image, a -> mirror(mu(mirror(o))): with a correct mirror
it walks as well as the policy itself, with roll (and the legs' roles) swapped left for right.

A joint whose q has no spread and whose action lies beyond its bounds is a leg held on its stop;
a mean roll far from 0 is a lean. Episodes that end before --seconds count until they end.
"""
import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from training.provenance import code_version  # noqa: E402

GAIT_SEED = 123  # env seed, as training/evaluate.py's EVAL_SEED


def fixed_difficulty_env(checkpoint, kind: str, difficulty: float, envs: int, seed: int):
    """A LeepsEnv of `envs` envs on the checkpoint's env config with a fresh tile of one kind
    and difficulty every episode (the curriculum settings training/evaluate.py uses too)."""
    from leeps_drake.env import LeepsEnv
    cfg = checkpoint.env_config
    cur = dataclasses.replace(cfg.curriculum, kinds=[kind], eval_difficulty=difficulty,
                              tile_refresh_episodes=1, kind_weights={})
    return LeepsEnv(dataclasses.replace(cfg, num_envs=envs, seed=seed, curriculum=cur))


def episode_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of the tools that run a policy's episodes on one kind and difficulty."""
    ap.add_argument("--policy", type=Path, required=True)
    ap.add_argument("--kind", default="flat")
    ap.add_argument("--difficulty", type=float, default=0.0)
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=3.0)


def load_policy_or_exit(path: Path, tool: str, students: bool = False):
    """The checkpoint at path (systems/policy.load_policy_checkpoint; a student's too if the
    tool takes them), or SystemExit with one line naming the tool and the missing file."""
    from leeps_drake.systems.policy import load_policy_checkpoint
    if not path.is_file():
        raise SystemExit(f"{tool}: error: policy file {path} does not exist")
    return load_policy_checkpoint(path, students=students)


def gait(checkpoint, kind: str = "flat", difficulty: float = 0.0, envs: int = 8,
         seconds: float = 3.0, skip: float = 0.5, seed: int = GAIT_SEED,
         mirrored: bool = False) -> dict:
    """The statistics the module docstring lists, as a dict (joints keyed by name)."""
    import torch

    from leeps_drake import rewards as rew
    from leeps_drake.observations import quat_to_matrix, roll_pitch_of
    from leeps_drake.robot import DEFAULT_Q, JOINT_NAMES, Q_LOWER, Q_UPPER
    from training.mirror import ObservationMirror
    if not 0.0 <= skip < seconds:
        raise ValueError(f"need 0 <= skip < seconds, got skip {skip}, seconds {seconds}")
    from training.evaluate import PolicyActor
    student = checkpoint.kind == "student"
    if student and mirrored:
        raise ValueError("--mirrored needs a teacher: a student's depth image has no mirror")
    cfg = checkpoint.env_config
    env = fixed_difficulty_env(checkpoint, kind, difficulty, envs, seed)
    teacher = checkpoint.teacher
    lo_a, hi_a = env.action_bounds
    lo_q, hi_q = rew.soft_joint_limits(Q_LOWER, Q_UPPER, cfg.reward_params.soft_dof_pos_limit)
    if student:
        actor = PolicyActor(checkpoint, envs, None)
    else:
        mirror = ObservationMirror(env.mirror, teacher.obs_sizes, teacher.obs_sizes,
                                   env.num_actions)
        if teacher.normalizer is not None:
            mirror.set_normalization(*teacher.normalizer.affine(), teacher.normalizer.clip)
    obs = env.reset()
    alive = np.ones(envs, bool)
    dq, act, base = [], [], []  # per kept step: (N, 12), (N, 12), (N, 3); NaN once ended
    mirror_sq = []  # per kept step: (N,) mean over joints of the squared mirror error
    for step in range(int(round(seconds / cfg.control_dt))):
        if student:
            a, err = actor.act(obs), np.full(envs, np.nan)
        else:
            with torch.no_grad():
                o = {g: torch.as_tensor(x) for g, x in
                     teacher.normalize({g: obs[g] for g in teacher.obs_sizes}).items()}
                a_t = teacher.act(o, estimated_priv=False, adapted_latent=False)
                a_m = teacher.act(mirror.observations(o), estimated_priv=False,
                                  adapted_latent=False)
                err = (a_m - mirror.actions(a_t)).square().mean(-1).numpy()
                a = (mirror.actions(a_m) if mirrored else a_t).numpy()
        if step * cfg.control_dt >= skip - 1e-9:
            q, v = env.q_full, env.v_full
            roll, pitch = roll_pitch_of(quat_to_matrix(q[:, 0:4]))
            keep = np.where(alive[:, None], 1.0, np.nan)
            dq.append((q[:, 7:] - DEFAULT_Q) * keep)  # q_full: base pose (7), joints (12)
            act.append(a * keep)
            mirror_sq.append(np.where(alive, err, np.nan))
            base.append(np.stack([roll, pitch, v[:, 3]], axis=1) * keep)
        obs, _, done, _ = env.step(a)
        if student:
            actor.ended(done)
        alive &= ~done
    dq, act, base = np.array(dq), np.array(act), np.array(base)
    q = dq + DEFAULT_Q
    valid = np.isfinite(dq)
    share = lambda m: (m & valid).sum(axis=(0, 1)) / valid.sum(axis=(0, 1))  # noqa: E731
    beyond_a = share((act > hi_a) | (act < lo_a))
    beyond_q = share((q > hi_q) | (q < lo_q))
    joints = {n: {"dq_mean": float(np.nanmean(dq[..., j])), "dq_std": float(np.nanstd(dq[..., j])),
                  "action_mean": float(np.nanmean(act[..., j])),
                  "action_saturated": float(beyond_a[j]), "beyond_soft_limit": float(beyond_q[j])}
              for j, n in enumerate(JOINT_NAMES)}
    return {"kind": kind, "difficulty": difficulty, "envs": envs, "seconds": seconds,
            "skip": skip, "seed": seed, "mirrored": mirrored, "joints": joints,
            "roll_mean": float(np.nanmean(base[..., 0])),
            "pitch_mean": float(np.nanmean(base[..., 1])),
            "forward_speed": float(np.nanmean(base[..., 2])),
            "mirror_error": None if student else float(np.nanmean(np.array(mirror_sq)))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    episode_arguments(ap)
    ap.add_argument("--skip", type=float, default=0.5)
    ap.add_argument("--mirrored", action="store_true",
                    help="act with the policy's mirror image (checks the mirror)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    code = code_version()  # as imported (training/provenance.py)
    try:
        ckpt = load_policy_or_exit(args.policy, "gait.py", students=True)
        r = gait(ckpt, args.kind, args.difficulty, args.envs, args.seconds, args.skip,
                 mirrored=args.mirrored)
    except ValueError as e:
        raise SystemExit(f"gait.py: error: {e}")
    print(f"{args.policy}: iteration {ckpt.iteration}; {args.kind} d = {args.difficulty}, "
          f"{args.envs} episodes, t = {args.skip}-{args.seconds} s"
          + (", the policy's mirror image" if args.mirrored else ""))
    mirror = ("--" if r["mirror_error"] is None else f"{r['mirror_error']:.3f} (mean squared "
              "action units)")
    print(f"base: roll {r['roll_mean']:+.2f} rad, pitch {r['pitch_mean']:+.2f} rad, forward "
          f"{r['forward_speed']:.2f} m/s; mirror error {mirror}")
    print("| joint | q - q_default mean | std | action mean | action saturated | beyond soft "
          "limit |\n|---|---|---|---|---|---|")
    for n, j in r["joints"].items():
        print(f"| {n} | {j['dq_mean']:+.3f} | {j['dq_std']:.3f} | {j['action_mean']:+.2f} | "
              f"{j['action_saturated']:.2f} | {j['beyond_soft_limit']:.2f} |")
    if args.out:
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps({"policy": str(args.policy), "iteration": ckpt.iteration,
                                   "code": code, **r}, indent=1))
        tmp.replace(args.out)


if __name__ == "__main__":
    main()
