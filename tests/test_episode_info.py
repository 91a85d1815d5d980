"""leeps_drake/episode_info.py: merging the episode summaries of several envs."""
import pytest

from leeps_drake.episode_info import episode_items, merge_episode_infos, merge_logs


def test_a_kinds_success_is_weighted_by_that_kinds_episodes():
    """Worker 0 ended 1 flat success and 3 gap failures, worker 1 one flat failure: flat's
    success is 1 of 2, not weighted by the 4 episodes worker 0 ended."""
    w0 = {"success": 0.25, "success/flat": 1.0, "n/success/flat": 1,
          "success/gap": 0.0, "n/success/gap": 3}
    w1 = {"success": 0.0, "success/flat": 0.0, "n/success/flat": 1}
    merged = merge_episode_infos([(w0, 4), (w1, 1)])
    assert merged["success/flat"] == pytest.approx(0.5)
    assert merged["success/gap"] == 0.0 and merged["success"] == pytest.approx(0.2)
    assert merged["n/success/flat"] == 2 and merged["n/success"] == 5
    # A merged summary merges on with its own weights; the weights are not figures.
    again = merge_episode_infos([(merged, 5), (w1, 1)])
    assert again["success/flat"] == pytest.approx(1.0 / 3.0)
    assert [name for name, _, _ in episode_items(merged, 5)] == [
        "success", "success/flat", "success/gap"]
    assert merge_episode_infos([({}, 0), ({}, 0)]) == {}


def test_level_logs_average_the_means_and_keep_the_highest_level():
    merged = merge_logs([{"level/gap": 2.0, "max_level/gap": 3.0},
                         {"level/gap": 4.0, "max_level/gap": 6.0, "level/flat": 1.0}, {}])
    assert merged == {"level/gap": 3.0, "max_level/gap": 6.0, "level/flat": 1.0}
