"""PNG learning curves from a run's progress.csv (`python -m training.plots RUN_DIR`)."""
from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")  # headless; must precede pyplot
import matplotlib.pyplot as plt  # noqa: E402

DEFAULT_PANELS = ["mean_reward", "mean_episode_length", "mean_step_reward", "samples_per_s",
                  "learning_rate", "kl", "Loss/value_loss", "Loss/surrogate_loss",
                  "Loss/action", "Loss/grad_norm"]  # (the last two: train_student.py's)


def read_progress(csv_path: str | Path) -> dict[str, np.ndarray]:
    """Columns of progress.csv as float arrays (empty or missing cells -> nan). Parsed by
    np.loadtxt after the empty cells read 'nan': a teacher's 100k rows of 85 columns in ~2.5 s
    (csv.DictReader and float() per cell: ~10 s)."""
    text = Path(csv_path).read_text()
    header, _, body = text.partition("\n")
    columns = next(csv.reader([header]), [])
    body = "\n" + body.rstrip("\n") + "\n"
    while ",," in body:  # two passes fill any run of empty cells
        body = body.replace(",,", ",nan,")
    body = body.replace("\n,", "\nnan,").replace(",\n", ",nan\n")
    try:
        values = np.loadtxt(body.splitlines()[1:], delimiter=",", ndmin=2,
                            usecols=range(len(columns))) if columns else np.zeros((0, 0))
        if values.shape[1] != len(columns):
            raise ValueError("rows of another width")
    except ValueError:  # rows of another width than the header's: cell by cell
        with Path(csv_path).open(newline="") as f:
            rows = [r for r in csv.reader(f) if r][1:]  # blank lines skipped, as DictReader
        n = len(columns)
        values = np.array([[float(c) if c != "" else np.nan for c in (r + [""] * n)[:n]]
                           for r in rows], dtype=float).reshape(len(rows), n)
    return {c: values[:, i] for i, c in enumerate(columns)}


def _smooth(values, window: int = 25) -> np.ndarray:
    """Trailing mean over the last `window` finite values (logged episode means are noisy; nan
    and inf are skipped); nan before the first finite one."""
    v = np.asarray(values, dtype=float)
    finite = np.isfinite(v)
    sums = np.concatenate([[0.0], np.cumsum(v[finite])])
    m = np.arange(1, len(sums))  # finite values so far, at each finite value
    lo = np.maximum(m - window, 0)
    means = (sums[m] - sums[lo]) / (m - lo)
    latest = np.cumsum(finite) - 1  # the newest finite value at or before each row
    return np.where(latest >= 0, means[np.maximum(latest, 0)] if len(means) else np.nan,
                    np.nan)


def _decimated(x: np.ndarray, y: np.ndarray, bins: int = 2000) -> tuple:
    """(x, y) of at most 2 * bins points that draw like all of them at a panel's width: each
    bin of consecutive rows gives its lowest and highest finite value, in their order. A
    teacher's 100k rows drew in ~5.5 s of Agg's time; their envelope draws alike in a tenth."""
    n = len(x)
    if n <= 4 * bins:
        return x, y
    per = -(-n // bins)
    nb = -(-n // per)
    padded = np.full(nb * per, np.nan)
    padded[:n] = y
    padded = padded.reshape(nb, per)
    gone = np.isnan(padded)
    lo = np.where(gone, np.inf, padded).argmin(axis=1)
    hi = np.where(gone, -np.inf, padded).argmax(axis=1)
    start = np.arange(nb) * per
    idx = np.minimum(np.stack([start + np.minimum(lo, hi), start + np.maximum(lo, hi)],
                              axis=1).ravel(), n - 1)
    return x[idx], y[idx]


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
        ax.plot(*_decimated(data[x], data[name]), linewidth=0.6, alpha=0.35)
        ax.plot(*_decimated(data[x], _smooth(data[name])), linewidth=1.4, color="C0")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(x, fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(columns):]:
        ax.set_visible(False)
    # Fixed margins [in] instead of tight_layout, which measured every tick label (~4 s).
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=0.55 / w, right=1 - 0.15 / w, bottom=0.45 / h, top=1 - 0.3 / h,
                        wspace=0.3, hspace=0.45)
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
