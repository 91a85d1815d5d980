"""Per-iteration logging to progress.csv, and to TensorBoard when it is installed.

The CSV's columns are the union of every row's keys; when a key first appears (an episode term
that only shows once an episode has ended) the file is rewritten with the wider header, so every
row stays readable with `csv.DictReader`. Missing values are empty cells.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path


def _tensorboard_writer(log_dir: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is optional
        return None
    return SummaryWriter(log_dir=str(log_dir))


class ProgressLogger:
    """Rows keyed by "iteration" (the 0-based index of the iteration that just finished)."""

    def __init__(self, run_dir: str | Path, *, tensorboard: bool = True,
                 resume_iteration: int | None = None):
        self.path = Path(run_dir) / "progress.csv"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rows: list[dict[str, str]] = []
        self.columns: list[str] = []
        if resume_iteration is not None and self.path.exists():
            # Keep the iterations the checkpoint had completed; later ones will be redone.
            with self.path.open(newline="") as f:
                reader = csv.DictReader(f)
                self.columns = list(reader.fieldnames or [])
                self.rows = [r for r in reader if int(r["iteration"]) < resume_iteration]
        self._rewrite()
        self.writer = _tensorboard_writer(self.path.parent / "tb") if tensorboard else None

    def _rewrite(self) -> None:
        with self.path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.columns, restval="")
            writer.writeheader()
            writer.writerows(self.rows)

    def log(self, row: dict[str, float]) -> None:
        text = {k: ("" if isinstance(v, float) and math.isnan(v) else repr(v) if
                    isinstance(v, float) else str(v)) for k, v in row.items()}
        self.rows.append(text)
        new = [k for k in row if k not in self.columns]
        if new:
            self.columns += new
            self._rewrite()
        else:
            with self.path.open("a", newline="") as f:
                csv.DictWriter(f, fieldnames=self.columns, restval="").writerow(text)
        if self.writer is not None:
            step = int(row["iteration"])
            for k, v in row.items():
                if k != "iteration" and isinstance(v, (int, float)) and not math.isnan(v):
                    self.writer.add_scalar(k, v, step)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
