"""The A1's left-right mirror: each group's signed permutation against a mirrored physical state."""
import dataclasses

import numpy as np
import pytest

from leeps_drake.env import EnvConfig, LeepsEnv
from leeps_drake.observations import (PRIV_SIZE, PROPRIO_SIZE, foot_positions_base,
                                      goal_in_yaw_frame, quat_to_matrix, write_priv,
                                      write_proprio, yaw_of)
from leeps_drake.robot import DEFAULT_Q, Q_LOWER, Q_UPPER
from leeps_drake.symmetry import (apply_mirror, image_mirror, joint_mirror, mirror_spec,
                                  point_mirror, priv_mirror, proprio_mirror)
from leeps_drake.systems.pd_controller import effective_action_range
from leeps_drake.systems.scan_dots import scan_points
from training.mirror import check_mirror

M = np.diag([1.0, -1.0, 1.0])  # the reflection y -> -y


def random_state(rng, n=5):
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return dict(R=quat_to_matrix(quat), omega=rng.normal(size=(n, 3)),
                v=rng.normal(size=(n, 3)), q=DEFAULT_Q + 0.3 * rng.normal(size=(n, 12)),
                dq=rng.normal(size=(n, 12)), a=rng.normal(size=(n, 12)),
                xy=rng.normal(size=(n, 2)), goal=rng.normal(size=(n, 2)) * 3,
                contact=rng.integers(0, 2, size=(n, 4)).astype(float),
                height=rng.uniform(0.2, 0.4, n), dz=rng.normal(size=n), t=rng.uniform(size=n))


def mirrored_state(s):
    joints = joint_mirror()
    flip = np.array([1.0, -1.0])
    return dict(s, R=M @ s["R"] @ M, omega=-(s["omega"] @ M), v=s["v"] @ M,
                q=apply_mirror(s["q"], joints), dq=apply_mirror(s["dq"], joints),
                a=apply_mirror(s["a"], joints), xy=s["xy"] * flip, goal=s["goal"] * flip,
                contact=s["contact"][:, [1, 0, 3, 2]])


def observe(s):
    n = len(s["q"])
    goal_dir, dist = goal_in_yaw_frame(s["xy"], yaw_of(s["R"]), s["goal"])
    proprio = write_proprio(np.zeros((n, PROPRIO_SIZE)), s["R"], s["omega"], s["q"], s["dq"],
                            s["a"], goal_dir, dist, s["t"])
    priv = write_priv(np.zeros((n, PRIV_SIZE)), s["R"], s["v"], s["contact"], s["height"],
                      s["dz"])
    return proprio, priv


def test_every_group_mirror_is_a_signed_permutation_that_undoes_itself():
    cfg = EnvConfig()
    cfg = dataclasses.replace(cfg, depth_enabled=True)
    spec = mirror_spec(cfg)
    sizes = dict(LeepsEnv.observation_sizes(cfg), actions=12)
    assert set(spec) == set(sizes)
    for g, (index, sign) in spec.items():
        check_mirror(g, index, sign, sizes[g])


def test_proprio_and_priv_of_the_mirrored_state_are_the_mirrored_observations():
    s = random_state(np.random.default_rng(0))
    proprio, priv = observe(s)
    proprio_m, priv_m = observe(mirrored_state(s))
    np.testing.assert_allclose(proprio_m, apply_mirror(proprio, proprio_mirror()), atol=1e-9)
    np.testing.assert_allclose(priv_m, apply_mirror(priv, priv_mirror()), atol=1e-9)


def test_mirrored_joint_angles_put_the_feet_at_the_mirror_images():
    q = DEFAULT_Q + 0.3 * np.random.default_rng(1).normal(size=(4, 12))
    feet = foot_positions_base(q)
    feet_m = foot_positions_base(apply_mirror(q, joint_mirror()))
    np.testing.assert_allclose(feet_m, feet[:, [1, 0, 3, 2]] @ M, atol=1e-12)


def test_default_pose_limits_and_action_bounds_are_mirror_images():
    joints = joint_mirror()
    np.testing.assert_allclose(apply_mirror(DEFAULT_Q, joints), DEFAULT_Q)
    lo, hi = apply_mirror(Q_LOWER, joints), apply_mirror(Q_UPPER, joints)
    np.testing.assert_allclose(np.minimum(lo, hi), Q_LOWER)
    np.testing.assert_allclose(np.maximum(lo, hi), Q_UPPER)
    b = effective_action_range(EnvConfig().scene.pd)
    lo, hi = apply_mirror(b[0], joints), apply_mirror(b[1], joints)
    np.testing.assert_allclose(np.minimum(lo, hi), b[0], atol=1e-12)
    np.testing.assert_allclose(np.maximum(lo, hi), b[1], atol=1e-12)


def test_scan_dots_map_to_their_mirror_images():
    for points in scan_points(EnvConfig().scan):
        index, _ = point_mirror(points)
        np.testing.assert_allclose(points[index], points * [1.0, -1.0], atol=1e-9)
    with pytest.raises(ValueError, match=r"scan dot \(0, 0.1\) has no mirror image"):
        point_mirror(np.array([[0.0, 0.0], [0.0, 0.1]]))


def test_image_mirror_reverses_columns():
    img = np.arange(6.0).reshape(2, 3)
    np.testing.assert_array_equal(apply_mirror(img.ravel(), image_mirror(2, 3)).reshape(2, 3),
                                  img[:, ::-1])


def test_env_exposes_its_mirror():
    cfg = dataclasses.replace(EnvConfig(), num_envs=1)
    env = LeepsEnv(cfg)
    assert set(env.mirror) == set(env.obs_sizes) | {"actions"}


def test_a_config_without_a_mirror_builds_and_fails_only_when_the_mirror_is_asked_for():
    from leeps_drake.systems.scan_dots import ScanGrid
    scan = dataclasses.replace(EnvConfig().scan, terrain_grids=[ScanGrid(0.0, 0.6, 0.0, 0.3, 0.1)])
    env = LeepsEnv(dataclasses.replace(EnvConfig(), num_envs=1, scan=scan))
    with pytest.raises(ValueError, match="has no mirror image"):
        env.mirror
    depth = dataclasses.replace(EnvConfig().depth, crop_left=3)
    with pytest.raises(ValueError, match="crop_left == crop_right"):
        mirror_spec(dataclasses.replace(EnvConfig(), depth_enabled=True, depth=depth))


def test_the_urdf_puts_the_feet_of_mirrored_joint_angles_at_the_mirror_images():
    """The model's own kinematics (hip axes, link offsets), not only the closed form."""
    from pydrake.multibody.plant import MultibodyPlant

    from leeps_drake.robot import add_a1, standing_positions
    plant = MultibodyPlant(0.0)
    h = add_a1(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    base = h.base_body.body_frame()

    def feet(q_joints):
        plant.SetPositions(ctx, standing_positions(plant, h, [0.0, 0.0, 0.5], 0.0, q_joints))
        return np.array([plant.CalcPointsPositions(ctx, b.body_frame(), np.zeros(3), base)[:, 0]
                         for b in h.foot_bodies])

    for q in DEFAULT_Q + 0.3 * np.random.default_rng(2).normal(size=(3, 12)):
        np.testing.assert_allclose(feet(apply_mirror(q, joint_mirror())),
                                   feet(q)[[1, 0, 3, 2]] @ M, atol=1e-9)
