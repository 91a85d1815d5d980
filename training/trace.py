"""Per-step traces of a teacher's episodes on one terrain: how each failure happened.

    python -m training.trace --policy runs/teacher2/teacher.pt --kind tunnel --difficulty 0.44
        [--episodes 16] [--num-envs 8] [--seed 123] [--last 20] [--out trace.json]

training/evaluate.py runs the episodes (the same rounds of --num-envs envs from --seed, the
deterministic policy, the first episode of each env), so a trace explains a row of its
--episodes-out file. Prints, per episode, how and where it ended and, for the first tile, the
boxes that stand out (raised or overhead, x extent and top or underside); for each failure the
last --last states before its end: time, base position, roll, pitch, horizontal velocity, the
feet's x and z, their contact force norms and the trunk / leg contact flags (the end state's
feet are not known: nan). --out writes every state of every episode (JSON: one object per
episode, "trace" rows in the printed column order).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from training.evaluate import EVAL_SEED, evaluate  # noqa: E402

COLUMNS = (["t", "x", "y", "z", "roll", "pitch", "vx", "vy"]
           + [f"{leg}_{a}" for leg in ("FL", "FR", "RL", "RR") for a in ("x", "y", "z")]
           + [f"{leg}_force" for leg in ("FL", "FR", "RL", "RR")] + ["trunk", "legs"])


def _state_rows(t, q, v, foot_pos, foot_force, body_contact) -> np.ndarray:
    """(N, len(COLUMNS)) rows of N states: times t (N,), q (N, 19), v (N, 18), the feet's
    positions (N, 4, 3) and forces (N, 4, 3), body contact flags (N, 2)."""
    from leeps_drake.observations import quat_to_matrix, roll_pitch_of
    roll, pitch = roll_pitch_of(quat_to_matrix(q[:, 0:4]))
    n = len(q)
    return np.concatenate([np.reshape(t, (n, 1)), q[:, 4:7], roll[:, None], pitch[:, None],
                           v[:, 3:5], np.reshape(foot_pos, (n, 12)),
                           np.linalg.norm(foot_force, axis=2),
                           np.asarray(body_contact, float)], axis=1)


def standout_boxes(tile, ground_tol: float = 0.01) -> list[tuple[float, float, float, str]]:
    """(x0, x1, z, what) of the tile's boxes that rise above the ground (their top) or float
    over it (their underside), merged by equal x extent and z."""
    from leeps_drake.terrain.heightmap import box_corners
    out = set()
    for c, s, R in zip(tile.box_centers, tile.box_sizes, tile.box_rotations):
        corners = box_corners(c, s, R)
        lo, hi = corners.min(0), corners.max(0)
        if lo[2] > ground_tol:
            out.add((round(lo[0], 2), round(hi[0], 2), round(lo[2], 3), "underside"))
        elif hi[2] > ground_tol:
            out.add((round(lo[0], 2), round(hi[0], 2), round(hi[2], 3), "top"))
    return sorted(out)


class _TraceTrack:
    """evaluate()'s per-episode tracker for traces: every state of each env's first episode."""

    def __init__(self, env):
        self.tiles = list(env.tiles)  # drawn at the reset that began the first episodes
        self.rows: list[list[np.ndarray]] = [[] for _ in range(env.num_envs)]

    def before_step(self, env):
        now = _state_rows(env.t, env.q_full, env.v_full, env.foot_pos, env.foot_force,
                          env.body_contact)
        for rows, r in zip(self.rows, now):
            rows.append(r)

    def row(self, env, i, kind, difficulty, reasons) -> dict:
        # The end state; the env has reset since, so its feet are unknown (NaN), and its
        # contact flags are those of the step that ended it.
        nq = env.q_full.shape[1]
        end = env.last_end_state[i:i + 1]
        last = _state_rows(self.rows[i][-1][0] + env.cfg.control_dt, end[:, :nq], end[:, nq:],
                           np.full((1, 4, 3), np.nan), np.full((1, 4, 3), np.nan),
                           env.body_contact[i:i + 1])[0]
        rows = np.array(self.rows[i] + [last]).round(4).tolist()
        return {"kind": kind, "difficulty": difficulty, "success": bool(env.last_success[i]),
                "ended": reasons[env.last_end_reason[i]], "boxes": standout_boxes(self.tiles[i]),
                "trace": [[None if np.isnan(x) else x for x in r] for r in rows]}


def trace(checkpoint, kind: str, difficulty: float, episodes: int, num_envs: int,
          seed: int = EVAL_SEED) -> list[dict]:
    """evaluate()'s episodes, each with its trace."""
    out: list[dict] = []
    evaluate(checkpoint, kind, difficulty, episodes, num_envs, seed=seed, details=out,
             track=_TraceTrack)
    return out


def _print(episodes: list[dict], last: int) -> None:
    for k, e in enumerate(episodes):
        tr = np.array(e["trace"], dtype=float)
        print(f"episode {k}: {'success' if e['success'] else 'FAILED'}, "
              f"ended {e['ended']} at t {tr[-1, 0]:.2f} s, x {tr[-1, 1]:.2f} m, z {tr[-1, 3]:.2f}")
    tile = episodes[0]["boxes"] if episodes else []
    print("\nboxes that stand out on the first tile (x0, x1, z, what):",
          ", ".join(f"({a}, {b}, {z}, {w})" for a, b, z, w in tile[:16]))
    head = (f"{'t':>5} {'x':>5} {'y':>6} {'z':>5} {'roll':>5} {'pitch':>5} {'vx':>5} "
            f"{'vy':>5} | feet x FL FR RL RR    | feet z                 | force N"
            f"             | trunk legs")
    for k, e in enumerate(episodes):
        if e["success"]:
            continue
        print(f"\nepisode {k} ({e['ended']}), its last {last} states:")
        print(head)
        for r in np.array(e["trace"], dtype=float)[-last:]:
            feet = r[8:20].reshape(4, 3)
            print(f"{r[0]:5.2f} {r[1]:5.2f} {r[2]:6.2f} {r[3]:5.2f} {r[4]:5.2f} {r[5]:5.2f} "
                  f"{r[6]:5.2f} {r[7]:5.2f} | " + " ".join(f"{p[0]:5.2f}" for p in feet)
                  + " | " + " ".join(f"{p[2]:5.2f}" for p in feet) + " | "
                  + " ".join(f"{f:4.0f}" for f in r[20:24]) + f" | {int(r[24])} {int(r[25])}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, required=True)
    ap.add_argument("--kind", required=True)
    ap.add_argument("--difficulty", type=float, required=True)
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--num-envs", type=int, default=8)
    ap.add_argument("--seed", type=int, default=EVAL_SEED)
    ap.add_argument("--last", type=int, default=20, help="states printed before each failure")
    ap.add_argument("--out", type=Path, default=None, help="write every episode's trace (JSON)")
    args = ap.parse_args(argv)
    from leeps_drake.systems.policy import load_policy_checkpoint
    from leeps_drake.checks import check_number
    from leeps_drake.terrain.generators import GENERATORS
    if not args.policy.is_file():
        raise SystemExit(f"trace.py: error: policy file {args.policy} does not exist")
    if args.kind not in GENERATORS:
        raise SystemExit(f"trace.py: error: unknown terrain kind {args.kind!r}; known: "
                         f"{', '.join(GENERATORS)}")
    try:
        check_number("--difficulty", args.difficulty, low=0.0, high=1.0)
        check_number("--episodes", args.episodes, low=1, integer=True)
        check_number("--num-envs", args.num_envs, low=1, integer=True)
        ckpt = load_policy_checkpoint(args.policy)
    except ValueError as e:
        raise SystemExit(f"trace.py: error: {e}")
    episodes = trace(ckpt, args.kind, args.difficulty, args.episodes, args.num_envs, args.seed)
    print(f"{args.policy}: iteration {ckpt.iteration}; {args.kind} d = {args.difficulty}, "
          f"{sum(e['success'] for e in episodes)} of {len(episodes)} succeeded\n")
    _print(episodes, args.last)
    if args.out:
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps({"columns": COLUMNS, "episodes": episodes}))
        tmp.replace(args.out)


if __name__ == "__main__":
    main()
