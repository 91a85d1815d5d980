"""Curriculum bookkeeping: promotion, demotion, clamping, wrapping, checkpoints, progress."""
import numpy as np
import pytest

from leeps_drake.terrain.curriculum import (CurriculumThresholds, TerrainCurriculum, kind_blocks,
                                            traversed_fraction)
from leeps_drake.terrain.generators import make_tile

KINDS = ("gap", "barrier", "tunnel")


def curriculum(num_envs=6, num_levels=10, max_init_level=0, seed=0):
    return TerrainCurriculum(KINDS, num_levels, max_init_level, np.random.default_rng(seed),
                             num_envs=num_envs)


def test_envs_start_at_the_easiest_level_in_kind_blocks():
    c = curriculum()
    assert np.all(c.levels == 0)
    assert [c.kind_of(i) for i in range(6)] == ["gap", "gap", "barrier", "barrier", "tunnel",
                                               "tunnel"]
    assert c.tile_difficulty(3) == 0.0


def test_initial_levels_stay_within_max_init_level():
    c = curriculum(num_envs=200, max_init_level=3)
    assert c.levels.min() == 0 and c.levels.max() == 3


def test_difficulty_of_levels():
    c = curriculum(num_levels=5)
    np.testing.assert_allclose(c.difficulty(np.arange(5)), [0.0, 0.25, 0.5, 0.75, 1.0])
    assert curriculum(num_levels=1).difficulty(0) == 0.0


def test_promote_above_sixty_percent_only():
    c = curriculum()
    c.levels[:] = 4
    c.update([0, 1, 2], [0.61, 0.6, 1.0], [False, False, False])
    assert list(c.levels[:3]) == [5, 4, 5]  # 0.6 exactly: not more than 60 %, not a failure


def test_demote_on_failure_and_on_low_progress_but_not_below_zero():
    c = curriculum()
    c.levels[:] = [3, 3, 3, 0, 3, 3]
    c.update(np.arange(6), [0.55, 0.2, 0.2, 0.0, 0.9, 0.55], [True, False, True, True, True, False])
    # early termination, low progress, both, clamp at 0, promoted despite a late fall, stays
    assert list(c.levels) == [2, 2, 2, 0, 4, 3]


def test_a_late_fall_demotes_when_failures_do_not_promote():
    c = TerrainCurriculum(KINDS, 10, 0, np.random.default_rng(0), num_envs=3,
                          thresholds=CurriculumThresholds(promote_failed=False))
    c.levels[:] = 5
    c.update([0, 1, 2], [0.9, 0.9, 0.55], [True, False, False])
    assert list(c.levels) == [4, 6, 5]  # fell past 60 %; time-out past 60 %; neither


def test_thresholds_are_configurable():
    c = TerrainCurriculum(KINDS, 10, 0, np.random.default_rng(0), num_envs=3,
                          thresholds=CurriculumThresholds(promote_fraction=0.9,
                                                          fail_fraction=0.1))
    c.levels[:] = 5
    c.update([0, 1, 2], [0.8, 0.05, 0.95], [False, False, False])
    assert list(c.levels) == [5, 4, 6]


def test_promotion_past_the_top_goes_to_a_random_level():
    c = curriculum(num_envs=300, num_levels=5)
    c.levels[:] = 4
    c.update(np.arange(300), np.ones(300), np.zeros(300, bool))
    assert c.levels.min() >= 0 and c.levels.max() <= 4
    assert len(np.unique(c.levels)) == 5  # spread over all levels, not stuck at the top
    c.levels[:] = 3
    c.update([0], [1.0], [False])
    assert c.levels[0] == 4  # below the top: plain promotion


def test_update_touches_only_the_given_envs():
    c = curriculum()
    c.update([2], [1.0], [False])
    assert list(c.levels) == [0, 0, 1, 0, 0, 0]


def test_mean_level_per_kind():
    c = curriculum()
    c.levels[:] = [0, 2, 4, 4, 1, 2]
    assert c.mean_level_per_kind() == {"gap": 1.0, "barrier": 4.0, "tunnel": 1.5}


def test_state_dict_round_trip_resumes_levels_and_randomness():
    a = curriculum(num_envs=50, num_levels=4, max_init_level=3, seed=1)
    a.update(np.arange(50), np.linspace(0, 1, 50), np.zeros(50, bool))
    state = a.state_dict()
    b = curriculum(num_envs=50, num_levels=4, seed=99)
    b.load_state_dict(state)
    np.testing.assert_array_equal(a.levels, b.levels)
    for c in (a, b):
        c.levels[:] = 3
        c.update(np.arange(50), np.ones(50), np.zeros(50, bool))  # random wrap at the top
    np.testing.assert_array_equal(a.levels, b.levels)
    saved = a.state_dict()
    saved["levels"][:] = -1  # the saved arrays are copies
    assert np.all(a.levels >= 0)


def test_load_state_dict_rejects_a_different_grid():
    state = curriculum().state_dict()
    with pytest.raises(ValueError, match="curriculum mismatch"):
        curriculum(num_levels=5).load_state_dict(state)
    state["levels"] = state["levels"][:-1]
    with pytest.raises(ValueError, match="holds 5 levels and 6 kind indices"):
        curriculum().load_state_dict(state)


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="max_init_level"):
        curriculum(num_levels=3, max_init_level=3)
    with pytest.raises(ValueError, match="level_jitter"):
        TerrainCurriculum(KINDS, 10, 0, np.random.default_rng(0), num_envs=6, level_jitter=-0.5)


def test_level_jitter_spreads_tile_difficulties_over_a_band_around_the_level():
    c = curriculum()
    c.levels[:] = 4
    state = c.state_dict()["rng_state"]
    assert c.tile_difficulty(0) == c.difficulty(4)  # no jitter: the level's own, no draw
    assert c.state_dict()["rng_state"] == state
    jittered = TerrainCurriculum(KINDS, 10, 0, np.random.default_rng(0), num_envs=6,
                                 level_jitter=1.0)
    jittered.levels[:] = [4, 4, 4, 0, 9, 9]
    d = np.array([[jittered.tile_difficulty(i) for i in range(6)] for _ in range(400)])
    assert np.all((d[:, :3] >= 3.5 / 9) & (d[:, :3] <= 4.5 / 9))  # the band, one level wide
    assert d[:, :3].std() > 0.025 and abs(d[:, :3].mean() - 4 / 9) < 0.005  # spread, centred
    assert d[:, 3].min() == 0.0 and d[:, 3].max() <= 0.5 / 9  # clipped at the ends
    assert d[:, 4:].max() == 1.0 and d[:, 4:].min() >= 8.5 / 9
    # The draws come from the curriculum's rng: a state_dict round trip repeats them.
    state = jittered.state_dict()
    first = [jittered.tile_difficulty(0) for _ in range(5)]
    jittered.load_state_dict(state)
    assert [jittered.tile_difficulty(0) for _ in range(5)] == first


def test_traversed_fraction_projects_on_the_start_target_line():
    tile = make_tile("gap", 0.5, np.random.default_rng(0))  # target at (3.6, 0)
    tx = tile.target[0]
    assert traversed_fraction(tile, [0.0, 0.0], [0.5 * tx, 1.0]) == pytest.approx(0.5)
    np.testing.assert_allclose(
        traversed_fraction(tile, np.zeros((4, 2)),
                           [[-1.0, 0.0], [0.25 * tx, -0.3], [tx, 0.0], [tx + 2.0, 0.0]]),
        [0.0, 0.25, 1.0, 1.0])
    assert traversed_fraction(tile, [1.0, 0.0], [1.0 + 0.5 * (tx - 1.0), 0.0]) == \
        pytest.approx(0.5)


def test_kind_weights_size_the_blocks():
    c = TerrainCurriculum(KINDS, 10, 0, np.random.default_rng(0), num_envs=10,
                          weights=[1.0, 3.0, 1.0])
    assert [c.kind_of(i) for i in range(10)] == ["gap"] * 2 + ["barrier"] * 6 + ["tunnel"] * 2
    # Equal weights are the plain blocks; every weighted kind gets an env, a 0 weight none.
    for n in (6, 10, 14, 20):
        np.testing.assert_array_equal(kind_blocks(n, 4, [2.0] * 4), kind_blocks(n, 4))
    np.testing.assert_array_equal(np.bincount(kind_blocks(3, 3, [1, 1, 10]), minlength=3),
                                  [1, 1, 1])
    np.testing.assert_array_equal(np.bincount(kind_blocks(5, 3, [0, 1, 1]), minlength=3),
                                  [0, 3, 2])
    for bad in ([1, -1, 1], [1, float("inf"), 1], [0, 0, 0]):
        with pytest.raises(ValueError, match="kind weights must be 3 finite numbers"):
            kind_blocks(5, 3, bad)


def test_resume_with_other_weights_keeps_levels_of_envs_that_keep_their_kind():
    a = curriculum(num_envs=6)
    a.levels[:] = [4, 6, 1, 3, 7, 7]  # gap gap barrier barrier tunnel tunnel
    state = a.state_dict()
    b = TerrainCurriculum(KINDS, 10, 0, np.random.default_rng(0), num_envs=6,
                          weights=[1.0, 1.0, 4.0])  # gap, barrier, tunnel x4
    b.load_state_dict(state)
    # The first env of each kind gets its kind's first saved level: gap 4, barrier 1, tunnel
    # 7 and 7; the two tunnel envs past the 2 saved ones get tunnel's saved mean (7).
    assert [b.kind_of(i) for i in range(6)] == ["gap", "barrier"] + ["tunnel"] * 4
    np.testing.assert_array_equal(b.levels, [4, 1, 7, 7, 7, 7])


def test_resume_migration_uses_the_saved_levels_of_each_new_kind():
    kinds = ("a", "b", "c", "d")
    old = TerrainCurriculum(kinds, 10, 0, np.random.default_rng(0), num_envs=8)
    old.levels[:] = [0, 0, 2, 2, 5, 5, 9, 9]  # a a b b c c d d
    new = TerrainCurriculum(kinds, 10, 0, np.random.default_rng(0), num_envs=8,
                            weights=[2.0, 3.0, 2.0, 1.0])
    new.load_state_dict(old.state_dict())
    expect = {"a": 0, "b": 2, "c": 5, "d": 9}  # every env moved or kept gets its kind's level
    assert [int(v) for v in new.levels] == [expect[new.kind_of(i)] for i in range(8)]


def test_resume_with_more_or_fewer_envs():
    kinds = ("a", "b", "c")
    old = TerrainCurriculum(kinds, 10, 0, np.random.default_rng(0), num_envs=6)
    old.levels[:] = [1, 2, 4, 6, 8, 8]  # a a b b c c
    more = TerrainCurriculum(kinds, 10, 0, np.random.default_rng(0), num_envs=8,
                             weights=[1.0, 2.0, 1.0])  # a a b b b b c c
    more.load_state_dict(old.state_dict())
    # Each kind's saved levels in order, then its saved mean: a 1, 2; b 4, 6, then 5, 5; c 8, 8.
    np.testing.assert_array_equal(more.levels, [1, 2, 4, 6, 5, 5, 8, 8])
    fewer = TerrainCurriculum(kinds, 10, 0, np.random.default_rng(0), num_envs=3)
    fewer.load_state_dict(old.state_dict())  # a b c: each kind's first saved level
    np.testing.assert_array_equal(fewer.levels, [1, 4, 8])
    assert fewer.tile_difficulty(2) == pytest.approx(8 / 9)
    state = old.state_dict()
    state["levels"] = 3  # not a list
    with pytest.raises(ValueError, match="must be two equal, non-empty lists"):
        fewer.load_state_dict(state)
