"""LeepsGymEnv (gym_env.py): Gymnasium reset/step/spaces and gymnasium's own env checker."""
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from leeps_drake import gym_env  # noqa: E402
from leeps_drake.env import CurriculumConfig, EnvConfig  # noqa: E402
from leeps_drake.gym_env import LeepsGymEnv  # noqa: E402

DEFAULT_GROUPS = ("proprio", "priv", "scan", "apex", "factors")


def make(**kw) -> LeepsGymEnv:
    cfg = EnvConfig(num_envs=8, terrain_pool_size=8, curriculum=CurriculumConfig(kinds=["flat"]))
    return LeepsGymEnv(cfg, **kw)


def test_spaces_reset_and_step():
    env = make()
    assert env.env.num_envs == 1  # num_envs is replaced, not the caller's 8
    assert isinstance(env.observation_space, gym.spaces.Dict)
    assert set(env.observation_space.keys()) == set(DEFAULT_GROUPS)  # gymnasium sorts keys
    assert env.action_space.shape == (12,)
    np.testing.assert_array_equal(env.action_space.high, np.float32(4.8))  # pd.action_clip
    np.testing.assert_array_equal(env.action_space.low, np.float32(-4.8))
    obs, info = env.reset(seed=3)
    assert info == {}
    assert set(obs) == set(DEFAULT_GROUPS)
    for g in DEFAULT_GROUPS:
        assert obs[g].shape == (env.env.obs_sizes[g],) and obs[g].dtype == np.float32
    assert obs in env.observation_space
    obs2, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert obs2 in env.observation_space
    assert isinstance(reward, float) and np.isfinite(reward)
    assert terminated is False and truncated is False
    assert info == {}  # no summary until an episode ends
    assert not np.shares_memory(obs["proprio"], obs2["proprio"])


def test_seeded_reset_is_deterministic_and_seeds_differ():
    env = make()
    a, _ = env.reset(seed=5)
    env.step(np.ones(12, np.float32))
    b, _ = env.reset(seed=5)
    c, _ = env.reset(seed=6)
    for g in DEFAULT_GROUPS:
        np.testing.assert_array_equal(a[g], b[g])
    assert not np.array_equal(a["factors"], c["factors"])
    d, _ = env.reset()  # unseeded: continues the rng, a new randomization
    assert not np.array_equal(c["factors"], d["factors"])
    # Unseeded from the start (Gymnasium's rule: a seed from entropy), two copies differ.
    e, f = make().reset()[0], make().reset()[0]
    assert not np.array_equal(e["factors"], f["factors"])


def test_flatten_and_obs_groups():
    env = make(obs_groups=("proprio", "history"), flatten=True)
    obs, _ = env.reset(seed=0)
    sizes = env.env.obs_sizes
    assert isinstance(env.observation_space, gym.spaces.Box)
    assert obs.shape == env.observation_space.shape == (sizes["proprio"] + sizes["history"],)
    assert obs in env.observation_space
    np.testing.assert_array_equal(obs[:sizes["proprio"]], obs[-sizes["proprio"]:])  # history
    with pytest.raises(ValueError, match="unknown observation group.*depth.*known: proprio"):
        make(obs_groups=("proprio", "depth"))


@pytest.mark.parametrize("bootstrap", [False, True])
def test_time_out_ends_the_episode_and_waits_for_reset(bootstrap):
    cfg = EnvConfig(num_envs=1, terrain_pool_size=8, curriculum=CurriculumConfig(kinds=["flat"]))
    cfg.termination.bootstrap_time_outs = bootstrap
    env = LeepsGymEnv(cfg)
    env.reset(seed=0)
    for _ in range(399):
        _, _, terminated, truncated, info = env.step(np.zeros(12))
        assert not (terminated or truncated)
    obs, _, terminated, truncated, info = env.step(np.zeros(12))
    # The time left is observed: the limit is part of the task unless told otherwise.
    assert (truncated, terminated) == ((True, False) if bootstrap else (False, True))
    ep = info["leeps_episode"]
    assert ep["success"] == 0.0 and "traversed" in ep and ep["end/time_out"] == 1.0
    assert not any(k.startswith("n/") for k in ep)
    # time_left of the episode's last observation, not of a fresh episode
    assert obs["proprio"][-1] == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(12))
    obs, _ = env.reset()
    assert obs["proprio"][-1] == 1.0


def test_fall_is_terminated_not_truncated():
    env = make()
    env.reset(seed=0)
    inner = env.env
    inst = inner.instances[0]
    q = inst.standing_state([0.0, 0.0, 0.3])
    q[0:4] = [0.0, 1.0, 0.0, 0.0]  # upside down
    inst.set_state(q, np.zeros(18))
    inner.q_full[0] = q
    _, reward, terminated, truncated, info = env.step(np.zeros(12))
    assert terminated and not truncated
    assert info["leeps_episode"]["rew_termination"] == -10.0
    assert reward < -9.9


def test_episode_statistics_wrappers_see_their_own_key():
    """Gymnasium's RecordEpisodeStatistics (CleanRL, SB3-style loggers) owns info["episode"];
    the env's summary travels as info["leeps_episode"]."""
    env = gym.wrappers.RecordEpisodeStatistics(make())
    env.reset(seed=0)
    inner = env.unwrapped.env
    q = inner.instances[0].standing_state([0.0, 0.0, 0.3])
    q[0:4] = [0.0, 1.0, 0.0, 0.0]  # upside down: the episode ends at the next step
    inner.instances[0].set_state(q, np.zeros(18))
    inner.q_full[0] = q
    _, _, terminated, _, info = env.step(np.zeros(12))
    assert terminated and info["episode"]["l"] == 1
    assert info["leeps_episode"]["end/tilt"] == 1.0


def test_a_broken_simulation_is_truncated_with_a_finite_last_observation(monkeypatch):
    env = make()
    env.reset(seed=0)
    world = env.env.worlds[0]
    read = world.read_state

    def broken(out):
        read(out)
        out[:, 7:10] = np.nan  # three joint angles
    monkeypatch.setattr(world, "read_state", broken)
    obs, _, terminated, truncated, info = env.step(np.zeros(12))
    assert truncated and not terminated and info["leeps_episode"]["end/broken"] == 1.0
    assert obs in env.observation_space


@pytest.mark.parametrize("flatten", [False, True])
def test_gymnasium_env_checker_passes(flatten):
    env = make(flatten=flatten)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # No render modes, and no registered spec to make them from.
        check_env(env, skip_render_check=True)
    messages = [str(w.message) for w in caught]
    # The one remark: the action box is +-action_clip (4.8), not the [-1, 1] it recommends.
    assert all("symmetric and normalized" in m for m in messages), messages


def test_missing_gymnasium_raises_an_install_hint(monkeypatch):
    monkeypatch.setattr(gym_env, "gym", None)
    with pytest.raises(ImportError, match="pip install gymnasium"):
        LeepsGymEnv()


def test_a_config_of_several_kinds_is_refused_since_one_env_trains_one():
    """The one env would train the first kind only; the default config is flat ground."""
    cfg = EnvConfig(terrain_pool_size=8, curriculum=CurriculumConfig(kinds=["flat", "rough"]))
    with pytest.raises(ValueError, match="leave rough unused; name one kind"):
        LeepsGymEnv(cfg)
    assert LeepsGymEnv().env.cfg.curriculum.kinds == ["flat"]
