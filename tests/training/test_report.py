"""training/report.py: trailing success, first time past a threshold, time shares."""
import csv
import math

import numpy as np
import pytest

from training.report import report, trailing_mean


def test_trailing_mean_waits_for_a_full_window_and_skips_gaps():
    out = trailing_mean([1.0, math.nan, 0.0, 1.0, 1.0], 3)
    assert np.isnan(out[:3]).all()
    np.testing.assert_allclose(out[3:], [2 / 3, 2 / 3])


def test_report_finds_when_flat_success_passed_0_8(tmp_path):
    names = ["iteration", "samples", "wall_time", "collection_time", "update_time",
             "samples_per_s", "Episode/success/flat", "Log/level/flat", "Log/max_level/flat"]
    with (tmp_path / "progress.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for i in range(20):
            success = 0.0 if i < 10 else 0.85 if i < 14 else 1.0
            w.writerow([i, 100 * (i + 1), 10.0 * (i + 1), 7.5, 2.5, 10.0, success, i / 10,
                        i // 5])
    text = report(tmp_path, window=4)
    # 20 iterations of 100 samples in 10 s each
    assert "0.00M samples in 0.06 h of learn() wall time (10 samples/s" in text
    assert "collection 75%, PPO update 25%" in text
    row = next(line for line in text.splitlines() if line.startswith("| flat"))
    # mean of the last 4: 0.85 at iteration 13 (140 s of learn() time, 2.3 min, 1400 samples),
    # 0.8875 at 14, 0.925 at 15 (160 s, 2.7 min)
    assert row.split("|")[5].strip() == "2.3 min, 0.00M"
    assert row.split("|")[6].strip() == "2.7 min, 0.00M"
    assert row.split("|")[9].strip() == "3"
    # Levels i / 10: the ends are at most half the span (10 of the 20 rows) each, so 0.45 and
    # 1.45 (printed 0.5 and 1.4 or 1.5 by rounding); with level_window 4, 0.15 -> 1.75.
    first, last = (float(x) for x in row.split("|")[10].split("->"))
    assert first == pytest.approx(0.45, abs=0.051) and last == pytest.approx(1.45, abs=0.051)
    row = next(line for line in report(tmp_path, window=4, level_window=4).splitlines()
               if line.startswith("| flat"))
    first, last = (float(x) for x in row.split("|")[10].split("->"))
    assert first == pytest.approx(0.15, abs=0.051) and last == pytest.approx(1.75, abs=0.051)
    with pytest.raises(ValueError, match="level_window must be >= 1, got 0"):
        report(tmp_path, level_window=0)
    # A phase: iterations 5..12 only (8 of 100 samples, none past 0.8 yet).
    part = report(tmp_path, since=5, until=12, window=4)
    assert "iterations 5..12: 0.00M samples" in part
    row = next(line for line in part.splitlines() if line.startswith("| flat"))
    assert row.split("|")[5].strip() == "--"


def test_report_gives_the_mean_share_of_each_end_reason_where_logged(tmp_path):
    names = ["iteration", "samples", "wall_time", "collection_time", "update_time",
             "samples_per_s", "Episode/success/flat", "Episode/end/time_out",
             "Episode/end/tilt"]
    with (tmp_path / "progress.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        w.writerow([0, 100, 10.0, 7.5, 2.5, 10.0, "", "", ""])  # no episode ended
        w.writerow([1, 200, 20.0, 7.5, 2.5, 10.0, 1.0, 0.5, 0.5])
        w.writerow([2, 300, 30.0, 7.5, 2.5, 10.0, 1.0, 1.0, 0.0])
    assert ("how episodes ended (mean share over 2 iterations): time_out 0.75, tilt 0.25"
            in report(tmp_path, window=1))
    names_without = names[:7]
    with (tmp_path / "progress.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names_without)
        w.writerow([0, 100, 10.0, 7.5, 2.5, 10.0, 1.0])
    assert "how episodes ended" not in report(tmp_path, window=1)
