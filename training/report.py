"""The figures a training run is judged by, read from its progress.csv.

    python -m training.report RUN_DIR [--since ITERATION] [--until ITERATION] [--window 50]
        [--level-window 500]

Prints samples, learn() wall time (restarts excluded), samples/s, the share of wall time in
collection (simulation + policy inference in the workers) against the PPO update, and per
terrain kind: the best and latest trailing mean of the training success rate (episodes that run
to their time limit and end within the success radius of their target, at the env's own
curriculum level; before 2026-12-20 a fall next to the target counted too), the wall time and
samples at which that mean first reached 0.5, 0.8 and 0.9, the mean and highest curriculum
level, and the mean level over the span's first and last `level_window` iterations (is it
rising?; at most half the span each).
Where the run logs them, also how the episodes ended (Episode/end/<reason>: time-out, broken,
body contact, tilt, low base, off course).
Success here is measured under the training curriculum; training/evaluate.py measures it at a
fixed difficulty.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from training.plots import read_progress


def trailing_mean(values, window: int) -> np.ndarray:
    """Mean of the last `window` finite values at each row (nan until there are `window`)."""
    out, recent = np.full(len(values), math.nan), []
    for i, v in enumerate(values):
        if not math.isnan(v):
            recent = (recent + [v])[-window:]
        if len(recent) == window:
            out[i] = sum(recent) / window
    return out


def first_reaching(smoothed: np.ndarray, threshold: float) -> int | None:
    hits = np.flatnonzero(smoothed >= threshold)
    return int(hits[0]) if len(hits) else None


def _end_to_end(cols) -> list[str]:
    """From the "clock" column (Unix time per row, where logged): wall time between rows with
    gaps over 2 minutes (restarts, pauses) dropped, so what learn() leaves out (plots,
    checkpoints, start-up) counts."""
    clock = cols.get("clock")
    if clock is None or np.isfinite(clock).sum() < 2:
        return []
    ok = np.isfinite(clock)
    dt = np.diff(clock[ok])
    keep = (dt > 0) & (dt < 120.0)
    samples = np.diff(cols["samples"][ok])[keep].sum()
    learn = (cols["collection_time"] + cols["update_time"])[ok][1:][keep].sum()
    wall = dt[keep].sum()
    return [f"end to end over the {ok.sum()} rows with a clock: {wall / 3600:.2f} h, "
            f"{samples / wall:.0f} samples/s (learn() was {learn / wall:.0%} of it)"]


def _worker_balance(cols) -> list[str]:
    """From the rollout workers' own chunk times (worker_busy_max/min, where logged): how
    long the slowest and the fastest worker took per iteration, and the share of the
    collection the fastest one waited for the slowest."""
    hi, lo = cols.get("worker_busy_max"), cols.get("worker_busy_min")
    if hi is None or lo is None:
        return []
    ok = np.isfinite(hi) & np.isfinite(lo) & (hi > 0)
    if not ok.any():
        return []
    wait = np.sum(hi[ok] - lo[ok]) / np.sum(cols["collection_time"][ok])
    return [f"rollout workers over {ok.sum()} iterations: the slowest took "
            f"{np.median(hi[ok]):.3f} s per chunk, the fastest {np.median(lo[ok]):.3f} s "
            f"(medians); the fastest waited {wait:.0%} of the collection time"]


def _end_reasons(cols) -> list[str]:
    """From the Episode/end/<reason> columns (where logged): the mean share of the episodes
    that ended each way, over the iterations in which episodes ended."""
    ends = {k.split("/")[-1]: v for k, v in cols.items() if k.startswith("Episode/end/")}
    rows = [np.isfinite(v) for v in ends.values()]
    if not rows or not np.logical_or.reduce(rows).any():
        return []
    shares = ", ".join(f"{r} {np.nanmean(v):.2f}" for r, v in ends.items()
                       if np.isfinite(v).any())
    n = int(np.logical_or.reduce(rows).sum())
    return [f"how episodes ended (mean share over {n} iterations): {shares}"]


def _mean_or_dash(values) -> str:
    finite = np.asarray(values)[np.isfinite(values)]
    return f"{finite.mean():.1f}" if len(finite) else "--"


def report(run_dir: Path, since: int = 0, window: int = 50, until: int | None = None,
           level_window: int = 500) -> str:
    """The figures of iterations since..until (both counted; until None: to the end)."""
    cols = {k: np.asarray(v) for k, v in read_progress(run_dir / "progress.csv").items()}
    keep = cols["iteration"] >= since
    if until is not None:
        keep &= cols["iteration"] <= until
    cols = {k: v[keep] for k, v in cols.items()}
    if not keep.any():
        span = f"from {since}" + ("" if until is None else f" to {until}")
        raise ValueError(f"no iterations {span} in {run_dir / 'progress.csv'}")
    if level_window < 1:
        raise ValueError(f"level_window must be >= 1, got {level_window}")
    # The two ends must not overlap, or a short span reads as a flat level.
    level_window = max(1, min(level_window, int(keep.sum()) // 2))
    # An iteration over 20x the median took a pause (kill -STOP while benchmarking): its
    # excess is taken out of the wall time.
    it_s = cols["collection_time"] + cols["update_time"]
    paused = it_s > 20.0 * np.median(it_s)
    excess = np.cumsum(np.where(paused, it_s - np.median(it_s), 0.0))
    cols["wall_time"] = cols["wall_time"] - excess
    for k in ("collection_time", "update_time"):  # the pause may fall in either phase
        cols[k] = np.where(paused, np.median(cols[k]), cols[k])
    wall, samples = cols["wall_time"], cols["samples"]
    w0, s0 = wall[0] - cols["collection_time"][0] - cols["update_time"][0], samples[0] - (
        samples[1] - samples[0] if len(samples) > 1 else 0)
    span_s, span_n = wall[-1] - w0, samples[-1] - s0
    collect, update = cols["collection_time"].sum(), cols["update_time"].sum()
    lines = [
        f"iterations {int(cols['iteration'][0])}..{int(cols['iteration'][-1])}: "
        f"{span_n / 1e6:.2f}M samples in {span_s / 3600:.2f} h of learn() wall time "
        f"({span_n / span_s:.0f} samples/s; per-iteration median "
        f"{np.median(cols['samples_per_s']):.0f})",
        f"wall time share: collection {collect / (collect + update):.0%}, "
        f"PPO update {update / (collect + update):.0%}",
        *_end_to_end(cols),
        *_worker_balance(cols),
        *_end_reasons(cols),
        *([f"{paused.sum()} paused iteration(s): {excess[-1] / 60:.1f} min taken out"]
          if paused.any() else []),
        f"success = trailing mean over {window} iterations with episodes of that kind",
        "| kind | best success | latest | first >= 0.5 | first >= 0.8 | first >= 0.9 "
        f"| mean level (latest) | highest mean level | highest level "
        f"| mean level, first -> last {level_window} iterations |",
        "|---|---|---|---|---|---|---|---|---|---|"]
    kinds = sorted(k.split("/")[-1] for k in cols if k.startswith("Episode/success/"))

    def at(i):
        if i is None:
            return "--"
        return f"{(wall[i] - w0) / 60:.1f} min, {(samples[i] - s0) / 1e6:.2f}M"
    for kind in kinds:
        sm = trailing_mean(cols[f"Episode/success/{kind}"], window)
        if np.all(np.isnan(sm)):
            lines.append(f"| {kind} | fewer than {window} iterations with its episodes |")
            continue
        level = cols.get(f"Log/level/{kind}", np.full(len(sm), math.nan))
        lm = trailing_mean(level, window)
        top = cols.get(f"Log/max_level/{kind}", np.full(len(sm), math.nan))
        finite = ~np.isnan(level)
        lines.append(
            f"| {kind} | {np.nanmax(sm):.2f} | {sm[-1]:.2f} | {at(first_reaching(sm, 0.5))} | "
            f"{at(first_reaching(sm, 0.8))} | {at(first_reaching(sm, 0.9))} | "
            f"{(lm[-1] if finite.any() else math.nan):.1f} | "
            f"{(np.nanmax(lm) if finite.any() else math.nan):.1f} | "
            f"{(int(np.nanmax(top)) if np.isfinite(top).any() else '--')} | "
            f"{_mean_or_dash(level[:level_window])} -> {_mean_or_dash(level[-level_window:])} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--since", type=int, default=0, help="first iteration counted")
    ap.add_argument("--until", type=int, default=None, help="last iteration counted")
    ap.add_argument("--window", type=int, default=50)
    ap.add_argument("--level-window", type=int, default=500,
                    help="iterations at each end of the span whose mean level is compared")
    args = ap.parse_args(argv)
    if args.window < 1:
        raise SystemExit(f"report: error: --window must be >= 1, got {args.window}")
    if not (args.run_dir / "progress.csv").is_file():
        raise SystemExit(f"report: error: no progress.csv in {args.run_dir}")
    try:
        print(report(args.run_dir, args.since, args.window, args.until, args.level_window))
    except ValueError as e:
        raise SystemExit(f"report: error: {e}")


if __name__ == "__main__":
    main()
