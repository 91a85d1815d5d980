"""PPO raises the return on the toy point-mass env within a few seconds."""
import csv
import dataclasses
import math

import numpy as np
import pytest

from training.runner import OnPolicyRunner
from training.toy_env import ToyEnvConfig, ToyPointMassEnv, toy_teacher_config


def test_ppo_improves_over_the_initial_random_policy(tmp_path):
    env_cfg = ToyEnvConfig(num_envs=64, seed=3)
    runner = OnPolicyRunner(ToyPointMassEnv(env_cfg), toy_teacher_config(env_cfg, seed=3),
                            tmp_path)
    runner.learn(30)
    with (tmp_path / "progress.csv").open() as f:
        rows = list(csv.DictReader(f))
    step_reward = np.array([float(r["mean_step_reward"]) for r in rows])
    # Iteration 0 acts with the untrained policy (std 1): about 0.3 per step here.
    assert step_reward[-5:].mean() > step_reward[0] + 0.25
    assert (tmp_path / "last.pt").exists() and (tmp_path / "best.pt").exists()
    assert {"Episode/final_distance", "Episode/success", "learning_rate", "kl",
            "Loss/value_loss", "samples_per_s", "collection_time"} <= set(rows[0])


def test_roa_and_estimator_iteration_runs(tmp_path):
    env_cfg = ToyEnvConfig(num_envs=8, history_length=3, with_factors=True)
    cfg = toy_teacher_config(env_cfg, num_steps_per_env=8, adaptation_update_every=2,
                             use_estimated_priv=True, hidden=16)
    runner = OnPolicyRunner(ToyPointMassEnv(env_cfg), cfg, tmp_path)
    runner.learn(3)
    row = list(csv.DictReader((tmp_path / "progress.csv").open()))[-1]
    assert float(row["Loss/estimator_loss"]) > 0 and float(row["Loss/roa_reg"]) >= 0
    assert float(row["roa_coef"]) == pytest.approx(0.02)  # iteration 2 of the [0, 0.1, 0, 10] ramp
    assert float(row["Loss/adaptation_loss"]) >= 0  # iteration 2 is an adaptation iteration


def test_min_noise_std_holds_through_ppo_updates(tmp_path):
    """A policy whose learned std (0.5) starts below the floor (0.9) acts with the floor, and
    PPO's updates leave log_std projected up to >= log(0.9): the parameter does not sit frozen
    below the floor (where the clamp passes no gradient)."""
    env_cfg = ToyEnvConfig(num_envs=16, seed=3)
    cfg = toy_teacher_config(env_cfg, seed=3, num_steps_per_env=8)
    cfg = dataclasses.replace(cfg, policy=dataclasses.replace(cfg.policy, min_noise_std=0.9,
                                                                init_noise_std=0.5),
                              ppo=dataclasses.replace(cfg.ppo, entropy_coef=0.0))
    runner = OnPolicyRunner(ToyPointMassEnv(env_cfg), cfg, tmp_path)
    runner.learn(10)
    rows = list(csv.DictReader((tmp_path / "progress.csv").open()))
    assert min(float(r["action_std"]) for r in rows) >= 0.9 - 1e-6
    log_std = runner.actor_critic.log_std.detach()
    assert bool((log_std >= math.log(0.9) - 1e-6).all())


def test_bounds_loss_pulls_the_mean_action_inside_the_env_bounds(tmp_path):
    """With bounds of +-0.05 (far inside what the toy task wants) and a large coefficient, the
    logged bounds loss falls over 10 iterations; the runner takes the bounds from the env."""
    env_cfg = ToyEnvConfig(num_envs=16, seed=3)
    env = ToyPointMassEnv(env_cfg)
    env.action_bounds = np.array([[-0.05] * env.num_actions, [0.05] * env.num_actions])
    cfg = toy_teacher_config(env_cfg, seed=3, num_steps_per_env=8)
    cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, bounds_loss_coef=10.0))
    OnPolicyRunner(env, cfg, tmp_path).learn(10)
    rows = csv.DictReader((tmp_path / "progress.csv").open())
    loss = [float(r["Loss/bounds_loss"]) for r in rows]
    assert loss[-1] < 0.5 * max(loss[:3])


def test_mirror_loss_makes_the_policy_mirror_symmetric(tmp_path):
    """The toy task is symmetric under y -> -y. Over 10 iterations the policy trained with a
    large mirror-loss coefficient ends far more symmetric than one trained with a negligible
    one (the loss is logged either way; the runner takes the mirror from the env)."""
    def final_mirror_loss(coef, run_dir, fraction=1.0):
        env_cfg = ToyEnvConfig(num_envs=16, seed=3)
        env = ToyPointMassEnv(env_cfg)
        flip = (np.arange(2), np.array([1.0, -1.0]))
        env.mirror = {"proprio": (np.arange(4), np.array([1.0, -1.0, 1.0, -1.0])),
                      "priv": flip, "actions": flip}
        cfg = toy_teacher_config(env_cfg, seed=3, num_steps_per_env=8)
        cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(
            cfg.ppo, mirror_loss_coef=coef, mirror_loss_fraction=fraction))
        OnPolicyRunner(env, cfg, run_dir).learn(10)
        rows = list(csv.DictReader((run_dir / "progress.csv").open()))
        return np.mean([float(r["Loss/mirror_loss"]) for r in rows[-3:]])

    free = final_mirror_loss(1e-9, tmp_path / "free")
    assert final_mirror_loss(10.0, tmp_path / "mirrored") < 0.3 * free
    # On a quarter of each minibatch (ppo.mirror_loss_fraction) it still does.
    assert final_mirror_loss(10.0, tmp_path / "quarter", fraction=0.25) < 0.3 * free
