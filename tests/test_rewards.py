"""Reward terms (rewards.py) and observation functions (observations.py) on hand-built inputs."""
import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant

from leeps_drake import observations as om
from leeps_drake import rewards as rew
from leeps_drake.env import default_reward_weights
from leeps_drake.robot import DEFAULT_Q, Q_LOWER, Q_UPPER, add_a1, standing_positions
from leeps_drake.systems.pd_controller import PdConfig, effective_action_range, joint_targets

T, T_TASK, DT = 8.0, 6.0, 0.02
GOAL = np.array([6.0, 0.0, 0.0])


def make_step(n: int = 2, **overrides) -> rew.StepData:
    """StepData for n envs standing still, upright, in the default pose at the origin, 6 m short
    of GOAL, at t = 0: every term is 0 except stall (slow and far). Overrides replace fields;
    goal_dist follows base_pos and goal unless given."""
    f = dict(
        t=np.zeros(n), episode_length=T, task_start=T_TASK,
        base_pos=np.tile([0.0, 0.0, 0.28], (n, 1)), base_vel=np.zeros((n, 3)),
        base_vel_b=np.zeros((n, 3)), base_omega_b=np.zeros((n, 3)), gravity_b=np.tile([0.0, 0.0, -1.0], (n, 1)),
        goal=np.tile(GOAL, (n, 1)), q=np.tile(DEFAULT_Q, (n, 1)), qd=np.zeros((n, 12)),
        q_default=DEFAULT_Q, q_soft_limits=rew.soft_joint_limits(Q_LOWER, Q_UPPER, 0.9),
        action_range=effective_action_range(PdConfig()),
        action=np.zeros((n, 12)), last_action=np.zeros((n, 12)),
        torque=np.zeros((n, 12)), foot_force=np.zeros((n, 4, 3)),
        foot_contact=np.zeros((n, 4), bool), foot_vel=np.zeros((n, 4, 3)),
        foot_on_edge=np.zeros((n, 4), bool), contact_time=np.zeros((n, 4)),
        air_time_at_touchdown=np.zeros((n, 4)), touchdown=np.zeros((n, 4), bool),
        body_contact=np.zeros(n, bool), trunk_contact=np.zeros(n, bool),
        terminated=np.zeros(n, bool),
        params=rew.RewardParams())
    f.update(overrides)
    if "goal_dist" not in overrides:
        f["goal_dist"] = np.linalg.norm(f["goal"][:, :2] - f["base_pos"][:, :2], axis=1)
    return rew.StepData(**f)


def at_xy(*xy) -> np.ndarray:
    return np.array([[x, y, 0.28] for x, y in xy])


# --- task and exploration ---------------------------------------------------------------
def test_task_reward_eq3():
    at_goal = at_xy((6.0, 0.0), (6.0, 0.0))
    before = make_step(t=np.array([0.0, 5.99]), base_pos=at_goal)
    np.testing.assert_array_equal(rew.task(before), 0.0)
    after = make_step(t=np.array([6.01, 8.0]), base_pos=at_goal)
    np.testing.assert_allclose(rew.task(after), 1.0 / (T - T_TASK))
    # 1/(T - T_task) / (1 + d): strictly decreasing with the distance to the target.
    d = np.array([0.0, 0.5, 1.0, 3.0])
    far = make_step(4, t=np.full(4, 7.0), base_pos=at_xy(*[(6.0 - di, 0.0) for di in d]))
    r = rew.task(far)
    np.testing.assert_allclose(r, 1.0 / (T - T_TASK) / (1.0 + d))
    assert np.all(np.diff(r) < 0)
    # Height does not count: eq. 3 is the horizontal distance.
    high = make_step(1, t=np.array([7.0]), base_pos=np.array([[6.0, 0.0, 1.0]]))
    assert rew.task(high)[0] == pytest.approx(1.0 / (T - T_TASK))


@pytest.mark.parametrize("dt", [0.02, 0.025, 0.04, 0.01])
def test_task_reward_summed_on_the_target_is_its_weight_at_any_control_dt(dt):
    """Clocks accumulated as the env's are (t += dt): the window (T_task, T] holds
    (T - T_task) / dt steps, so standing on the target earns exactly 1 per unit weight."""
    t, total = 0.0, 0.0
    for _ in range(int(round(T / dt))):
        t += dt
        total += rew.task(make_step(1, t=np.array([t]), base_pos=at_xy((6.0, 0.0))))[0] * dt
    assert total == pytest.approx(1.0, rel=1e-9)


def test_exploration_toward_beats_still_beats_away():
    v = np.array([[0.8, 0.0, 0.0], [0.0, 0.0, 0.0], [-0.8, 0.0, 0.0], [0.0, 0.8, 0.0],
                  [0.01, 0.0, 0.0]])
    r = rew.exploration(make_step(5, base_vel=v))
    cap = rew.RewardParams().exploration_speed_cap
    assert r[0] == pytest.approx(0.8 / cap, abs=1e-3)  # toward the goal at 0.8 m/s
    assert r[1] == 0.0  # standing still
    assert r[2] == pytest.approx(-0.8 / cap, abs=1e-3)  # away
    assert r[3] == pytest.approx(0.0, abs=1e-9)  # across
    assert r[0] > r[1] > r[2]
    # Speed counts up to the cap: a 1 cm/s creep earns next to nothing, 2 m/s no more than 1 m/s.
    assert r[4] == pytest.approx(0.01 / cap, abs=1e-3)
    fast = rew.exploration(make_step(2, base_vel=np.array([[2.0, 0, 0], [cap, 0, 0]])))
    assert fast[0] == pytest.approx(1.0) and fast[1] == pytest.approx(1.0)
    # Vertical velocity is ignored; inside near_goal the term is 1 whatever the velocity.
    up = rew.exploration(make_step(1, base_vel=np.array([[0.5, 0.0, 2.0]])))
    assert up[0] == pytest.approx(0.5 / cap, abs=1e-3)
    near = make_step(1, base_pos=at_xy((5.8, 0.0)), base_vel=np.array([[-1.0, 0.0, 0.0]]))
    assert rew.exploration(near)[0] == 1.0
    half = make_step(1, base_pos=at_xy((5.8, 0.0)),
                     params=rew.RewardParams(near_goal_exploration=0.5))
    assert rew.exploration(half)[0] == 0.5


def test_stall_only_when_slow_and_far():
    v = np.array([[0.05, 0.0, 0.0], [0.5, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.0, 1.0]])
    pos = at_xy((0.0, 0.0), (0.0, 0.0), (5.8, 0.0), (0.0, 0.0))
    r = rew.stall(make_step(4, base_vel=v, base_pos=pos))
    # slow + far; fast + far; slow + near the goal; only vertical motion (slow + far)
    np.testing.assert_array_equal(r, [1.0, 0.0, 0.0, 1.0])


def test_termination_flag():
    r = rew.termination(make_step(3, terminated=np.array([True, False, True])))
    np.testing.assert_array_equal(r, [1.0, 0.0, 1.0])


# --- gait shaping ---------------------------------------------------------------------------
def test_feet_contact_forces_above_threshold_only():
    f = np.zeros((2, 4, 3))
    f[0, :, 2] = 90.0  # all feet below max_contact_force = 100 N
    f[1, 0, 2], f[1, 1] = 130.0, [0.0, 60.0, 80.0]  # 30 N over; |(0, 60, 80)| = 100 N: 0 over
    r = rew.feet_contact_forces(make_step(foot_force=f))
    np.testing.assert_allclose(r, [0.0, 30.0])


def test_slip_counts_horizontal_speed_of_stance_feet():
    vel = np.zeros((3, 4, 3))
    vel[:, 0] = [0.3, 0.4, 1.0]  # |v_xy|^2 = 0.25; v_z is ignored
    contact = np.zeros((3, 4), bool)
    contact[0, 0] = True  # sliding stance foot
    contact[1, 1] = True  # stance foot at rest; the moving foot 0 is in swing
    r = rew.slip(make_step(3, foot_vel=vel, foot_contact=contact))
    np.testing.assert_allclose(r, [0.25, 0.0, 0.0])


def test_swing_penalizes_short_swings_at_touchdown():
    air = np.array([[0.05, 0.3, 0.0, 0.0], [0.05, 0.0, 0.0, 0.0]])
    td = np.array([[True, True, False, False], [False, False, False, False]])
    r = rew.swing(make_step(air_time_at_touchdown=air, touchdown=td))
    np.testing.assert_allclose(r, [0.15 - 0.05, 0.0])


def test_check_contact_penalizes_long_stance_far_from_goal():
    ct = np.array([[0.7, 0.2, 0.0, 0.5], [0.7, 0.2, 0.0, 0.5]])
    r = rew.check_contact(make_step(contact_time=ct, base_pos=at_xy((0.0, 0.0), (5.8, 0.0))))
    np.testing.assert_allclose(r, [0.7 - 0.5, 0.0])  # standing at the goal is fine


def test_stumble_on_horizontal_foot_force():
    f = np.zeros((3, 4, 3))
    f[0, 2] = [50.0, 0.0, 10.0]  # 50 > 4 * 10: a foot against a vertical face
    f[1, 2] = [30.0, 0.0, 10.0]  # 30 < 40: ordinary friction
    r = rew.stumble(make_step(3, foot_force=f))
    np.testing.assert_array_equal(r, [1.0, 0.0, 0.0])


def test_collision_flags_legs_and_trunk_apart():
    s = make_step(body_contact=np.array([True, False]), trunk_contact=np.array([False, True]))
    np.testing.assert_array_equal(rew.collision(s), [1.0, 0.0])
    np.testing.assert_array_equal(rew.trunk_collision(s), [0.0, 1.0])
    assert default_reward_weights()["trunk_collision"] == 0.0  # legged_gym: trunk contact ends it


def test_feet_edge_counts_stance_feet_on_edges():
    edge = np.array([[True, True, True, False], [True, True, False, False]])
    contact = np.array([[True, True, False, True], [False, False, True, True]])
    r = rew.feet_edge(make_step(foot_on_edge=edge, foot_contact=contact))
    np.testing.assert_array_equal(r, [2.0, 0.0])


# --- normalization --------------------------------------------------------------------------
def test_normalization_terms_zero_at_rest_and_quadratic():
    still = make_step()
    for fn in (rew.action_rate, rew.dof_error, rew.hip_pos, rew.dof_pos_limits,
               rew.action_saturation, rew.torques, rew.lin_vel_z, rew.ang_vel_xy,
               rew.orientation):
        np.testing.assert_array_equal(fn(still), 0.0, err_msg=fn.__name__)
    a = np.zeros((1, 12))
    a[0, 3] = 0.5
    assert rew.action_rate(make_step(1, action=a))[0] == pytest.approx(0.25)
    assert rew.action_rate(make_step(1, action=a, last_action=a))[0] == 0.0
    assert rew.dof_error(make_step(1, q=DEFAULT_Q[None] + 0.2))[0] == pytest.approx(12 * 0.04)
    assert rew.torques(make_step(1, torque=np.full((1, 12), 2.0)))[0] == pytest.approx(48.0)
    assert rew.lin_vel_z(make_step(1, base_vel_b=np.array([[3.0, 3.0, 0.5]])))[0] == 0.25
    # Walking up a 30 degree slope along the base's x axis at 1 m/s: 0.5 m/s up in the world,
    # nothing along the base's z.
    climb = make_step(1, base_vel=np.array([[0.87, 0.0, 0.5]]),
                      base_vel_b=np.array([[1.0, 0.0, 0.0]]))
    assert rew.lin_vel_z(climb)[0] == 0.0
    assert rew.ang_vel_xy(make_step(1, base_omega_b=np.array([[0.3, 0.4, 5.0]])))[0] == (
        pytest.approx(0.25))  # yaw rate is free
    g = RollPitchYaw(0.3, 0.0, 0.0).ToRotationMatrix().matrix().T @ [0.0, 0.0, -1.0]
    assert rew.orientation(make_step(1, gravity_b=g[None]))[0] == pytest.approx(np.sin(0.3) ** 2)


def test_hip_pos_counts_only_the_hips():
    q = np.tile(DEFAULT_Q, (2, 1))
    q[0, [0, 6]] += 0.3  # FL and RL hips splayed
    q[1, [1, 2, 4, 5, 7, 8, 10, 11]] += 0.3  # every thigh and calf moved, hips at default
    np.testing.assert_allclose(rew.hip_pos(make_step(2, q=q)), [2 * 0.09, 0.0])


def test_dof_pos_limits_is_the_distance_beyond_the_soft_limits():
    """0 inside 90 % of each range (and at the default pose); beyond it, the excess [rad]."""
    lo, hi = rew.soft_joint_limits(Q_LOWER, Q_UPPER, 0.9)
    np.testing.assert_allclose(hi - lo, 0.9 * (Q_UPPER - Q_LOWER))
    np.testing.assert_allclose((hi + lo) / 2, (Q_UPPER + Q_LOWER) / 2)
    q = np.tile(DEFAULT_Q, (3, 1))
    q[0, 6] = Q_UPPER[6]  # a hip on its upper stop: 5 % of the range past the soft limit
    q[1, 2] = lo[2] - 0.1  # a calf 0.1 rad under its soft lower limit
    q[2, :] = np.clip(DEFAULT_Q, lo, hi)  # inside
    r = rew.dof_pos_limits(make_step(3, q=q))
    np.testing.assert_allclose(r, [0.05 * (Q_UPPER[6] - Q_LOWER[6]), 0.1, 0.0], atol=1e-12)


def test_action_saturation_is_zero_exactly_where_the_action_moves_its_target():
    """Inside effective_action_range a small change of the action changes the joint target;
    beyond it the target is stuck (clip or joint limit) and the term is the excess."""
    pd = PdConfig()
    lo, hi = effective_action_range(pd)
    assert hi[0] == pytest.approx((Q_UPPER[0] - DEFAULT_Q[0]) / pd.action_scale)  # a hip limit
    assert hi[1] == pd.action_clip  # a thigh: the clip comes first
    eps = 1e-3
    for edge, inward in ((hi, -1.0), (lo, 1.0)):
        inside, outside = edge + inward * eps, edge - inward * eps
        assert np.all(joint_targets(inside[None], pd) != joint_targets(edge[None], pd))
        np.testing.assert_array_equal(joint_targets(outside[None], pd),
                                      joint_targets(edge[None], pd))
    a = np.zeros((3, 12))
    a[0, 6] = 7.9  # teacher.pt's rear-left hip
    a[1, 1] = -6.0  # a thigh 1.2 beyond the clip
    a[2] = (lo + hi) / 2  # inside
    r = rew.action_saturation(make_step(3, action=a))
    assert lo[1] == -pd.action_clip
    np.testing.assert_allclose(r, [7.9 - hi[6], 1.2, 0.0], atol=1e-12)


def test_every_registered_term_has_a_default_weight_with_its_sign():
    w = default_reward_weights()
    assert set(w) == set(rew.REWARDS)
    for name, weight in w.items():
        assert (weight > 0) == (name in ("task", "exploration")), name
    assert rew.PER_STEP == {"termination"}


# --- compute_rewards and check_weights ---------------------------------------------------------
def test_compute_rewards_scales_by_dt_except_per_step_terms():
    s = make_step(2, terminated=np.array([True, False]), base_vel=np.array([[0.5, 0, 0]] * 2))
    per_term = {}
    total = rew.compute_rewards({"termination": -10.0, "exploration": 2.0, "stall": -1.0}, s,
                                DT, per_term)
    np.testing.assert_allclose(per_term["termination"], [-10.0, 0.0])  # per step, not * dt
    np.testing.assert_allclose(per_term["exploration"], 2.0 * DT * rew.exploration(s))
    np.testing.assert_allclose(per_term["stall"], 0.0)  # 0.5 m/s is not a stall
    np.testing.assert_allclose(total, sum(per_term.values()))


def test_zero_weight_turns_a_term_off_and_per_term_logs_active_terms():
    s = make_step(2, body_contact=np.array([True, True]), t=np.full(2, 7.0))
    weights = default_reward_weights()
    per_term = {}
    total = rew.compute_rewards(weights, s, DT, per_term)
    assert set(per_term) == {k for k, w in weights.items() if w != 0.0}
    off = dict(weights, collision=0.0)
    per_term_off = {}
    total_off = rew.compute_rewards(off, s, DT, per_term_off)
    assert set(per_term_off) == set(per_term) - {"collision"}
    np.testing.assert_allclose(total - total_off, weights["collision"] * DT)
    np.testing.assert_allclose(total_off, sum(per_term_off.values()))


def test_check_weights_rejects_unknown_names_listing_known_ones():
    rew.check_weights(default_reward_weights())
    with pytest.raises(ValueError, match="unknown reward term.*taks") as e:
        rew.check_weights({"taks": 1.0, "task": 1.0})
    msg = str(e.value)
    assert "\n" not in msg
    for name in rew.REWARDS:
        assert name in msg.split("known:")[1]


# --- observations.py ------------------------------------------------------------------------
def test_quat_to_matrix_matches_drake():
    rng = np.random.default_rng(0)
    quats = rng.normal(size=(20, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    R = om.quat_to_matrix(quats)
    for q, Rk in zip(quats, R):
        np.testing.assert_allclose(Rk, RotationMatrix(Quaternion(q)).matrix(), atol=1e-12)
    # A non-unit quaternion gives the rotation of its normalized self.
    np.testing.assert_allclose(om.quat_to_matrix(3.0 * quats), R, atol=1e-12)


def test_yaw_roll_pitch_match_drake_rpy():
    rng = np.random.default_rng(1)
    rpy = rng.uniform([-1.2, -1.2, -np.pi], [1.2, 1.2, np.pi], size=(10, 3))
    R = np.array([RollPitchYaw(r).ToRotationMatrix().matrix() for r in rpy])
    roll, pitch = om.roll_pitch_of(R)
    np.testing.assert_allclose(roll, rpy[:, 0], atol=1e-12)
    np.testing.assert_allclose(pitch, rpy[:, 1], atol=1e-12)
    np.testing.assert_allclose(om.yaw_of(R), rpy[:, 2], atol=1e-12)


def test_foot_positions_base_match_plant_kinematics():
    plant = MultibodyPlant(0.0)
    h = add_a1(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(2)
    qs = np.vstack([DEFAULT_Q, rng.uniform(Q_LOWER, Q_UPPER, size=(4, 12))])
    fk = om.foot_positions_base(qs)
    for q_joints, feet in zip(qs, fk):
        # A rotated, displaced base: the foot positions in the base frame must not change.
        plant.SetPositions(ctx, standing_positions(plant, h, [1.0, -2.0, 0.5], 0.7, q_joints))
        X_BW = plant.EvalBodyPoseInWorld(ctx, h.base_body).inverse()
        expected = [X_BW.multiply(plant.EvalBodyPoseInWorld(ctx, f).translation())
                    for f in h.foot_bodies]
        np.testing.assert_allclose(feet, expected, atol=1e-12)


def test_goal_in_yaw_frame():
    base = np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [2.0, 2.0]])
    yaw = np.array([np.pi / 2, np.pi / 2, 0.0, 0.3])
    goal = np.array([[1.0, 3.0], [0.0, 1.0], [1.0, -2.0], [2.0, 2.0]])
    direction, dist = om.goal_in_yaw_frame(base, yaw, goal)
    np.testing.assert_allclose(direction[0], [1.0, 0.0], atol=1e-12)  # facing +y, goal ahead
    np.testing.assert_allclose(direction[1], [0.0, 1.0], atol=1e-12)  # facing +y, goal at -x: left
    np.testing.assert_allclose(direction[2], [0.0, -1.0], atol=1e-12)  # facing +x: right
    np.testing.assert_array_equal(direction[3], [0.0, 0.0])  # at the goal: no NaN
    np.testing.assert_allclose(dist, [2.0, 1.0, 3.0, 0.0])


def test_edge_mask_marks_cells_beside_a_step():
    h = np.zeros((12, 5))
    h[6:] = 0.2  # a 0.2 m step between rows 5 and 6
    h[:, 0] += 0.05  # a 5 cm ripple along y is below the 0.1 m threshold
    e0 = om.edge_mask(h, dilate=0)
    assert np.all(e0[5:7]) and not np.any(e0[:5]) and not np.any(e0[7:])
    e1 = om.edge_mask(h, dilate=1)
    assert np.all(e1[4:8]) and not np.any(e1[:4]) and not np.any(e1[8:])
    assert not np.any(om.edge_mask(np.full((6, 6), 0.7)))  # a high plateau has no edge


def test_push_history_drops_oldest_appends_newest():
    hist = np.arange(2 * 3 * 2, dtype=float).reshape(2, 3, 2)  # frames 0, 1, 2 (oldest first)
    old = hist.copy()
    frame = np.array([[100.0, 101.0], [200.0, 201.0]])
    om.push_history(hist, frame)
    np.testing.assert_array_equal(hist[:, :2], old[:, 1:])
    np.testing.assert_array_equal(hist[:, 2], frame)


def test_proprio_layout_is_written_where_documented():
    n = 2
    out = np.zeros((n, om.PROPRIO_SIZE), np.float32)
    R = np.array([RollPitchYaw(0.0, 0.0, 0.5).ToRotationMatrix().matrix()] * n)
    omega_w = np.array([[0.0, 0.0, 2.0]] * n)
    q = np.tile(DEFAULT_Q, (n, 1)) + 0.1
    qd = np.full((n, 12), 4.0)
    la = np.full((n, 12), -0.5)
    om.write_proprio(out, R, omega_w, q, qd, la, np.array([[0.6, 0.8]] * n),
                     np.array([2.0, 50.0]), np.array([0.25, 1.0]))
    P = om.PROPRIO
    np.testing.assert_allclose(out[:, P["ang_vel_b"]], [[0.0, 0.0, 0.5]] * n, atol=1e-7)
    np.testing.assert_allclose(out[:, P["gravity_b"]], [[0.0, 0.0, -1.0]] * n, atol=1e-7)
    np.testing.assert_allclose(out[:, P["dof_pos"]], 0.1, atol=1e-6)
    np.testing.assert_allclose(out[:, P["dof_vel"]], 0.2, atol=1e-6)
    np.testing.assert_allclose(out[:, P["last_action"]], -0.5)
    np.testing.assert_allclose(out[:, P["goal_dir_b"]], [[0.6, 0.8]] * n, atol=1e-7)
    np.testing.assert_allclose(out[:, P["goal_dist"]].ravel(), [0.4, 2.0], atol=1e-7)  # clipped
    np.testing.assert_allclose(out[:, P["time_left"]].ravel(), [0.25, 1.0])
