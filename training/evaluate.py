"""Success rates of a teacher or student checkpoint per terrain kind and difficulty (Fig. 4).

    python training/evaluate.py --policy runs/teacher/last.pt [--kinds flat,stairs]
        [--difficulties 0,0.5,1] [--episodes 16] [--stochastic] [--out runs/teacher/eval.json]
        [--episodes-out runs/teacher/eval_episodes.jsonl] [--set "{env yaml}"]

Every episode runs the deterministic policy (a teacher's Gaussian mean, on the privileged
latent; a student (training/train_student.py) on its depth frames and proprioception, its GRU
state zeroed at the episode start) in the training env with its domain randomization, on a
fresh tile at the given difficulty, one episode per env; --stochastic adds a teacher's Gaussian
noise to that mean. Success = the episode
runs to its time limit and the base ends within the env's success_radius (0.5 m) of the target
(since 2026-12-20; before, a fall next to the target counted too). Prints a markdown table (with the median
final distance to the target and why episodes ended: the time limit, a broken simulation, or
a termination cause) and writes JSON; --episodes-out adds one JSON line per episode (how, when
and where it ended, peak speed and tilt, mean tilt, its randomization, its round and env:
EPISODE_FIELDS), the figures to find out why a terrain stalls. The JSON records the code it ran
(training/provenance.py: the commit, and whether the env code had uncommitted changes). --set merges YAML over the checkpoint's env config, to evaluate
the same policy under other settings (e.g. "{scene: {physics: {time_step: 0.01}}}"); the
evaluation sets num_envs, seed and the curriculum itself, and keys that change the observation
sizes (control_dt, history_length, scan) do not fit the policy.

The episodes are drawn in rounds of --num-envs envs (round r: env seed --seed + r, EVAL_SEED by
default), so two evaluations see the same episodes only with the same --num-envs and --seed (the
first k episodes of a run with more --episodes are those of one with k); the JSON records
num_envs and seed. A checkpoint picked for its scores on the default seeds is best confirmed on
fresh episodes: a --seed whose rounds miss EVAL_SEED's (123 to 123 + rounds - 1).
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


from training.provenance import code_version  # noqa: E402

EVAL_SEED = 123  # env seed of the first round of envs


def evaluate(checkpoint, kind: str, difficulty: float, episodes: int, num_envs: int,
             seed: int = EVAL_SEED, stochastic: bool = False,
             details: list | None = None, track=None) -> dict:
    """The first episode of every env counts (envs that fail early would otherwise finish
    more episodes than the ones that run the full 8 s). stochastic: add the policy's Gaussian
    noise to its mean action. details: if given, receives one dict per episode, made by `track`
    (a class: track(env) before a round, .before_step(env) before each step, .row(env, i, kind,
    difficulty, END_REASONS) when env i's first episode ends); by default _EpisodeTrack's
    EPISODE_FIELDS."""
    import torch

    from leeps_drake.env import END_REASONS, LeepsEnv
    env_cfg = checkpoint.env_config
    cur = dataclasses.replace(env_cfg.curriculum, kinds=[kind], eval_difficulty=difficulty,
                              tile_refresh_episodes=1, kind_weights={})
    if stochastic and checkpoint.kind == "student":
        raise ValueError("a student acts deterministically: --stochastic is for teachers")
    noise = torch.Generator().manual_seed(seed)
    successes, traversed, distance, reasons = [], [], [], []
    round_ = 0
    while len(successes) < episodes:
        n = min(num_envs, episodes - len(successes))
        cfg = dataclasses.replace(env_cfg, num_envs=n, seed=seed + round_, curriculum=cur)
        env = LeepsEnv(cfg)
        obs = env.reset()
        actor = PolicyActor(checkpoint, n, noise if stochastic else None)
        finished = np.zeros(n, bool)
        if details is not None:
            tracker = (track or _EpisodeTrack)(env)
        while not finished.all():
            if details is not None:
                tracker.before_step(env)
            obs, _, done, _ = env.step(actor.act(obs))
            actor.ended(done)
            first = done & ~finished
            successes += env.last_success[first].tolist()
            traversed += env.last_traversed[first].tolist()
            distance += env.last_distance[first].tolist()
            reasons += [END_REASONS[r] for r in env.last_end_reason[first]]
            if details is not None:
                details += [{**tracker.row(env, i, kind, difficulty, END_REASONS),
                             "round": round_, "env": int(i)} for i in np.flatnonzero(first)]
            finished |= done
        round_ += 1
    return {"kind": kind, "difficulty": difficulty, "episodes": len(successes),
            "success": float(np.mean(successes)), "traversed": float(np.mean(traversed)),
            "median_distance": float(np.nanmedian(distance)) if np.isfinite(distance).any()
            else None,
            "ended": {r: reasons.count(r) / len(reasons) for r in END_REASONS if r in reasons}}


class PolicyActor:
    """The checkpoint's actions on the env's raw observations: a teacher's (with `noise`, its
    Gaussian noise too), or a student's with a GRU state per env."""

    def __init__(self, checkpoint, num_envs: int, noise):
        self.ck, self.noise = checkpoint, noise
        if checkpoint.kind == "student":
            self.hidden = checkpoint.student.initial_hidden(num_envs)

    def act(self, obs) -> np.ndarray:
        import torch
        ck = self.ck
        if ck.kind == "teacher":
            return ck.teacher.act_on_env(obs, self.noise).numpy()
        raw = {g: obs[g] for g in ck.student.input_groups}
        norm = ck.normalizer.normalize(raw) if ck.normalizer is not None else raw
        with torch.no_grad():
            a, self.hidden = ck.student({g: torch.as_tensor(x) for g, x in norm.items()},
                                        self.hidden)
        return a.numpy()

    def ended(self, done) -> None:
        if self.ck.kind == "student" and done.any():
            from leeps_drake.policies.depth_backbone import mask_hidden
            import torch
            self.hidden = mask_hidden(self.hidden, torch.from_numpy(done))


EPISODE_FIELDS = {
    "kind": "terrain kind",
    "difficulty": "d",
    "success": "ended at the time limit within success_radius of the target",
    "ended": "END_REASONS entry",
    "traversed": "fraction of the course",
    "distance": "[m] base to target at the end",
    "t_end": "[s] episode length",
    "x_end": "[m] base x at the end (tile frame: start point 0, first obstacle at 1.5)",
    "z_end": "[m] base z at the end",
    "speed_end": "[m/s] horizontal base speed at the end",
    "speed_max": "[m/s] peak horizontal base speed over the episode, its end included",
    "speed_approach": "[m/s] mean horizontal base speed of the states with the base x in "
                      "[1.0, 1.5) m, the last 0.5 m before the first obstacle (None if never "
                      "there): how fast the robot met it",
    "roll_max": "[rad] peak |Euler roll|, likewise",
    "pitch_max": "[rad] peak |Euler pitch|, likewise",
    "roll_mean": "[rad] mean Euler roll (signed) of the states before each step (the end "
                 "state left out): a constant lean",
    "pitch_mean": "[rad] mean Euler pitch (signed), likewise",
    "friction": "the episode's friction",
    "motor_strength": "mean of its 12 motor strength scales",
    "latency": "[control steps] its action latency",
    "added_mass": "[kg] its added trunk mass",
    "round": "its round of envs (env seed --seed + round)",
    "env": "its env in that round: (round, env) pairs episodes across evaluations",
}


def _finite(x: float) -> float | None:
    """x, or None where it is not finite (strict JSON has no NaN)."""
    return float(x) if np.isfinite(x) else None


class _EpisodeTrack:
    """Per-env peaks and mean tilt of the running first episode, for evaluate(details=...)."""

    def __init__(self, env):
        n = env.num_envs
        # Drawn at the reset that began the first episode (later resets draw new ones).
        self.factors = (env.friction.copy(), env.motor_strength.mean(axis=1), env.latency.copy(),
                        env.added_mass.copy())
        self.steps = np.zeros(n, int)
        self.peak = np.zeros((n, 3))  # speed, |roll|, |pitch|
        self.tilt_sum = np.zeros((n, 2))  # signed roll, pitch summed over the steps
        self.approach = np.zeros((n, 2))  # speed summed, states counted with x in APPROACH

    @staticmethod
    def _now(q, v) -> np.ndarray:
        """(N, 3) horizontal speed, roll, pitch (signed) of states q (N, 19), v (N, 18)."""
        from leeps_drake.observations import quat_to_matrix, roll_pitch_of
        roll, pitch = roll_pitch_of(quat_to_matrix(q[:, 0:4]))
        return np.stack([np.linalg.norm(v[:, 3:5], axis=1), roll, pitch], axis=1)

    APPROACH = (1.0, 1.5)  # [m] base x (tile frame) of the last 0.5 m before the obstacle

    def before_step(self, env):
        now = self._now(env.q_full, env.v_full)
        self.tilt_sum += now[:, 1:]
        x = env.q_full[:, 4]
        near = (x >= self.APPROACH[0]) & (x < self.APPROACH[1])
        self.approach[:, 0] += np.where(near, now[:, 0], 0.0)
        self.approach[:, 1] += near
        np.maximum(self.peak, np.abs(now), out=self.peak)
        self.steps += 1

    def row(self, env, i, kind, difficulty, reasons) -> dict:
        """Episode i's record, right after the step that ended it (env.last_end_state)."""
        nq = env.q_full.shape[1]
        end = env.last_end_state[i:i + 1]
        q, v = end[:, :nq], end[:, nq:]
        now = np.abs(self._now(q, v)[0])
        speed, roll, pitch = np.maximum(self.peak[i], now)
        roll_mean, pitch_mean = self.tilt_sum[i] / max(self.steps[i], 1)
        mu, ms, lat, mass = (float(f[i]) for f in self.factors)
        total, count = self.approach[i]
        approach = total / count if count else None
        return {"kind": kind, "difficulty": difficulty, "success": bool(env.last_success[i]),
                "ended": reasons[env.last_end_reason[i]],
                "traversed": _finite(env.last_traversed[i]),
                "distance": _finite(env.last_distance[i]),
                "t_end": round(float(self.steps[i] * env.cfg.control_dt), 6),
                "x_end": _finite(q[0, 4]), "z_end": _finite(q[0, 6]),
                "speed_end": _finite(now[0]), "speed_max": _finite(speed),
                "speed_approach": None if approach is None else _finite(approach),
                "roll_max": _finite(roll), "pitch_max": _finite(pitch),
                "roll_mean": _finite(roll_mean), "pitch_mean": _finite(pitch_mean),
                "friction": mu, "motor_strength": ms, "latency": int(lat), "added_mass": mass}


def _fmt(x) -> str:
    return "--" if x is None else f"{x:.2f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, required=True)
    ap.add_argument("--kinds", default=None, help="comma list; default: the run's kinds")
    ap.add_argument("--difficulties", default="0,0.5,1")
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--num-envs", type=int, default=8)
    ap.add_argument("--seed", type=int, default=EVAL_SEED,
                    help=f"env seed of the first round of envs (default {EVAL_SEED}, the seed "
                         "every committed evaluation used; another gives fresh episodes)")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--stochastic", action="store_true",
                    help="add the policy's Gaussian noise to its mean action")
    ap.add_argument("--episodes-out", type=Path, default=None,
                    help="write one JSON line per episode (how and where it ended, peak speed "
                         "and tilt, mean tilt, the episode's randomization) to this file")
    ap.add_argument("--set", dest="overrides", default=None,
                    help="YAML merged over the checkpoint's env config (EnvConfig keys; "
                         "num_envs, seed and curriculum are set by the evaluation)")
    args = ap.parse_args(argv)
    from leeps_drake.checks import check_number
    from leeps_drake.systems.policy import load_policy_checkpoint
    from leeps_drake.terrain.generators import GENERATORS
    if not args.policy.is_file():
        raise SystemExit(f"evaluate.py: error: policy file {args.policy} does not exist")
    try:
        ckpt = load_policy_checkpoint(args.policy, args.overrides, students=True)
        if args.stochastic and ckpt.kind == "student":
            raise ValueError("a student acts deterministically: --stochastic is for teachers")
    except ValueError as e:
        raise SystemExit(f"evaluate.py: error: {e}")
    code = code_version()  # as imported (training/provenance.py)
    trained = {"iteration": ckpt.iteration, "samples": ckpt.samples}
    print(f"{args.policy}: iteration {trained['iteration']}, {trained['samples']} samples")
    kinds = args.kinds.split(",") if args.kinds else list(ckpt.env_config.curriculum.kinds)
    try:  # the whole grid's arguments, before its first cell runs
        try:
            diffs = [float(d) for d in args.difficulties.split(",")]
        except ValueError:
            raise ValueError(f"--difficulties must be a comma list of numbers in [0, 1], got "
                             f"{args.difficulties!r}") from None
        for d in diffs:
            check_number("--difficulties", d, low=0.0, high=1.0)
        check_number("--episodes", args.episodes, low=1, integer=True)
        check_number("--num-envs", args.num_envs, low=1, integer=True)
        unknown = [k for k in kinds if k not in GENERATORS]
        if unknown:
            raise ValueError(f"unknown terrain kind(s) {', '.join(unknown)} in --kinds; known: "
                             f"{', '.join(GENERATORS)}")
    except ValueError as e:
        raise SystemExit(f"evaluate.py: error: {e}")
    rows, episode_rows = [], []
    print("| kind | difficulty | episodes | success | traversed | median distance (m) | ended |\n"
          "|---|---|---|---|---|---|---|")
    for kind in kinds:
        for d in diffs:
            t0 = time.perf_counter()
            details = [] if args.episodes_out else None
            r = evaluate(ckpt, kind, d, args.episodes, args.num_envs, seed=args.seed,
                         stochastic=args.stochastic, details=details)
            if details is not None:
                episode_rows += details
            r["wall_s"] = time.perf_counter() - t0
            rows.append(r)
            print(f"| {kind} | {d:.2f} | {r['episodes']} | {r['success']:.2f} | "
                  f"{r['traversed']:.2f} | {_fmt(r['median_distance'])} | "
                  + ", ".join(f"{k} {v:.2f}" for k, v in r["ended"].items()) + " |", flush=True)
    if args.episodes_out:
        tmp = args.episodes_out.with_name(args.episodes_out.name + ".tmp")
        tmp.write_text("".join(json.dumps(e) + "\n" for e in episode_rows))
        tmp.replace(args.episodes_out)
    if args.out:
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps({"policy": str(args.policy), **trained,
                                   "stochastic": args.stochastic, "num_envs": args.num_envs,
                                   "seed": args.seed, "overrides": args.overrides,
                                   "code": code, "results": rows}, indent=1))
        tmp.replace(args.out)


if __name__ == "__main__":
    main()
