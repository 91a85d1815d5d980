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


def test_progress_columns_read_empty_cells_as_nan_and_the_trailing_mean_skips_them(tmp_path):
    import math

    from training.plots import _smooth, read_progress
    (tmp_path / "a.csv").write_text("a,b,c\n,2,\n1,,3\n")
    cols = read_progress(tmp_path / "a.csv")
    assert list(cols) == ["a", "b", "c"]
    assert math.isnan(cols["a"][0]) and cols["a"][1] == 1.0 and math.isnan(cols["c"][0])
    (tmp_path / "short.csv").write_text("a,b,c\n1,2\n\n3,4,5\n")  # a short row, a blank line
    cols = read_progress(tmp_path / "short.csv")
    assert len(cols["a"]) == 2 and math.isnan(cols["c"][0]) and cols["c"][1] == 5.0
    smooth = _smooth([math.nan, 1.0, math.inf, 2.0] + [3.0] * 30, window=25)
    assert math.isnan(smooth[0]) and smooth[1] == 1.0 and smooth[2] == 1.0
    assert smooth[3] == 1.5 and smooth[-1] == 3.0
