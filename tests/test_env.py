"""The batched LeepsEnv (env.py) on small flat configs: determinism, layouts, episode ends,
rewards read from the simulated state, the curriculum, process workers and config errors."""
import dataclasses

import numpy as np
import pytest

from leeps_drake.config import load_config, override_config
from leeps_drake.env import END_REASONS, CurriculumConfig, EnvConfig, LeepsEnv
from leeps_drake.env_config import default_reward_weights
from leeps_drake.observations import (FACTOR, FACTOR_LAYOUT, PRIV, PRIV_LAYOUT, PROPRIO,
                                      PROPRIO_LAYOUT, layout_size)
from leeps_drake.env_instance import NV
from leeps_drake.robot import DEFAULT_Q
from leeps_drake.vec_env import ProcessVecEnv, SerialVecEnv

DT = 0.02
GROUPS = {"proprio", "priv", "scan", "apex", "factors", "history"}


def small_config(num_envs=2, kinds=("flat",), seed=0) -> EnvConfig:
    return EnvConfig(num_envs=num_envs, seed=seed, terrain_pool_size=8,
                     curriculum=CurriculumConfig(kinds=list(kinds)))


def place_base(env: LeepsEnv, i: int, xy, *, z: float = 0.28, yaw: float = 0.0,
               quat_wxyz=None, v_base=(0.0,) * 6) -> None:
    """Puts env i's base at (xy, z) with joints at the default pose; v_base = [w_WB, v_WB]."""
    inst = env.instances[i]
    q = inst.standing_state([xy[0], xy[1], z], yaw)
    if quat_wxyz is not None:
        q[0:4] = quat_wxyz
    v = np.zeros(NV)
    v[0:6] = v_base
    inst.set_state(q, v)
    env.q_full[i], env.v_full[i] = q, v


def rollout(config: EnvConfig, steps: int, action_seed: int = 7):
    env = LeepsEnv(config)
    rng = np.random.default_rng(action_seed)
    obs = [{k: v.copy() for k, v in env.reset().items()}]
    rewards, dones = [], []
    for k in range(steps):
        if k == steps // 2:
            env.t[0] = config.episode_length - DT  # env 0 times out and resets mid-rollout
        o, r, d, _ = env.step(rng.uniform(-1.0, 1.0, size=(config.num_envs, 12)))
        obs.append({k: v.copy() for k, v in o.items()})
        rewards.append(r.copy())
        dones.append(d.copy())
    return obs, np.array(rewards), np.array(dones)


def assert_same_rollouts(a, b):
    """Two rollout() results equal bit for bit: every observation group, reward and done."""
    for oa, ob in zip(a[0], b[0]):
        for k in GROUPS:
            np.testing.assert_array_equal(oa[k], ob[k], err_msg=k)
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2], b[2])


def test_same_seed_same_rollout_different_seed_differs_and_all_finite():
    cfg = small_config(kinds=("flat", "barrier"))
    a = rollout(cfg, 100)
    assert_same_rollouts(a, rollout(cfg, 100))
    obs_a, rew_a, done_a = a
    assert done_a[:, 0].sum() == 1
    obs_c, rew_c, _ = rollout(small_config(kinds=("flat", "barrier"), seed=1), 100)
    assert not np.array_equal(obs_a[0]["factors"], obs_c[0]["factors"])  # randomization
    assert not np.array_equal(obs_a[-1]["proprio"], obs_c[-1]["proprio"])
    assert not np.array_equal(rew_a, rew_c)
    for o in obs_a:
        for k in GROUPS:
            assert np.all(np.isfinite(o[k])), k
    assert np.all(np.isfinite(rew_a))


def test_point_contact_steps_exactly_as_drakes_hydroelastic_fallback():
    """No geometry has hydroelastic properties, so the fallback's point pairs are ours exactly."""
    cfg = small_config(kinds=("barrier", "tunnel", "stairs"), num_envs=3)
    fallback = override_config(
        cfg, "{scene: {physics: {contact_model: hydroelastic_with_fallback}}}")
    assert cfg.scene.physics.contact_model == "point"
    assert_same_rollouts(rollout(cfg, 60), rollout(fallback, 60))


def test_observation_shapes_and_documented_layouts():
    cfg = small_config(num_envs=3)
    env = LeepsEnv(cfg)
    obs = env.reset()
    n = cfg.num_envs
    assert set(obs) == set(env.obs_sizes) == GROUPS
    for k, size in env.obs_sizes.items():
        assert obs[k].shape == (n, size) and obs[k].dtype == np.float32, k
    assert env.obs_sizes["proprio"] == layout_size(PROPRIO_LAYOUT) == 46
    assert env.obs_sizes["priv"] == layout_size(PRIV_LAYOUT) == 9
    assert env.obs_sizes["factors"] == layout_size(FACTOR_LAYOUT) == 15
    assert env.obs_sizes["history"] == cfg.history_length * 46
    assert (env.obs_sizes["scan"], env.obs_sizes["apex"]) == (208, 33)

    # The first observation of an upright robot spawned at rest above flat ground (top z = 0).
    p, qi = env.q_full[:, 4:7], np.arange(7, 19)  # the robot layout's joints
    pr, pv, fa = obs["proprio"], obs["priv"], obs["factors"]
    np.testing.assert_allclose(pr[:, PROPRIO["gravity_b"]], [[0, 0, -1]] * n, atol=1e-6)
    np.testing.assert_allclose(pr[:, PROPRIO["dof_pos"]], env.q_full[:, qi] - DEFAULT_Q,
                               atol=1e-6)
    np.testing.assert_array_equal(pr[:, PROPRIO["ang_vel_b"]], 0.0)
    np.testing.assert_array_equal(pr[:, PROPRIO["last_action"]], 0.0)
    np.testing.assert_allclose(np.linalg.norm(pr[:, PROPRIO["goal_dir_b"]], axis=1), 1.0,
                               atol=1e-6)
    d = np.linalg.norm(env.goal[:, :2] - p[:, :2], axis=1)
    np.testing.assert_allclose(pr[:, PROPRIO["goal_dist"]].ravel(), d / 5.0, rtol=1e-6)
    np.testing.assert_array_equal(pr[:, PROPRIO["time_left"]], 1.0)
    np.testing.assert_array_equal(pv[:, PRIV["foot_contact"]], 0.0)
    np.testing.assert_allclose(pv[:, PRIV["base_height"]].ravel(), cfg.scene.spawn_height,
                               atol=1e-6)
    np.testing.assert_allclose(pv[:, PRIV["goal_dz"]].ravel(), -cfg.scene.spawn_height,
                               atol=1e-6)
    np.testing.assert_allclose(fa[:, FACTOR["added_mass"]].ravel(), env.added_mass / 3.0,
                               rtol=1e-6)
    np.testing.assert_allclose(fa[:, FACTOR["motor_strength"]], env.motor_strength - 1.0,
                               atol=1e-6)
    np.testing.assert_allclose(obs["scan"], cfg.scene.spawn_height, atol=1e-6)  # flat course
    np.testing.assert_array_equal(obs["apex"], cfg.scan.apex_max)  # open sky
    hist = obs["history"].reshape(n, cfg.history_length, 46)
    np.testing.assert_array_equal(hist, np.repeat(pr[:, None], cfg.history_length, axis=1))

    first = pr.copy()
    obs = env.step(np.zeros((n, 12)))[0]
    hist = obs["history"].reshape(n, cfg.history_length, 46)
    np.testing.assert_array_equal(hist[:, -1], obs["proprio"])  # oldest first
    np.testing.assert_array_equal(hist[:, -2], first)
    np.testing.assert_allclose(obs["proprio"][:, PROPRIO["time_left"]], 1.0 - DT / 8.0)


@pytest.mark.parametrize("bootstrap", [False, True])
def test_time_out_at_8_s_is_flagged_with_an_episode_summary(bootstrap):
    cfg = small_config()
    cfg.termination.bootstrap_time_outs = bootstrap
    env = LeepsEnv(cfg)
    env.reset()
    zero = np.zeros((2, 12))
    for _ in range(399):
        _, _, done, infos = env.step(zero)
        assert not done.any()
    _, _, done, infos = env.step(zero)
    # A time-out ends the episode; the learner bootstraps it only if asked (the time left is
    # an input: by default the 8 s limit is part of the task).
    assert done.all() and (infos["time_outs"] == bootstrap).all()
    ep = infos["episode"]
    assert ep["length_s"] == pytest.approx(8.0)
    assert ep["success"] == 0.0 and ep["traversed"] < 0.1  # stood near the start
    assert ep["rew_termination"] == 0.0 and "success/flat" in ep
    np.testing.assert_array_equal(env.t, 0.0)  # auto-reset
    assert [END_REASONS[r] for r in env.last_end_reason] == ["time_out"] * 2
    assert ep["end/time_out"] == 1.0 and ep["end/tilt"] == 0.0
    assert ep["n/success/flat"] == 2  # the weight of success/flat (leeps_drake.episode_info)


@pytest.mark.parametrize("where", ["begin_step", "generalized_contact_forces", "finish_step"])
def test_a_solver_failure_cuts_the_world_bootstrapped_and_is_named_broken(monkeypatch, where):
    """A failure in any part of a world's control period: its first physics steps, the last
    step's contact solve (read first) or that step."""
    env = LeepsEnv(small_config())
    env.reset()
    for _ in range(5):
        env.step(np.zeros((2, 12)))
    env.curriculum.levels[:] = 2
    monkeypatch.setattr(env.worlds[0], where, lambda *args: False)
    _, r, done, infos = env.step(np.zeros((2, 12)))
    assert done.all() and infos["time_outs"].all()  # bootstrapped (with time-outs or not)
    assert infos["episode"]["rew_termination"] == 0.0
    assert [END_REASONS[k] for k in env.last_end_reason] == ["broken"] * 2
    assert infos["episode"]["end/broken"] == 1.0
    assert env.broken_episodes == 2 and env.world_failures == 1
    # Cut after 0.12 s, far short of the course: no demotion (the simulator's fault).
    np.testing.assert_array_equal(env.curriculum.levels, 2)


def test_a_non_finite_state_is_cut_bootstrapped_and_the_batch_goes_on(monkeypatch):
    """NaN joint angles read back from a world (its feet's positions NaN too): that world's envs
    end as broken, the others step on, and the next step starts from a reset state."""
    cfg = small_config(num_envs=3)
    cfg.robots_per_world = 2  # worlds of 2 and 1
    env = LeepsEnv(cfg)
    env.reset()
    world = env.worlds[0]
    read = world.read_state

    def nan_joints(out):
        read(out)
        out[:, 7:10] = np.nan
    monkeypatch.setattr(world, "read_state", nan_joints)
    _, r, done, infos = env.step(np.zeros((3, 12)))
    broken = [END_REASONS[k] == "broken" for k in env.last_end_reason]
    assert np.isfinite(r).all() and done[:2].all() and infos["time_outs"][:2].all()
    assert broken[:2] == [True, True] and not done[2]
    assert env.broken_episodes == 2
    monkeypatch.setattr(world, "read_state", read)
    obs, r, done, _ = env.step(np.zeros((3, 12)))
    assert np.isfinite(r).all() and not done.any()
    assert all(np.isfinite(x).all() for x in obs.values())


def test_flipped_trunk_terminates_as_failure_and_pays_the_penalty():
    env = LeepsEnv(small_config())
    env.reset()
    for _ in range(5):
        env.step(np.zeros((2, 12)))
    env.curriculum.levels[0] = 2
    start_xy, goal_xy = env.q_full[0, 4:6].copy(), env.goal[0, :2].copy()
    place_base(env, 0, start_xy, z=0.3, quat_wxyz=[0.0, 1.0, 0.0, 0.0])  # roll = pi
    _, r, done, infos = env.step(np.zeros((2, 12)))
    assert done[0] and not infos["time_outs"][0]
    assert not done[1]
    assert infos["episode"]["rew_termination"] == -10.0  # once, not * dt
    assert r[0] < -9.9
    assert env.curriculum.levels[0] == 1  # a failure demotes
    assert END_REASONS[env.last_end_reason[0]] == "tilt"
    assert infos["episode"]["end/tilt"] == 1.0 and infos["episode"]["end/time_out"] == 0.0
    assert env.last_distance[0] == pytest.approx(np.linalg.norm(goal_xy - start_xy), abs=0.01)


def test_a_fall_into_the_pit_ends_as_low_base_though_the_pit_floor_is_far_below():
    """Standing on the floor of a 1 m gap pit the base is 0.28 m over the ground under it, but
    below min_base_z: a failure (no promotion by its progress along the course)."""
    for min_z, ends in ((-0.25, True), (-2.0, False)):
        cfg = small_config(num_envs=1, kinds=("gap",))
        cfg.curriculum = dataclasses.replace(cfg.curriculum, eval_difficulty=1.0)
        cfg.termination = dataclasses.replace(cfg.termination, min_base_z=min_z)
        env = LeepsEnv(cfg)
        env.reset()
        g = env.grid
        j = int(round((0.0 - g.y0) / g.resolution))  # the course's centre line
        i = int(np.flatnonzero(env.height_maps[0, :, j] < -0.9)[0]) + 2  # into the pit
        floor = float(env.height_maps[0, i, j])
        place_base(env, 0, (g.x0 + i * g.resolution, 0.0), z=floor + 0.28)
        _, _, done, infos = env.step(np.zeros((1, 12)))
        assert done[0] == ends and not infos["time_outs"][0]
        if ends:
            assert END_REASONS[env.last_end_reason[0]] == "low_base"


def test_a_fall_next_to_the_target_is_not_a_success():
    """Tipped over 0.2 m from the target: the episode ends by tilt within success_radius, and
    it is a failure, not a success."""
    env = LeepsEnv(small_config())
    env.reset()
    for _ in range(5):
        env.step(np.zeros((2, 12)))
    place_base(env, 0, env.goal[0, :2] - [0.2, 0.0], z=0.3, quat_wxyz=[0.0, 1.0, 0.0, 0.0])
    _, _, done, infos = env.step(np.zeros((2, 12)))
    assert done[0] and END_REASONS[env.last_end_reason[0]] == "tilt"
    assert env.last_distance[0] < env.cfg.success_radius and not env.last_success[0]
    assert infos["episode"]["success"] == 0.0


def test_trunk_contact_ends_the_episode_only_when_configured():
    """legged_gym ends an episode on trunk contact; with termination.trunk_contact false (EP)
    it goes on and pays the trunk_collision term instead."""
    for ends in (True, False):
        cfg = small_config()
        # Upside down is not a tilt here, so the trunk contact is the only cause.
        cfg.termination = dataclasses.replace(cfg.termination, trunk_contact=ends,
                                              max_roll=4.0, max_pitch=4.0, min_base_height=0.0)
        cfg.rewards = dict(cfg.rewards, trunk_collision=-1.0)
        env = LeepsEnv(cfg)
        env.reset()
        for _ in range(5):
            env.step(np.zeros((2, 12)))
        # Upside down with the legs in the air: the trunk (0.057 m half height) alone touches.
        place_base(env, 0, env.q_full[0, 4:6].copy(), z=0.055, quat_wxyz=[0.0, 1.0, 0.0, 0.0])
        before = env.episode_sums["trunk_collision"].copy()
        _, r, done, infos = env.step(np.zeros((2, 12)))
        assert env.body_contact[0, 0] and not env.body_contact[0, 1]
        assert not env.body_contact[1, 0]
        if ends:
            assert done[0] and END_REASONS[env.last_end_reason[0]] == "body_contact"
            assert not done[1]
        else:
            assert not done.any()
            np.testing.assert_allclose(env.episode_sums["trunk_collision"] - before,
                                       [-1.0 * DT, 0.0])


def test_walking_toward_goal_earns_more_exploration_than_standing_or_walking_away():
    env = LeepsEnv(small_config(num_envs=3))
    env.reset()
    for _ in range(25):  # settle on the ground
        env.step(np.zeros((3, 12)))
    expl, stall = env.episode_sums["exploration"], env.episode_sums["stall"]
    e0, s0 = expl.copy(), stall.copy()
    for _ in range(5):
        for i, speed in enumerate((0.5, 0.0, -0.5)):  # toward, still, away [m/s]
            d = env.goal[i, :2] - env.q_full[i, 4:6]
            v = speed * d / np.linalg.norm(d)
            place_base(env, i, env.q_full[i, 4:6], z=env.q_full[i, 6],
                       v_base=[0, 0, 0, v[0], v[1], 0.0])
        env.step(np.zeros((3, 12)))
    gain, stalled = expl - e0, stall - s0
    assert gain[0] > gain[1] > gain[2]
    # Speed toward the goal / cap (1 m/s): ~0.5 m/s, a little less after each physics step.
    assert 5 * DT * 0.3 < gain[0] <= 5 * DT * 0.5
    assert -5 * DT * 0.5 <= gain[2] < -5 * DT * 0.3
    assert abs(gain[1]) < 5 * DT * 0.05
    np.testing.assert_allclose(stalled, [0.0, -5 * DT, 0.0])


def test_standing_on_the_target_after_task_start_earns_the_max_task_rate():
    cfg = small_config()
    env = LeepsEnv(cfg)
    env.reset()
    env.t[:] = [6.5, 3.0]  # after and before T_task
    for i in range(2):
        place_base(env, i, env.goal[i, :2])
    task = env.episode_sums["task"]
    before = task.copy()
    env.step(np.zeros((2, 12)))
    gained = task - before
    max_per_step = cfg.rewards["task"] * DT / (cfg.episode_length - cfg.task_start)
    assert gained[0] == pytest.approx(max_per_step, rel=0.01)
    assert gained[1] == 0.0


def test_traversal_past_60_percent_promotes_the_terrain_level():
    env = LeepsEnv(small_config(num_envs=3))
    env.reset()
    assert np.all(env.curriculum.levels == 0)
    env.t[:] = 8.0 - DT  # the next step times out
    line = env.goal[0, :2] - env.start_xy[0]
    place_base(env, 0, env.start_xy[0] + 0.75 * line)  # 75 % of the course
    place_base(env, 1, env.goal[1, :2])  # at the target
    _, _, done, infos = env.step(np.zeros((3, 12)))  # env 2 stays at its start
    assert done.all() and not infos["time_outs"].any()  # time-outs, not bootstrapped
    np.testing.assert_array_equal(env.curriculum.levels, [1, 1, 0])
    ep = infos["episode"]
    assert ep["success"] == pytest.approx(1 / 3)
    assert ep["traversed"] == pytest.approx((0.75 + 1.0) / 3, abs=0.03)
    assert env.tiles[0].difficulty == pytest.approx(1 / 9)  # a new tile at the new level
    assert env.tiles[2].difficulty == 0.0


def test_level_jitter_draws_each_new_tile_near_its_level_and_not_at_eval_difficulty():
    cfg = dataclasses.replace(small_config(num_envs=2), curriculum=CurriculumConfig(
        kinds=["barrier"], level_jitter=1.0, tile_refresh_episodes=1))
    env = LeepsEnv(cfg)
    env.curriculum.levels[:] = 3
    seen = []
    for _ in range(6):
        env.reset()
        seen += [t.difficulty for t in env.tiles]
    seen = np.array(seen)
    assert np.all(np.abs(seen - 3 / 9) <= 0.5 / 9 + 1e-12) and len(np.unique(seen)) == len(seen)
    fixed = dataclasses.replace(cfg, curriculum=dataclasses.replace(cfg.curriculum,
                                                                    eval_difficulty=0.25))
    env = LeepsEnv(fixed)
    env.reset()
    assert [t.difficulty for t in env.tiles] == [0.25, 0.25]
    with pytest.raises(ValueError, match="curriculum.level_jitter"):
        dataclasses.replace(cfg.curriculum, level_jitter=float("nan")).validate()


def test_a_fall_past_60_percent_demotes_when_failures_do_not_promote():
    for promote_failed, level in ((True, 3), (False, 1)):
        cfg = dataclasses.replace(small_config(), curriculum=CurriculumConfig(
            kinds=["flat"], promote_failed=promote_failed))
        env = LeepsEnv(cfg)
        env.reset()
        env.curriculum.levels[0] = 2
        line = env.goal[0, :2] - env.start_xy[0]
        place_base(env, 0, env.start_xy[0] + 0.75 * line, z=0.3,
                   quat_wxyz=[0.0, 1.0, 0.0, 0.0])  # 75 % of the course, upside down
        _, _, done, infos = env.step(np.zeros((2, 12)))
        assert done[0] and not infos["time_outs"][0]
        assert env.curriculum.levels[0] == level


def test_a_target_distance_moves_the_target_and_the_course_to_it():
    env = LeepsEnv(dataclasses.replace(small_config(num_envs=2, kinds=("flat", "stairs")),
                                       target_distance=3.0))
    env.reset()
    np.testing.assert_allclose(env.goal[0], [3.0, 0.0, 0.0])
    assert env.goal[1, 0] == 3.0 and env.goal[1, 2] == pytest.approx(0.2)  # the top landing
    env.t[:] = env.cfg.episode_length - DT  # the next step times out
    place_base(env, 0, env.goal[0, :2])
    line = env.goal[1, :2] - env.start_xy[1]
    place_base(env, 1, env.start_xy[1] + 0.5 * line, z=0.4)
    _, _, done, infos = env.step(np.zeros((2, 12)))
    assert done.all() and env.last_success[0] and not env.last_success[1]
    assert env.last_traversed[0] > 0.9 and env.last_traversed[1] == pytest.approx(0.5, abs=0.05)
    for bad in (-1.0, 0.3, float("inf")):  # negative, inside success_radius, infinite
        with pytest.raises(ValueError, match="target_distance"):
            EnvConfig(target_distance=bad).validate()
    with pytest.raises(ValueError, match="off the 'flat' tile's map"):
        LeepsEnv(dataclasses.replace(small_config(), target_distance=50.0)).reset()


def test_scans_on_overhangs_match_the_scan_functions():
    """The env samples the terrain and apex scans with one shared index (tunnel: both vary)."""
    from leeps_drake.observations import yaw_of
    from leeps_drake.systems.scan_dots import apex_scan, terrain_scan
    env = LeepsEnv(small_config(num_envs=2, kinds=("tunnel", "stairs")))
    env.reset()
    line = env.goal[:, :2] - env.start_xy
    for i in range(2):
        place_base(env, i, env.start_xy[i] + 0.4 * line[i], yaw=0.3)
    obs = env.step(np.zeros((2, 12)))[0]
    sc = env.cfg.scan
    p, yaw = env.q_full[:, 4:7], yaw_of(env._R)
    scan = terrain_scan(env.height_maps, env.grid, p, yaw, env._scan_pts,
                        offset=sc.terrain_offset, clip=(sc.terrain_min, sc.terrain_max))
    apex = apex_scan(env.ceiling_maps, env.grid, p, yaw, env._apex_pts,
                     clip=(sc.apex_min, sc.apex_max))
    np.testing.assert_array_equal(obs["scan"], scan.astype(np.float32))
    np.testing.assert_array_equal(obs["apex"], apex.astype(np.float32))
    assert np.ptp(obs["scan"][1]) > 0.1  # stairs ahead
    assert obs["apex"][0].min() < sc.apex_max  # the tunnel roof


def test_process_workers_match_in_process_envs():
    cfg = small_config()
    vec = ProcessVecEnv(cfg, num_workers=2)
    try:
        singles = [LeepsEnv(small_config(num_envs=1), env_ids=[k]) for k in range(2)]
        obs = vec.reset()
        ref = [e.reset() for e in singles]
        assert vec.obs_sizes == singles[0].obs_sizes
        rng = np.random.default_rng(3)
        for step in range(20):
            for k in GROUPS:
                assert obs[k].shape == (2, vec.obs_sizes[k])
                np.testing.assert_array_equal(obs[k], np.vstack([o[k] for o in ref]),
                                              err_msg=f"{k} at step {step}")
            a = rng.uniform(-1.0, 1.0, size=(2, 12))
            obs, r, done, infos = vec.step(a)
            out = [e.step(a[k:k + 1]) for k, e in enumerate(singles)]
            ref = [o[0] for o in out]
            np.testing.assert_array_equal(r, np.concatenate([o[1] for o in out]))
            np.testing.assert_array_equal(done, np.concatenate([o[2] for o in out]))
    finally:
        vec.close()


def test_process_workers_log_the_curriculum_levels():
    """When episodes end, the lockstep workers' curriculum levels reach infos["log"] (mean level
    averaged, highest level kept), as the in-process env's do."""
    cfg = small_config()
    cfg.episode_length, cfg.task_start = 0.2, 0.1  # every episode times out at step 10
    vec = ProcessVecEnv(cfg, num_workers=2)
    try:
        parts = vec.curriculum_state()
        parts[0]["levels"], parts[1]["levels"] = [3], [6]
        vec.load_curriculum_state(parts)
        vec.reset()
        for _ in range(10):
            _, _, done, infos = vec.step(np.zeros((2, 12)))
        assert done.all()  # standing at the start: both demoted, to 2 and 5
        assert infos["log"] == {"level/flat": 3.5, "max_level/flat": 5.0}
    finally:
        vec.close()


def test_serial_env_resumes_one_curriculum_part_and_a_workers_split():
    """Its own part loads as saved; a 2-worker checkpoint's two parts (flat at 3 and 4, rough
    at 5 and 7) are pooled by kind: the one flat env gets the first saved flat level, the
    rough env the first rough one; another kind list is refused."""
    env = SerialVecEnv(small_config(num_envs=2, kinds=("flat", "rough")))
    env.curriculum.levels[:] = [3, 5]
    parts = env.curriculum_state()
    env.curriculum.levels[:] = 0
    env.load_curriculum_state(parts)
    np.testing.assert_array_equal(env.curriculum.levels, [3, 5])
    other = dict(parts[0], levels=np.array([4, 7]))
    env.curriculum.levels[:] = 0
    env.load_curriculum_state([parts[0], other])
    np.testing.assert_array_equal(env.curriculum.levels, [3, 5])
    with pytest.raises(ValueError, match="curriculum mismatch"):
        env.load_curriculum_state([parts[0], dict(other, kinds=["flat", "slope"])])


def test_repartition_deals_saved_levels_by_kind_over_other_parts():
    """Two saved parts of 4 envs (kinds 0, 0, 1, 1) dealt over three parts of 3 (kinds 0, 1,
    1): kind 0's saved levels 1, 2, 3, 4 go in order to the three kind-0 envs, kind 1's 5, 6,
    7, 8 to the first four kind-1 envs; the sixth kind-1 env gets the mean (6); every part
    keeps its own random state."""
    from leeps_drake.terrain.curriculum import repartition
    base = {"kinds": ["a", "b"], "num_levels": 10}
    saved = [dict(base, kind_index=np.array([0, 0, 1, 1]), levels=np.array([1, 2, 5, 6]),
                  rng_state="saved0"),
             dict(base, kind_index=np.array([0, 0, 1, 1]), levels=np.array([3, 4, 7, 8]),
                  rng_state="saved1")]
    current = [dict(base, kind_index=np.array([0, 1, 1]), levels=np.zeros(3, int),
                    rng_state=f"new{i}") for i in range(3)]
    out = repartition(saved, current)
    assert [list(p["levels"]) for p in out] == [[1, 5, 6], [2, 7, 8], [3, 6, 6]]
    assert [p["rng_state"] for p in out] == ["new0", "new1", "new2"]
    with pytest.raises(ValueError, match="curriculum mismatch"):
        repartition(saved, [dict(current[0], num_levels=5)])


@pytest.mark.parametrize("overrides, culprit", [
    ("rewards: {bogus: 1.0}", "bogus"),
    ("curriculum: {kinds: [flat, lava]}", "lava"),
    ("scene: {physics: {time_stepp: 0.01}}", "time_stepp"),
    ("scene: {physics: {contact_model: soft}}", "contact_model 'soft'"),
    ("rewards: {stall: -1.0", "--set overrides"),  # malformed YAML
    ("rewards: {task: .nan}", "rewards.task (a weight; 0 = off) must be finite"),
    ("num_envs: 0", "num_envs must be an integer >= 1"),
    ("history_length: 0", "history_length"),
    ("control_dt: -0.02", "control_dt must be finite > 0.0"),
    ("randomization: {latency_steps: [3, 1]}", "randomization.latency_steps must have low"),
    ("randomization: {latency_steps: [-2, -1]}", "randomization.latency_steps"),
    ("randomization: {latency_steps: [1]}", "[low, high] pair"),
    ("randomization: {motor_strength: [-1.0, -0.5]}", "randomization.motor_strength"),
    ("randomization: {added_mass: [3.0, 0.0]}", "randomization.added_mass"),
    ("randomization: {xy_noise: -0.5}", "randomization.xy_noise"),
    ("randomization: {added_mass_inertia: heavy}", "added_mass_inertia 'heavy'"),
    ("curriculum: {eval_difficulty: 2.0}", "curriculum.eval_difficulty"),
    ("curriculum: {max_init_level: 10}", "curriculum.max_init_level"),
    ("termination: {max_roll: 0.0}", "termination.max_roll"),
    ("scene: {physics: {time_step: 0.0}}", "scene.physics.time_step"),
    ("scene: {physics: {friction: -1.0}}", "scene.physics.friction"),
])
def test_bad_config_fails_with_one_clear_line(overrides, culprit):
    with pytest.raises(ValueError) as e:
        load_config(EnvConfig, None, overrides)
    msg = str(e.value)
    assert culprit in msg and "\n" not in msg


def test_overrides_merge_over_the_given_config_and_leave_it_unchanged():
    base = EnvConfig(success_radius=0.3, rewards=dict(default_reward_weights(), stall=-2.0))
    cfg = override_config(base, "{episode_length: 1.0, task_start: 0.5, rewards: {task: 5.0}}")
    assert (cfg.episode_length, cfg.success_radius) == (1.0, 0.3)
    assert (cfg.rewards["task"], cfg.rewards["stall"]) == (5.0, -2.0)
    assert base.episode_length == 8.0 and base.rewards["task"] == 10.0
    with pytest.raises(ValueError, match="bad config in my.pt: .*bogus"):
        override_config(base, "{bogus: 9.0}", where="my.pt")
    with pytest.raises(ValueError, match="task_start must be < episode_length"):
        override_config(base, "{task_start: 9.0}")


def test_bad_config_file_and_direct_construction_fail_early(tmp_path):
    path = tmp_path / "env.yaml"
    path.write_text("num_envs: 2\ncurriculum:\n  kindz: [flat]\n")
    with pytest.raises(ValueError, match=f"bad config in {path}.*kindz"):
        load_config(EnvConfig, path)
    # An unknown kind fails at construction, not when an env of its block first resets.
    with pytest.raises(ValueError, match="unknown terrain kind.*lava.*known: flat"):
        LeepsEnv(small_config(num_envs=1, kinds=("flat", "lava")))


def test_config_files_merge_in_turn(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("num_envs: 3\nsuccess_radius: 0.3\nrewards: {stall: -2.0}\n")
    b.write_text("num_envs: 5\nrewards: {task: 5.0}\n")
    cfg = load_config(EnvConfig, [a, b], "{episode_length: 9.0}")
    assert (cfg.num_envs, cfg.success_radius, cfg.episode_length) == (5, 0.3, 9.0)
    assert (cfg.rewards["stall"], cfg.rewards["task"]) == (-2.0, 5.0)
    assert load_config(EnvConfig, [b, a]).num_envs == 3
    bad = tmp_path / "c.yaml"
    bad.write_text("num_envz: 1\n")
    with pytest.raises(ValueError, match=f"bad config in {bad}.*num_envz"):
        load_config(EnvConfig, [a, bad])
    with pytest.raises(FileNotFoundError, match="missing.yaml does not exist"):
        load_config(EnvConfig, [a, tmp_path / "missing.yaml"])


def test_kind_weights_size_blocks_and_name_known_kinds():
    cfg = small_config(num_envs=4, kinds=("flat", "stairs"))
    cfg.curriculum.kind_weights = {"stairs": 3.0}
    env = LeepsEnv(cfg)
    assert [env.curriculum.kind_of(i) for i in range(4)] == ["flat"] + ["stairs"] * 3
    cfg.curriculum.kind_weights = {"stairs": 3.0, "gap": 2.0}  # gap is not used: no effect
    assert [LeepsEnv(cfg).curriculum.kind_of(i) for i in range(4)] == ["flat"] + ["stairs"] * 3
    cfg.curriculum.kind_weights = {"lava": 2.0}
    with pytest.raises(ValueError, match="unknown terrain kind.*lava.*kind_weights"):
        LeepsEnv(cfg)


def test_a_friction_range_the_terrain_cannot_give_is_one_clear_error():
    """The feet's combined friction cannot reach twice the terrain's (2ab/(a+b) < 2b)."""
    from leeps_drake.config import PhysicsConfig, SceneConfig
    cfg = small_config()
    cfg.scene = SceneConfig(physics=PhysicsConfig(friction=0.7))
    with pytest.raises(ValueError, match=r"randomization.friction \[0.6, 1.5\] must lie in "
                                         r"\(0, 1.4\)"):
        cfg.validate()



def test_exact_state_steps_on_bitwise_in_a_fresh_env_and_refuses_other_envs():
    """A state_dict taken mid-episode (short episodes, a new tile each: 3 kinds over 3 worlds,
    through a checkpoint's encoding) loads into a fresh env, which then steps bitwise as the
    original does over the episodes, resets, new tiles and level changes that follow; an env
    with other ids or another layout refuses it in one line, unchanged."""
    import io

    import torch

    from training.checkpoint import _decode, _encode
    cfg = dataclasses.replace(small_config(num_envs=5, kinds=("rough", "stairs", "gap")),
                              robots_per_world=2, episode_length=0.6, task_start=0.3)
    cfg.curriculum.tile_refresh_episodes = 1
    acts = np.random.default_rng(0).uniform(-1, 1, (100, 5, 12))
    a = LeepsEnv(cfg)
    a.reset()
    for t in range(40):
        a.step(acts[t])
    buf = io.BytesIO()
    torch.save(_encode(a.state_dict()), buf)
    buf.seek(0)
    state = _decode(torch.load(buf, weights_only=True))
    b = LeepsEnv(cfg)
    b.load_state_dict(state)
    ended = 0
    for t in range(40, 100):
        oa, ra, da, _ = a.step(acts[t])
        ob, rb, db, _ = b.step(acts[t])
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k], err_msg=f"{k} at step {t}")
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(da, db)
        ended += int(da.sum())
    assert ended >= 5
    np.testing.assert_array_equal(a.curriculum.levels, b.curriculum.levels)
    other = LeepsEnv(cfg, env_ids=np.arange(5, 10))
    with pytest.raises(ValueError, match="env ids"):
        other.load_state_dict(state)
    longer = LeepsEnv(dataclasses.replace(cfg, history_length=5))
    with pytest.raises(ValueError, match="other shapes"):
        longer.load_state_dict(state)
    assert longer.tiles == [None] * 5  # refused before anything was changed
    weighted = LeepsEnv(dataclasses.replace(cfg, curriculum=dataclasses.replace(
        cfg.curriculum, kind_weights={"rough": 3.0})))
    with pytest.raises(ValueError, match="kinds per env"):
        weighted.load_state_dict(state)
    # A tile that comes out otherwise (as after a change to its generator): refused, and the
    # env's RNG and tiles are as they were.
    other_rng = np.random.default_rng(12345).bit_generator.state
    changed = dict(state, tiles=[dict(state["tiles"][0], rng=other_rng)] + state["tiles"][1:])
    fresh = LeepsEnv(cfg)
    before = fresh.rng.bit_generator.state
    with pytest.raises(ValueError, match="terrain generators changed"):
        fresh.load_state_dict(changed)
    assert fresh.rng.bit_generator.state == before and fresh.tiles == [None] * 5


def test_lockstep_workers_hand_over_their_exact_states():
    """ProcessVecEnv's state (one part per worker) loads into new workers, which then step
    bitwise as the old ones; a serial env refuses a 2-worker state in one line."""
    cfg = dataclasses.replace(small_config(num_envs=2, kinds=("rough",)), episode_length=0.3,
                              task_start=0.1)
    acts = np.random.default_rng(1).uniform(-1, 1, (30, 2, 12))
    a = ProcessVecEnv(cfg, 2)
    b = ProcessVecEnv(cfg, 2)
    try:
        a.reset()
        for t in range(10):
            a.step(acts[t])
        state = a.state_dict()
        b.load_state_dict(state)
        for k in a.obs:
            np.testing.assert_array_equal(a.obs[k], b.obs[k])
        for t in range(10, 30):
            oa, ra, da, _ = a.step(acts[t])
            oa = {k: v.copy() for k, v in oa.items()}
            ob, rb, db, _ = b.step(acts[t])
            for k in oa:
                np.testing.assert_array_equal(oa[k], ob[k], err_msg=f"{k} at step {t}")
            np.testing.assert_array_equal(ra, rb)
    finally:
        a.close()
        b.close()
    with pytest.raises(ValueError, match="of 2 lockstep or serial worker process"):
        SerialVecEnv(cfg).load_state_dict(state)
    chunked = {"parts": [{"env": state["parts"][0], "torch_rng": None}]}  # a chunked worker's
    with pytest.raises(ValueError, match="of 1 chunked worker process.*lockstep or serial"):
        SerialVecEnv(cfg).load_state_dict(chunked)


def test_a_broken_episode_with_a_non_finite_base_logs_finite_summaries(monkeypatch):
    """A NaN base position: the episode's traversed fraction counts as 0 (its distance stays
    NaN, as documented), so the logged means stay finite."""
    env = LeepsEnv(small_config(num_envs=2))
    env.reset()
    world = env.worlds[0]
    read = world.read_state

    def nan_base(out):
        read(out)
        out[0, 4:7] = np.nan
    monkeypatch.setattr(world, "read_state", nan_base)
    _, _, done, infos = env.step(np.zeros((2, 12)))
    assert done[0] and END_REASONS[env.last_end_reason[0]] == "broken"
    assert env.last_traversed[0] == 0.0 and np.isnan(env.last_distance[0])
    assert all(np.isfinite(v) for v in infos["episode"].values())


def test_every_kind_gets_envs_or_the_config_is_refused():
    """Each worker deals its own envs over the kinds: 4 envs over ten kinds leave six without
    any, and so do the teacher's weights on 7 workers of 8 envs; SerialVecEnv refuses such a
    config in one line."""
    from leeps_drake.terrain.curriculum import kinds_without_envs
    from leeps_drake.terrain.generators import GENERATORS
    kinds = [k for k in GENERATORS if k != "course"]
    assert len(kinds_without_envs(kinds, [4])) == 6
    assert kinds_without_envs(kinds, [28, 28]) == []
    from training.train import TrainRunConfig
    from pathlib import Path
    yaml_path = Path(__file__).resolve().parents[1] / "training" / "configs" / "teacher.yaml"
    teacher = load_config(TrainRunConfig, yaml_path).env.curriculum
    assert kinds_without_envs(teacher.kinds, [28, 28], teacher.weights()) == []
    assert kinds_without_envs(teacher.kinds, [8] * 7, teacher.weights()) == ["flat",
                                                                             "log_bridge"]
    cfg = small_config(num_envs=4, kinds=kinds)
    with pytest.raises(ValueError, match="get no env.*raise num_envs") as e:
        SerialVecEnv(cfg)
    assert "\n" not in str(e.value)


def test_a_course_target_over_a_pit_moves_to_walkable_ground():
    from leeps_drake.terrain.curriculum import WALKABLE_Z, course_target
    from leeps_drake.terrain.generators import make_tile
    for seed in range(6):
        tile = make_tile("stepping_stones", 0.5, np.random.default_rng(seed))
        target = course_target(tile, 3.2)
        assert target[2] >= WALKABLE_Z
        x, y, _, yaw = tile.start_xyz_yaw
        along = (target[0] - x) * np.cos(yaw) + (target[1] - y) * np.sin(yaw)
        assert abs(along - 3.2) < 0.5


def test_reset_mid_episode_starts_the_episode_sums_afresh():
    """reset() while episodes run (as a Gym wrapper may): the next episode's per-term sums
    start at 0, not at the interrupted episode's."""
    env = LeepsEnv(small_config(num_envs=1))
    env.reset()
    for _ in range(20):
        env.step(np.zeros((1, 12)))
    assert any(v[0] != 0.0 for v in env.episode_sums.values())
    env.reset()
    assert all(v[0] == 0.0 for v in env.episode_sums.values())
