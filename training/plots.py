"""PNG learning curves from a run's progress.csv (`python -m training.plots RUN_DIR`)."""
from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless; must precede pyplot
import matplotlib.pyplot as plt  # noqa: E402

DEFAULT_PANELS = ["mean_reward", "mean_episode_length", "mean_step_reward", "samples_per_s",
                  "learning_rate", "kl", "Loss/value_loss", "Loss/surrogate_loss",
                  "Loss/action", "Loss/grad_norm"]  # (the last two: train_student.py's)


def read_progress(csv_path: str | Path) -> dict[str, list[float]]:
    """Columns of progress.csv as float lists (empty cells -> nan)."""
    with Path(csv_path).open(newline="") as f:
        rows = list(csv.DictReader(f))
    columns = rows[0].keys() if rows else []
    return {c: [float(r[c]) if r.get(c) not in (None, "") else math.nan for r in rows]
            for c in columns}


def _smooth(values: list[float], window: int = 25) -> list[float]:
    """Trailing mean over the last `window` finite values (logged episode means are noisy)."""
    out, recent = [], []
    for v in values:
        if not math.isnan(v):
            recent.append(v)
            recent = recent[-window:]
        out.append(sum(recent) / len(recent) if recent else math.nan)
    return out


def plot_progress(csv_path: str | Path, out_path: str | Path | None = None,
                  columns: list[str] | None = None, x: str = "samples") -> Path:
    """One panel per column against `x` (default: the standard panels plus every Episode/
    column present). Writes out_path (default: learning_curves.png next to the CSV)."""
    csv_path = Path(csv_path)
    data = read_progress(csv_path)
    if columns is None:
        columns = [c for c in DEFAULT_PANELS if c in data]
        columns += sorted(c for c in data if c.startswith("Episode/") or
                          c.startswith("Log/level/"))
    missing = [c for c in [x, *columns] if c not in data]
    if missing:
        raise ValueError(f"{csv_path} has no columns {missing}; it has {sorted(data)}")
    ncols = min(3, max(1, len(columns)))
    nrows = max(1, math.ceil(len(columns) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.5 * ncols, 3.0 * nrows), squeeze=False)
    for ax, name in zip(axes.flat, columns):
        ax.plot(data[x], data[name], linewidth=0.6, alpha=0.35)
        ax.plot(data[x], _smooth(data[name]), linewidth=1.4, color="C0")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(x, fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(columns):]:
        ax.set_visible(False)
    fig.tight_layout()
    out = Path(out_path) if out_path is not None else csv_path.with_name("learning_curves.png")
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    print(plot_progress(args.run_dir / "progress.csv", args.out))


if __name__ == "__main__":
    main()
