"""Pure PPO / ROA rules on hand-built inputs."""
import dataclasses

import numpy as np
import pytest
import torch

from leeps_drake.policies.encoders import EncoderConfig
from training.ppo import adaptive_learning_rate, gaussian_kl, roa_coefficient, roa_regularization


def test_adaptive_kl_learning_rate_rule():
    target = 0.01
    assert adaptive_learning_rate(1e-3, 0.021, target) == pytest.approx(1e-3 / 1.5)
    assert adaptive_learning_rate(1e-3, 0.004, target) == pytest.approx(1.5e-3)
    assert adaptive_learning_rate(1e-3, 0.01, target) == 1e-3
    assert adaptive_learning_rate(1e-3, 0.02, target) == 1e-3  # exactly 2x: unchanged
    assert adaptive_learning_rate(1.2e-5, 1.0, target) == 1e-5  # floor
    assert adaptive_learning_rate(9e-3, 0.0, target) == 1e-2  # ceiling


def test_gaussian_kl():
    mu, std = torch.zeros(5, 2), torch.ones(5, 2)
    assert gaussian_kl(mu, std, mu, std).abs().item() < 1e-4
    # KL(N(0,1) || N(1,1)) = 0.5 per dim
    assert gaussian_kl(mu, std, mu + 1.0, std).item() == pytest.approx(1.0, abs=1e-4)


def test_roa_coefficient_schedule():
    schedule = [0.0, 0.1, 2000.0, 3000.0]  # EP
    assert roa_coefficient(0, schedule) == 0.0
    assert roa_coefficient(2000, schedule) == 0.0
    assert roa_coefficient(3500, schedule) == pytest.approx(0.05)
    assert roa_coefficient(5000, schedule) == pytest.approx(0.1)
    assert roa_coefficient(99999, schedule) == pytest.approx(0.1)


def test_roa_regularization_zero_when_latents_match_and_gradient_to_priv_only():
    z = torch.randn(4, 20, requires_grad=True)
    z_hist = z.detach().clone().requires_grad_(True)
    reg = roa_regularization(z, z_hist)
    assert reg.item() == 0.0
    reg.backward()
    assert torch.isfinite(z.grad).all()  # no NaN from the norm at 0
    assert z_hist.grad is None  # stop-gradient on z_hist

    z2 = torch.zeros(2, 2, requires_grad=True)
    reg2 = roa_regularization(z2, torch.tensor([[3.0, 4.0], [0.0, 1.0]]))
    assert reg2.item() == pytest.approx((5.0 + 1.0) / 2)  # plain L2 norm, not squared


@pytest.mark.parametrize("schedule, expected", [("fixed", 2e-4), ("adaptive", 3e-4)])
def test_resume_learning_rate(schedule, expected):
    """A fixed schedule resumes at the config's rate (so a resume can lower it); an adaptive one
    keeps the rate it had adapted to."""
    import dataclasses

    from leeps_drake.policies.actor_critic import PolicyConfig, TeacherActorCritic
    from training.ppo import PPO, PPOConfig
    sizes = {"proprio": 4, "priv": 2, "scan": 3, "apex": 2, "factors": 2}
    ac = TeacherActorCritic(sizes, 2, PolicyConfig())
    roa = dataclasses.replace(PPOConfig().roa, enabled=False)
    saved = PPO(ac, PPOConfig(schedule=schedule, learning_rate=3e-4, roa=roa)).state_dict()
    resumed = PPO(ac, PPOConfig(schedule=schedule, learning_rate=2e-4, roa=roa))
    resumed.load_state_dict(saved)
    assert resumed.learning_rate == pytest.approx(expected)
    assert resumed.optimizer.param_groups[0]["lr"] == pytest.approx(expected)


def test_fixed_learning_rate_steps():
    import dataclasses

    from leeps_drake.policies.actor_critic import PolicyConfig, TeacherActorCritic
    from training.ppo import PPO, PPOConfig
    sizes = {"proprio": 4, "priv": 2, "scan": 3, "apex": 2, "factors": 2}
    ac = TeacherActorCritic(sizes, 2, PolicyConfig())
    roa = dataclasses.replace(PPOConfig().roa, enabled=False)
    ppo = PPO(ac, PPOConfig(schedule="fixed", learning_rate=3e-4, roa=roa,
                            learning_rate_steps=[[100, 2e-4], [500, 1e-4]]))
    assert [ppo.fixed_rate(i) for i in (0, 99, 100, 499, 500, 10**6)] == [
        3e-4, 3e-4, 2e-4, 2e-4, 1e-4, 1e-4]
    for bad in ([[500, 1e-4], [100, 2e-4]], [[10, 0.0]], [[-1, 1e-4]]):
        with pytest.raises(ValueError, match="learning_rate_steps"):
            PPO(ac, PPOConfig(schedule="fixed", roa=roa, learning_rate_steps=bad))
    with pytest.raises(ValueError, match="needs schedule: fixed"):
        PPO(ac, PPOConfig(schedule="adaptive", roa=roa, learning_rate_steps=[[1, 1e-4]]))


def test_bounds_loss_is_the_squared_excess_beyond_the_bounds():
    from training.ppo import bounds_loss
    bounds = torch.tensor([[-1.0, -2.0], [1.0, 0.5]])
    mean = torch.tensor([[0.0, 0.0], [3.0, -2.5], [-1.5, 1.5]], requires_grad=True)
    loss = bounds_loss(mean, bounds)
    assert loss.item() == pytest.approx((0.0 + (2.0 ** 2 + 0.5 ** 2) + (0.5 ** 2 + 1.0 ** 2)) / 3)
    loss.backward()
    # Inside: no gradient; outside: a gradient descent step moves the mean back inward.
    assert torch.equal(mean.grad[0], torch.zeros(2))
    assert mean.grad[1, 0] > 0 and mean.grad[1, 1] < 0 and mean.grad[2, 0] < 0


def test_bounds_loss_needs_action_bounds():
    from leeps_drake.policies.actor_critic import PolicyConfig, TeacherActorCritic
    from training.ppo import PPO, PPOConfig, RoaConfig
    ac = TeacherActorCritic({"proprio": 4}, 2, PolicyConfig(
        state_groups=["proprio"], critic_groups=["proprio"],
        scan_encoder=EncoderConfig(enabled=False), apex_encoder=EncoderConfig(enabled=False),
        factor_encoder=EncoderConfig(enabled=False), actor_hidden=[8], critic_hidden=[8]))
    cfg = PPOConfig(bounds_loss_coef=1.0, roa=RoaConfig(enabled=False))
    with pytest.raises(ValueError, match="bounds_loss_coef > 0 needs an env with action_bounds"):
        PPO(ac, cfg)
    with pytest.raises(ValueError, match=r"action_bounds must be \(2, 2\)"):
        PPO(ac, cfg, action_bounds=np.zeros((2, 3)))
    PPO(ac, cfg, action_bounds=np.array([[-1, -1], [1, 1.0]]))


def _toy_mirror():
    """The toy env's y -> -y: proprio [g-p (2), last action (2)], priv v (2), actions (2)."""
    flip = (np.arange(2), np.array([1.0, -1.0]))
    return {"proprio": (np.arange(4), np.array([1.0, -1.0, 1.0, -1.0])), "priv": flip,
            "actions": flip}


def test_mirror_of_normalized_groups_is_the_normalized_mirror():
    from training.mirror import ObservationMirror
    from training.normalizer import ObservationNormalizer
    rng = np.random.default_rng(0)
    spec = {"a": (np.array([1, 0, 2]), np.array([-1.0, -1.0, 1.0])), "actions": (np.arange(1),
                                                                                np.ones(1))}
    norm = ObservationNormalizer({"a": 3}, clip=50.0)
    norm.update({"a": rng.normal(loc=[1.0, -2.0, 0.5], scale=[0.5, 2.0, 3.0], size=(100, 3))})
    mirror = ObservationMirror(spec, {"a": 3}, ["a"], 1)
    mirror.set_normalization(*norm.affine(), norm.clip)
    x = rng.normal(size=(7, 3))
    x_m = x[:, [1, 0, 2]] * [-1.0, -1.0, 1.0]
    got = mirror.observations({"a": torch.as_tensor(norm.normalize({"a": x})["a"])})["a"]
    torch.testing.assert_close(got, torch.as_tensor(norm.normalize({"a": x_m})["a"]),
                               atol=1e-5, rtol=1e-5)


def test_mirror_loss_needs_a_mirror_of_every_actor_group():
    from leeps_drake.policies.actor_critic import PolicyConfig, TeacherActorCritic
    from training.ppo import PPO, PPOConfig, RoaConfig
    ac = TeacherActorCritic({"proprio": 4, "priv": 2}, 2, PolicyConfig(
        critic_groups=["proprio"], scan_encoder=EncoderConfig(enabled=False),
        apex_encoder=EncoderConfig(enabled=False), factor_encoder=EncoderConfig(enabled=False),
        actor_hidden=[8], critic_hidden=[8]))
    sizes = {"proprio": 4, "priv": 2}
    cfg = PPOConfig(mirror_loss_coef=1.0, roa=RoaConfig(enabled=False))
    with pytest.raises(ValueError, match="mirror_loss_coef > 0 needs an env with a mirror"):
        PPO(ac, cfg)
    spec = _toy_mirror()
    with pytest.raises(ValueError, match="the env's mirror has no priv"):
        PPO(ac, cfg, mirror={k: v for k, v in spec.items() if k != "priv"}, obs_sizes=sizes)
    with pytest.raises(ValueError, match="mirror of 'priv' does not undo itself"):
        PPO(ac, cfg, mirror=dict(spec, priv=(np.array([1, 0]), np.array([1.0, -1.0]))),
            obs_sizes=sizes)
    with pytest.raises(ValueError, match="ppo.mirror_loss_fraction must lie in"):
        PPO(ac, dataclasses.replace(cfg, mirror_loss_fraction=0.0), mirror=spec,
            obs_sizes=sizes)
    ppo = PPO(ac, cfg, mirror=spec, obs_sizes=sizes)
    obs = {"proprio": torch.randn(16, 4), "priv": torch.randn(16, 2)}
    assert ppo.mirror_loss(obs).item() > 0
    # Only the first ceil(fraction x minibatch) rows enter the loss: the rest may be anything.
    quarter = PPO(ac, dataclasses.replace(cfg, mirror_loss_fraction=0.25), mirror=spec,
                  obs_sizes=sizes)
    spoiled = {g: torch.cat([o[:4], 1e3 * torch.randn_like(o[4:])]) for g, o in obs.items()}
    assert quarter.mirror_loss_rows(16) == 4 and ppo.mirror_loss_rows(16) == 16
    assert PPO(ac, dataclasses.replace(cfg, mirror_loss_fraction=0.07), mirror=spec,
               obs_sizes=sizes).mirror_loss_rows(100) == 7  # 0.07 * 100 = 7.000000000000001
    torch.testing.assert_close(quarter.mirror_loss(spoiled),
                               ppo.mirror_loss({g: o[:4] for g, o in obs.items()}))
    # A policy that acts 0 everywhere is its own mirror image.
    with torch.no_grad():
        for p in ac.actor.parameters():
            p.zero_()
    assert ppo.mirror_loss(obs).item() == 0.0
