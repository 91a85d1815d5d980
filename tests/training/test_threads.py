"""training/threads.py: the update's thread count follows the timings."""
import pytest

from training.threads import UpdateThreads


def run(chooser, cost, n):
    """n updates; cost(threads) -> seconds. Returns the thread counts used."""
    used = []
    for _ in range(n):
        t = chooser.next()
        chooser.record(t, cost(t))
        used.append(t)
    return used


def test_tries_each_then_keeps_the_fastest():
    c = UpdateThreads([1, 2], probe_every=10)
    used = run(c, {1: 0.39, 2: 0.27}.__getitem__, 30)
    assert used[:2] == [1, 2]
    assert c.current == 2
    assert used.count(1) == 2  # the first try, then one probe after 10 updates
    assert c.interval == 20  # a probe that lost: the next comes after twice as many


def test_leaves_a_choice_that_got_slow_and_backs_off_probing():
    c = UpdateThreads([1, 2], probe_every=10, max_probe_every=40)
    run(c, {1: 0.39, 2: 0.27}.__getitem__, 5)
    assert c.current == 2
    busy = {1: 0.40, 2: 2.4}  # a busy process beside the learner
    used = run(c, busy.__getitem__, 200)
    assert used[:3] == [2, 2, 1]  # two slow updates, then back to 1 thread
    assert c.current == 1
    assert used[2:].count(2) <= 6  # probes of 2 threads, ever rarer
    assert c.interval == 40
    used = run(c, {1: 0.39, 2: 0.27}.__getitem__, 45)  # the neighbour is gone
    assert c.current == 2 and c.interval == 10


def test_one_slow_update_is_noise():
    c = UpdateThreads([1, 2], probe_every=10)
    run(c, {1: 0.39, 2: 0.27}.__getitem__, 5)
    c.record(2, 1.0)  # a command beside the learner slowed one update
    assert run(c, {1: 0.39, 2: 0.27}.__getitem__, 3) == [2, 2, 2]


def test_three_choices_keep_the_fastest():
    c = UpdateThreads([1, 2, 4], probe_every=10)
    used = run(c, {1: 0.4, 2: 0.2, 4: 0.3}.__getitem__, 10)
    assert used[:3] == [1, 2, 4] and set(used[3:]) == {2}


def test_single_choice_and_bad_choices():
    c = UpdateThreads([1])
    assert run(c, lambda t: 1.0, 5) == [1] * 5
    for bad in ([], [0, 1], [2, 2]):
        with pytest.raises(ValueError, match="update thread choices"):
            UpdateThreads(bad)
    for kwargs in ({"probe_every": 0}, {"probe_every": 50, "max_probe_every": 10},
                   {"slack": 0.5}, {"patience": 0}):
        with pytest.raises(ValueError, match="probe_every"):
            UpdateThreads([1, 2], **kwargs)
