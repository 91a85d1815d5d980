"""N iterations straight == N/2, resume from last.pt, N/2 (bitwise, single-threaded torch)."""
import csv
import dataclasses

import pytest
import torch

from training.runner import OnPolicyRunner
from training.toy_env import ToyEnvConfig, ToyPointMassEnv, toy_teacher_config

ENV = ToyEnvConfig(num_envs=8, episode_length=12, history_length=3, with_factors=True, seed=5)


def teacher_config(env_cfg=ENV, update_threads=()):
    # Estimated priv and ROA on, adaptation every 3 iterations: every state path is exercised.
    cfg = toy_teacher_config(env_cfg, num_steps_per_env=8, adaptation_update_every=3,
                             use_estimated_priv=True, hidden=16, save_every=2)
    cfg.runner.print_progress = False
    cfg.runner.update_threads = list(update_threads)
    return cfg


def make_runner(run_dir, extra=None, update_threads=(), env=None):
    return OnPolicyRunner(env or ToyPointMassEnv(ENV), teacher_config(ENV, update_threads),
                          run_dir, extra_state=extra)


def modules(runner):
    return {"ac": runner.actor_critic, "est": runner.estimator, "adapt": runner.adaptation}


def test_resume_is_exact(tmp_path):
    assert torch.get_num_threads() == 1  # conftest.py; bitwise equality needs it
    straight = make_runner(tmp_path / "straight")
    straight.learn(8)

    first = make_runner(tmp_path / "split", extra=lambda: {"levels": [1, 2]})
    first.learn(4)
    # The config comes from the checkpoint alone.
    second, extra = OnPolicyRunner.from_checkpoint(ToyPointMassEnv(ENV),
                                                   tmp_path / "split" / "last.pt",
                                                   tmp_path / "split")
    assert extra == {"levels": [1, 2]}
    assert second.iteration == 4
    second.learn(4)

    assert second.iteration == straight.iteration == 8
    assert second.ppo.learning_rate == straight.ppo.learning_rate
    for name, module in modules(straight).items():
        other = modules(second)[name].state_dict()
        for key, value in module.state_dict().items():
            assert torch.equal(value, other[key]), f"{name}.{key} differs after resume"

    def column(run, name):
        with (tmp_path / run / "progress.csv").open() as f:
            return [r[name] for r in csv.DictReader(f)]
    assert column("split", "iteration") == [str(i) for i in range(8)]
    assert column("split", "mean_reward") == column("straight", "mean_reward")
    assert column("split", "Loss/value_loss") == column("straight", "Loss/value_loss")


def test_resume_rejects_a_different_env(tmp_path):
    runner = make_runner(tmp_path)
    runner.learn(1)
    other_env = ToyPointMassEnv(ToyEnvConfig(num_envs=8, history_length=4, with_factors=True))
    cfg = toy_teacher_config(other_env.cfg, num_steps_per_env=8, hidden=16)
    with pytest.raises(ValueError, match="was trained on obs_sizes"):
        OnPolicyRunner(other_env, cfg, tmp_path / "other").resume(tmp_path / "last.pt")


def test_stop_request_ends_after_the_iteration_and_saves(tmp_path):
    """train.py's SIGTERM handler calls request_stop(): the iteration in progress finishes and
    last.pt holds it, so a stopped run resumes where it stopped."""
    runner = make_runner(tmp_path)  # save_every 2
    update = runner.ppo.update

    def update_then_signal(storage, iteration):
        if iteration == 2:  # the third iteration
            runner.request_stop()
        return update(storage, iteration)
    runner.ppo.update = update_then_signal
    runner.learn(6)
    assert runner.iteration == 3
    resumed, _ = OnPolicyRunner.from_checkpoint(ToyPointMassEnv(ENV), tmp_path / "last.pt",
                                                tmp_path)
    assert resumed.iteration == 3


def test_timed_update_threads_are_logged_and_restored(tmp_path):
    """runner.update_threads: each choice runs once, the count is logged per iteration, and
    torch is back on torch_threads after every update (also when the update raises)."""
    runner = make_runner(tmp_path, update_threads=[1, 2])
    seen = []
    update = runner.ppo.update

    def spy(storage, iteration):
        seen.append(torch.get_num_threads())
        if iteration == 3:
            raise RuntimeError("boom")
        return update(storage, iteration)
    runner.ppo.update = spy
    with pytest.raises(RuntimeError, match="boom"):
        runner.learn(5)
    assert seen[:2] == [1, 2] and torch.get_num_threads() == 1
    with open(tmp_path / "progress.csv") as f:
        logged = [row["update_threads"] for row in csv.DictReader(f)]
    assert logged[:2] == ["1", "2"] and len(logged) == 3


class _NoStateToyEnv(ToyPointMassEnv):
    """A toy env without an exact state (as the Drake envs over worker processes)."""

    state_dict = None
    load_state_dict = None


def test_resume_with_another_number_of_envs(tmp_path, capsys):
    """Another num_envs at resume (a config change): the weights and counters carry on and the
    episodes restart; an exact env state of the old count is left unloaded, and resume says
    so in one line."""
    runner = make_runner(tmp_path / "a", env=_NoStateToyEnv(ENV))  # no env_state saved
    runner.learn(2)
    more = dataclasses.replace(ENV, num_envs=12)
    cfg = teacher_config(more)
    grown = OnPolicyRunner(_NoStateToyEnv(more), cfg, tmp_path / "a")
    grown.resume(tmp_path / "a" / "last.pt")
    assert grown.iteration == 2 and grown.total_samples == runner.total_samples
    assert not grown.episodes.ep_return.any() and not grown.episodes.ep_length.any()  # restart
    for key, value in runner.actor_critic.state_dict().items():
        assert torch.equal(value, grown.actor_critic.state_dict()[key])
    grown.learn(1)
    assert grown.total_samples == runner.total_samples + 12 * 8

    exact = make_runner(tmp_path / "b")
    exact.learn(2)  # the toy env's exact state is in last.pt
    capsys.readouterr()
    restarted = OnPolicyRunner(ToyPointMassEnv(more), cfg, tmp_path / "b")
    restarted.resume(tmp_path / "b" / "last.pt")
    said = capsys.readouterr().out
    assert "episodes in" in said and "restart (it holds 8 envs, this run 12)" in said
    assert restarted.iteration == 2 and not restarted.env_restored
    assert not restarted.episodes.ep_return.any()
    restarted.learn(1)
    assert restarted.total_samples == exact.total_samples + 12 * 8
