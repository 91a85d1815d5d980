"""progress.csv (columns appearing late) and the PNG learning curves."""
import csv

from training.logger import ProgressLogger
from training.plots import plot_progress


def test_logger_widens_header_and_plots_png(tmp_path):
    logger = ProgressLogger(tmp_path, tensorboard=False)
    logger.log({"iteration": 0, "samples": 10, "mean_reward": float("nan")})
    logger.log({"iteration": 1, "samples": 20, "mean_reward": 1.5, "Episode/success": 0.5})
    logger.close()
    rows = list(csv.DictReader((tmp_path / "progress.csv").open()))
    assert rows[0]["mean_reward"] == "" and rows[0]["Episode/success"] == ""
    assert rows[1]["Episode/success"] == "0.5"

    resumed = ProgressLogger(tmp_path, tensorboard=False, resume_iteration=1)
    resumed.log({"iteration": 1, "samples": 20, "mean_reward": 2.0, "Episode/success": 1.0})
    rows = list(csv.DictReader((tmp_path / "progress.csv").open()))
    assert [r["mean_reward"] for r in rows] == ["", "2.0"]  # the redone iteration replaced

    out = plot_progress(tmp_path / "progress.csv")
    assert out.name == "learning_curves.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
