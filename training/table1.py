"""Our Table I: the hardest critical dimension at which a checkpoint traverses each parkour terrain,
beside the LEEPS paper's A1 figures (its Table I).

    python -m training.table1 --policy runs/teacher2/teacher.pt [--kinds barrier,gap]
        [--step 0.1] [--episodes 16] [--threshold 0.5] [--patience 2] [--num-envs 8]
        [--seed 123] [--out runs/teacher2/table1.json]

Per kind, training/evaluate.py's episodes (deterministic policy, the training env's domain
randomization, one fresh tile per episode) at d = 0, step, 2 step, ... up to 1, until
`--patience` difficulties in a row fall below `--threshold`. A kind's row is the hardest d whose
success rate reaches the threshold and its critical dimension there (terrain/ranges.py: barrier
height, gap width, tunnel clearance, log width, the stepping stones' size and spacing, the rock
jumbles' highest rock, in cm to a millimetre), or "none" if no swept d reaches it. Success is evaluate.py's: the
episode runs to its time limit and ends within the env's success_radius of the target. The
paper's figures are the ones it reports for its A1 (cm); ours are measured on this env's
terrains, whose layouts are our own, so a row compares skill on like obstacles, not on the same
course. Prints the sweep as it goes and a markdown table; --out writes JSON (atomically).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from leeps_drake.terrain.ranges import RANGES, STONE_SPACING  # noqa: E402
from training.evaluate import EVAL_SEED, evaluate  # noqa: E402
from training.provenance import code_version  # noqa: E402

# The paper's LEEPS (Unitree A1) row of Table I, in its units.
PAPER = {"barrier": "75 cm", "gap": "100 cm", "tunnel": "17 cm", "log_bridge": "20 cm",
         "stepping_stones": "20 x 20 cm", "rock_jumbles": "traversed"}
KINDS = list(PAPER)


def dimension(kind: str, difficulty: float) -> str:
    """The kind's critical dimension at `difficulty`, in cm to one decimal (the stepping
    stones: size x spacing, as the paper writes them)."""
    cm = lambda r: f"{100.0 * r.at(difficulty):.1f}"  # noqa: E731
    if kind == "stepping_stones":
        return f"{cm(RANGES[kind])} x {cm(STONE_SPACING)} cm"
    return f"{cm(RANGES[kind])} cm"


def sweep(run, kind: str, step: float, threshold: float, patience: int) -> dict:
    """run(kind, d) -> evaluate's result dict, at d = 0, step, ... 1 until `patience` in a row
    fall below `threshold`. Returns the cells and the hardest d that reached it (None: none)."""
    n = int(round(1.0 / step))
    diffs = [min(1.0, round(k * step, 9)) for k in range(n + 1)]  # 0.3, not 0.30000000000000004
    if diffs[-1] < 1.0:
        diffs.append(1.0)
    cells, best, misses = [], None, 0
    for d in diffs:
        r = run(kind, d)
        cells.append(r)
        if r["success"] >= threshold:
            best, misses = d, 0
        else:
            misses += 1
            if misses >= patience:
                break
    return {"kind": kind, "hardest": best,
            "dimension": None if best is None else dimension(kind, best), "cells": cells}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, required=True)
    ap.add_argument("--kinds", default=",".join(KINDS),
                    help=f"comma list of {', '.join(KINDS)}")
    ap.add_argument("--step", type=float, default=0.1, help="difficulty step of the sweep")
    ap.add_argument("--episodes", type=int, default=16, help="episodes per difficulty")
    ap.add_argument("--threshold", type=float, default=0.5, help="success rate that counts")
    ap.add_argument("--patience", type=int, default=2,
                    help="stop a kind after this many difficulties in a row below threshold")
    ap.add_argument("--num-envs", type=int, default=8)
    ap.add_argument("--seed", type=int, default=EVAL_SEED)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    code = code_version()  # as imported (training/provenance.py)
    from leeps_drake.checks import check_number
    from leeps_drake.systems.policy import load_policy_checkpoint
    kinds = args.kinds.split(",")
    try:
        unknown = [k for k in kinds if k not in PAPER]
        if unknown:
            raise ValueError(f"unknown or non-parkour kind(s) {', '.join(map(repr, unknown))} "
                             f"in --kinds; known: {', '.join(KINDS)}")
        if len(set(kinds)) < len(kinds):
            raise ValueError(f"--kinds names a kind twice: {args.kinds}")
        check_number("--step", args.step, low=0.01, high=1.0)
        check_number("--episodes", args.episodes, low=1, integer=True)
        check_number("--threshold", args.threshold, low=0.0, high=1.0, low_open=True)
        check_number("--patience", args.patience, low=1, integer=True)
        check_number("--num-envs", args.num_envs, low=1, integer=True)
        if not args.policy.is_file():
            raise ValueError(f"policy file {args.policy} does not exist")
        if args.out is not None and not args.out.parent.is_dir():
            raise ValueError(f"--out {args.out}: its folder does not exist")
        ckpt = load_policy_checkpoint(args.policy, students=True)
    except ValueError as e:
        raise SystemExit(f"table1.py: error: {e}")
    print(f"{args.policy}: iteration {ckpt.iteration}, {ckpt.samples} samples; success >= "
          f"{args.threshold} over {args.episodes} episodes per difficulty", flush=True)

    def run(kind, d):
        t0 = time.perf_counter()
        r = evaluate(ckpt, kind, d, args.episodes, args.num_envs, seed=args.seed)
        r["wall_s"] = time.perf_counter() - t0
        print(f"  {kind} d = {d:.2f} ({dimension(kind, d)}): success {r['success']:.2f}",
              flush=True)
        return r

    rows = [sweep(run, k, args.step, args.threshold, args.patience) for k in kinds]
    print("\n| terrain | hardest d | ours | LEEPS paper (A1) |\n|---|---|---|---|")
    for r in rows:
        best = "none" if r["hardest"] is None else f"{r['hardest']:.2f}"
        print(f"| {r['kind']} | {best} | {r['dimension'] or '--'} | {PAPER[r['kind']]} |")
    if args.out:
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps({
            "policy": str(args.policy), "iteration": ckpt.iteration, "samples": ckpt.samples,
            "threshold": args.threshold, "episodes": args.episodes, "step": args.step,
            "patience": args.patience, "num_envs": args.num_envs, "seed": args.seed,
            "code": code, "paper": PAPER, "rows": rows}, indent=1))
        tmp.replace(args.out)


if __name__ == "__main__":
    main()
