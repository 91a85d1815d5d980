"""DAgger: the update lowers student-teacher action error; collect + student checkpoint."""
import pytest
import torch

from leeps_drake.policies.depth_backbone import DepthBackboneConfig
from leeps_drake.policies.student import StudentPolicy
from training.dagger import (DaggerConfig, DaggerTrainer, DaggerWindow, dagger_loss, load_student,
                             save_student, student_payload)
from training.runner import OnPolicyRunner
from training.teacher import build_teacher, load_teacher
from training.toy_env import ToyEnvConfig, ToyPointMassEnv, toy_teacher_config

GRID = 6
ENV = ToyEnvConfig(num_envs=4, history_length=3, with_factors=True, perception_grid=GRID)
DEPTH = DepthBackboneConfig(image_height=GRID, image_width=GRID, conv_channels=[4],
                            conv_kernels=[3], conv_strides=[1], pool_after_first=1,
                            image_hidden=[16], image_latent=8, fuse_hidden=[16], fuse_latent=8,
                            gru_hidden=16)


def test_dagger_loss_is_the_mean_squared_norm():
    a = torch.zeros(2, 3, 2)
    b = torch.ones(2, 3, 2)
    assert dagger_loss(a, b).item() == 2.0


def test_dagger_updates_reduce_action_error_on_a_fixed_window():
    torch.manual_seed(0)
    sizes = ToyPointMassEnv(ENV).obs_sizes
    cfg = toy_teacher_config(ENV, hidden=32)
    teacher, est, adapt = build_teacher(sizes, 2, cfg.policy, cfg.estimator, cfg.adaptation, True)
    student = StudentPolicy(teacher, sizes, DEPTH, adaptation=adapt, estimator=est)
    T, N = 6, 5
    g = torch.Generator().manual_seed(1)
    obs = {k: torch.randn(T, N, n, generator=g) for k, n in sizes.items()}
    with torch.no_grad():
        labels = teacher.act_inference({k: x.reshape(T * N, -1) for k, x in obs.items()})
    window = DaggerWindow({k: obs[k] for k in student.input_groups}, labels.reshape(T, N, 2),
                          torch.zeros(T, N, dtype=torch.bool), student.initial_hidden(N))
    trainer = DaggerTrainer(student, DaggerConfig(num_steps_per_window=T))

    def error():
        with torch.no_grad():
            acts, _ = student.forward_sequence(window.obs, window.hidden, window.dones)
            return dagger_loss(acts, window.teacher_actions).item()
    before = error()
    first = trainer.update(window)
    assert first["action_loss"] == pytest.approx(before, rel=1e-5)
    assert error() < before
    for _ in range(40):
        trainer.update(window)
    assert error() < 0.3 * before


def test_collect_update_and_student_checkpoint(tmp_path):
    torch.manual_seed(0)
    env = ToyPointMassEnv(ENV)
    cfg = toy_teacher_config(ENV, num_steps_per_env=4, hidden=16)
    cfg.runner.print_progress = False
    OnPolicyRunner(env, cfg, tmp_path).learn(1)
    teacher = load_teacher(tmp_path / "last.pt")
    assert teacher.obs_sizes == env.obs_sizes
    student = StudentPolicy(teacher.actor_critic, env.obs_sizes, DEPTH,
                            adaptation=teacher.adaptation, estimator=teacher.estimator)
    trainer = DaggerTrainer(student, DaggerConfig(num_steps_per_window=5))
    obs, hidden = env.reset(), student.initial_hidden(env.num_envs)
    window, obs, hidden = trainer.collect(env, teacher, obs, hidden)
    assert window.teacher_actions.shape == (5, 4, 2)
    assert window.obs["depth"].shape == (5, 4, GRID * GRID)
    assert "scan" not in window.obs and "factors" not in window.obs  # onboard inputs only
    result = trainer.update(window)
    assert result["action_loss"] > 0

    payload = student_payload(student, trainer, teacher, DEPTH, env.obs_sizes, iteration=1)
    save_student(tmp_path / "student.pt", payload)
    loaded, _ = load_student(tmp_path / "student.pt")
    step_obs = {g: x[0] for g, x in window.obs.items()}
    with torch.no_grad():
        torch.testing.assert_close(loaded(step_obs, hidden)[0], student(step_obs, hidden)[0])


@pytest.mark.parametrize("use_estimated_priv", [False, True])
def test_labels_use_the_privileged_state_the_teacher_acted_on(tmp_path, use_estimated_priv):
    """By default a label is the teacher's action on x^p_t as it trained: the true one, or the
    estimator's where the teacher's rollouts acted on it (EP)."""
    torch.manual_seed(0)
    env = ToyPointMassEnv(ENV)
    cfg = toy_teacher_config(ENV, num_steps_per_env=4, hidden=16)
    cfg.ppo.use_estimated_priv = use_estimated_priv
    cfg.runner.print_progress = False
    OnPolicyRunner(env, cfg, tmp_path).learn(1)
    teacher = load_teacher(tmp_path / "last.pt")
    student = StudentPolicy(teacher.actor_critic, env.obs_sizes, DEPTH,
                            adaptation=teacher.adaptation, estimator=teacher.estimator)
    trainer = DaggerTrainer(student, DaggerConfig(num_steps_per_window=1))
    obs = env.reset()
    normalized = teacher.normalize(obs)
    window, _, _ = trainer.collect(env, teacher, obs, student.initial_hidden(env.num_envs))
    expected = teacher.act(normalized, estimated_priv=use_estimated_priv)
    other = teacher.act(normalized, estimated_priv=not use_estimated_priv)
    torch.testing.assert_close(window.teacher_actions[0], expected)
    assert not torch.allclose(expected, other)
