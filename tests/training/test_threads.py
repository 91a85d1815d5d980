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


def test_a_free_core_brings_the_backed_off_probe_forward():
    """Backed off to probing every 400 updates on 1 thread (a busy neighbour made every
    2-thread probe lose), the chooser stays on 1 while the machine has no idle core, and
    tries 2 threads within probe_every updates once an update leaves a core idle; 2 wins and
    is kept."""
    c = UpdateThreads([1, 2], probe_every=10, max_probe_every=400)
    run(c, {1: 0.39, 2: 0.27}.__getitem__, 5)
    for _ in range(1000):  # the neighbour: 2 threads take 2.4 s
        t = c.next()
        c.record(t, {1: 0.40, 2: 2.4}[t], idle=0.0)
    assert c.current == 1 and c.interval == 400
    used = []
    for _ in range(30):  # gone: 2 threads are fast again, and 1 thread leaves a core idle
        t = c.next()
        c.record(t, {1: 0.60, 2: 0.40}[t], idle=0.6 if t == 1 else 0.0)
        used.append(t)
    assert 2 in used[:11] and c.current == 2 and used[-5:] == [2] * 5


def test_cpu_idle_seconds_counts_up_on_linux():
    from training.threads import cpu_idle_seconds
    a = cpu_idle_seconds()
    assert a is None or (a >= 0 and cpu_idle_seconds() >= a)
