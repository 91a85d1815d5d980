"""Foot forces from the generalized contact forces (contacts.py) against Drake's ContactResults,
and the env's growing terrain pools."""
import dataclasses

import numpy as np
import pytest

from leeps_drake.contacts import foot_forces_from_generalized, leg_jacobians
from leeps_drake.env import CurriculumConfig, EnvConfig, LeepsEnv
from leeps_drake.observations import foot_positions_base, quat_to_matrix
from leeps_drake.robot import DEFAULT_Q
from tests.test_env import place_base


def _calf_rotation(q):
    """(N, 4, 3, 3) calf orientation in the base frame: R_x(hip) R_y(thigh + calf)."""
    q = q.reshape(-1, 4, 3)
    h, a = q[..., 0], q[..., 1] + q[..., 2]
    Rx = np.zeros(h.shape + (3, 3))
    Rx[..., 0, 0] = 1.0
    Rx[..., 1, 1], Rx[..., 1, 2], Rx[..., 2, 1], Rx[..., 2, 2] = (np.cos(h), -np.sin(h),
                                                                  np.sin(h), np.cos(h))
    Ry = np.zeros(h.shape + (3, 3))
    Ry[..., 1, 1] = 1.0
    Ry[..., 0, 0], Ry[..., 0, 2], Ry[..., 2, 0], Ry[..., 2, 2] = (np.cos(a), np.sin(a),
                                                                  -np.sin(a), np.cos(a))
    return Rx @ Ry


def test_leg_jacobians_match_finite_differences_of_a_point_on_the_calf():
    rng = np.random.default_rng(0)
    q0 = DEFAULT_Q + rng.uniform(-0.4, 0.4, size=(5, 12))
    offset = rng.uniform(-0.03, 0.03, size=(5, 4, 3))  # base frame, at q0
    local = np.einsum("nlji,nlj->nli", _calf_rotation(q0), offset)  # in the calf frame

    def point(q):
        return foot_positions_base(q) + np.einsum("nlij,nlj->nli", _calf_rotation(q), local)
    np.testing.assert_allclose(point(q0), foot_positions_base(q0) + offset, atol=1e-12)
    J = leg_jacobians(q0, offset)
    eps = 1e-6
    for k in range(3):
        dq = np.zeros(12)
        dq[k::3] = eps
        fd = (point(q0 + dq) - point(q0 - dq)) / (2 * eps)
        np.testing.assert_allclose(J[..., k], fd, atol=1e-8)


V_INDEX = np.arange(6, 18)


def feet_only_case(seed: int, rotated: bool):
    """(q, R, world foot forces, tau): tau is what the plant reports when only the feet, each
    at the bottom of its sphere, carry those forces."""
    rng = np.random.default_rng(seed)
    q = DEFAULT_Q + rng.uniform(-0.3, 0.3, size=(3, 12))
    R = quat_to_matrix(rng.normal(size=(3, 4))) if rotated else np.repeat(np.eye(3)[None], 3, 0)
    f_w = rng.normal(0.0, 30.0, size=(3, 4, 3))
    offset = (-0.02 * R[:, 2, :])[:, None, :]  # world -z in the base frame
    J = leg_jacobians(q, offset)
    tau = np.zeros((3, 18))
    tau[:, 6:] = np.einsum("nlij,nli->nlj", J, np.einsum("nji,nkj->nki", R, f_w)).reshape(3, 12)
    r_w = np.einsum("nij,nkj->nki", R, foot_positions_base(q) + offset)
    tau[:, 3:6] = f_w.sum(axis=1)
    tau[:, 0:3] = np.cross(r_w, f_w).sum(axis=1)
    return q, R, f_w, tau


def test_a_known_foot_force_is_recovered_and_an_unexplained_wrench_is_flagged():
    q, R, f, tau = feet_only_case(1, rotated=False)
    est, residual = foot_forces_from_generalized(tau, R, q, V_INDEX)
    np.testing.assert_allclose(est, f, atol=1e-9)
    assert np.all(residual < 1e-9)
    tau[1, 5] += 5.0  # 5 N more than the feet carry: something else touches
    _, residual = foot_forces_from_generalized(tau, R, q, V_INDEX)
    assert residual[1] == pytest.approx(5.0) and residual[0] < 1e-9
    tau[2, 0] = np.nan
    _, residual = foot_forces_from_generalized(tau, R, q, V_INDEX)
    assert np.isnan(residual[2])


def test_a_tilted_base_and_given_foot_positions_give_the_same_forces():
    """World-frame forces and moments with a rotated base; passing foot_positions_base
    (as the env does from its cached kinematics) changes nothing."""
    q, R, f_w, tau = feet_only_case(2, rotated=True)
    est, residual = foot_forces_from_generalized(tau, R, q, V_INDEX)
    np.testing.assert_allclose(est, f_w, atol=1e-9)
    assert np.all(residual < 1e-9)
    est2, residual2 = foot_forces_from_generalized(tau, R, q, V_INDEX,
                                                   foot_b=foot_positions_base(q))
    np.testing.assert_array_equal(est2, est)
    np.testing.assert_allclose(residual2, residual, atol=1e-12)


def exact_twin(cfg: EnvConfig) -> tuple[LeepsEnv, LeepsEnv]:
    """The env of cfg and its twin that reads every env-step's contacts from ContactResults
    (exact_contacts), both reset: the same seeds and actions give them the same physics."""
    env, exact = LeepsEnv(cfg), LeepsEnv(dataclasses.replace(cfg, exact_contacts=True))
    env.reset()
    exact.reset()
    return env, exact


@pytest.mark.parametrize("time_step", [0.02, 0.01])
def test_env_foot_forces_match_contact_results(time_step):
    cfg = EnvConfig(num_envs=4, seed=2, terrain_pool_size=8,
                    curriculum=CurriculumConfig(kinds=["rough", "stairs"], max_init_level=9))
    cfg.scene.physics.time_step = time_step
    env, exact = exact_twin(cfg)
    rng = np.random.default_rng(0)
    errors = []
    for _ in range(60):
        a = rng.uniform(-0.7, 0.7, size=(4, 12))
        _, _, done, _ = env.step(a)
        exact.step(a)
        # ContactResults reads (all of them in the twin) change no physics.
        np.testing.assert_array_equal(env.q_full, exact.q_full)
        # (No body touches at these actions; a body contact's read: the robot on its side.)
        np.testing.assert_array_equal(env.body_contact, exact.body_contact)
        live = ~done  # a reset env's next read is the next episode's
        errors += list(np.abs(env.foot_force[live] - exact.foot_force[live]).max(axis=(1, 2)))
    assert len(errors) > 200 and max(errors) < 0.2  # [N]; feet carry ~30 N each
    # The estimate, not the fallback, was used (25 of 240 here at dt 0.02 fell back: rough and
    # stairs at level 9, random actions, and feet on two overlapping pieces of ground).
    assert exact.exact_contact_reads == 4 * 60
    assert env.exact_contact_reads < 0.15 * 4 * 60
    assert np.mean(np.linalg.norm(env.foot_force, axis=2) > 1.0) > 0.3  # feet do touch


def test_a_trunk_on_the_ground_is_read_exactly():
    env = LeepsEnv(EnvConfig(num_envs=2, terrain_pool_size=8))
    env.reset()
    for _ in range(5):
        env.step(np.zeros((2, 12)))
    # Standing, the feet explain everything; a foot where two ground pieces overlap (touching
    # both) may be read exactly, as it is here in one of the 10 env-steps.
    standing = env.exact_contact_reads
    assert standing <= 1
    # Upside down, the trunk's top face (0.057 m above its centre) 3 mm into the ground.
    place_base(env, 0, env.q_full[0, 4:6], z=0.054, quat_wxyz=[0.0, 1.0, 0.0, 0.0])
    env.step(np.zeros((2, 12)))
    assert env.exact_contact_reads == standing + 1  # env 0 only
    assert env.body_contact[0, 0] and not env.body_contact[1].any()


def test_a_robot_on_its_side_flags_its_legs_as_contact_results_do():
    env, exact = exact_twin(EnvConfig(num_envs=2, terrain_pool_size=8))
    c = np.cos(np.pi / 4)
    for e in (env, exact):
        for _ in range(3):
            e.step(np.zeros((2, 12)))
        place_base(e, 0, e.q_full[0, 4:6], z=0.12, quat_wxyz=[c, c, 0.0, 0.0])  # roll pi/2
        e._base()  # the env's rotations follow the state placed by hand
        e.step(np.zeros((2, 12)))
    assert exact.body_contact[0, 1]  # a thigh or calf touches
    np.testing.assert_array_equal(env.body_contact, exact.body_contact)
    np.testing.assert_allclose(env.foot_force[0], exact.foot_force[0])  # env 0 read exactly


def test_a_body_pair_that_carries_no_force_is_not_a_contact():
    """ContactResults lists every penetrating pair, also one the contact solve gives no force
    (here the legs of a robot on its side lifting off at 1 m/s); such a pair is no body contact,
    as the generalized-force estimate cannot see it either."""
    from leeps_drake.env_instance import FOOT_SLOTS
    env = LeepsEnv(EnvConfig(num_envs=2, terrain_pool_size=8, exact_contacts=True))
    env.reset()
    for _ in range(3):
        env.step(np.zeros((2, 12)))
    inst = env.instances[0]
    c = np.cos(np.pi / 4)
    flags = []
    for vz in (0.0, 1.0):
        place_base(env, 0, env.q_full[0, 4:6], z=0.12, quat_wxyz=[c, c, 0.0, 0.0],
                   v_base=(0.0, 0.0, 0.0, 0.0, 0.0, vz))  # roll pi/2, legs 3-4 cm deep
        ff, bc = np.zeros((4, 3)), np.zeros(2, bool)
        inst.read_contacts(ff, bc)
        results = inst.world._contact_port.Eval(inst.world.plant_context)
        leg_forces = []
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            for b in (info.bodyA_index(), info.bodyB_index()):
                s = inst.world._slot[int(b)]
                if s is not None and s[0] == inst.k and s[1] >= FOOT_SLOTS:
                    leg_forces.append(np.linalg.norm(info.contact_force()))
        assert leg_forces and not bc[0]  # thighs or calves penetrate, the trunk does not
        flags.append((bc[1], max(leg_forces)))
    assert flags[0][0] and flags[0][1] > 10.0  # at rest the legs carry the robot
    assert not flags[1][0] and flags[1][1] == 0.0  # lifting off: pairs, but no force


def test_leg_jacobians_match_drakes_at_the_contact_point():
    """leg_jacobians with the env's contact point (foot centre - r z_W) against Drake's
    translational Jacobian in a 2-robot world with random joints and base orientations, and
    the base columns the module docstring assumes (v = [w_WB, v_WB] in the world frame)."""
    from pydrake.multibody.tree import JacobianWrtVariable
    from leeps_drake.config import SceneConfig
    from leeps_drake.env_instance import NQ, NV, EnvWorld, standing_q
    from leeps_drake.robot import FOOT_RADIUS
    rng = np.random.default_rng(0)
    world = EnvWorld(SceneConfig(), [1, 1])
    plant, ctx = world.plant, world.plant_context
    for k in range(2):
        q = standing_q([0.1, 0.2, 0.5], 0.3, DEFAULT_Q + rng.uniform(-0.3, 0.3, 12))
        quat = rng.normal(size=4)
        q[0:4] = quat / np.linalg.norm(quat)
        world.set_state(k, q, np.zeros(NV))
    state = np.zeros((2, NQ + NV))
    world.read_state(state)
    for k in range(2):
        handles = world.handles[k]
        R = quat_to_matrix(state[k, None, 0:4])[0]
        np.testing.assert_allclose(R, handles.base_body.EvalPoseInWorld(ctx).rotation().matrix(),
                                   atol=1e-12)
        offset = -FOOT_RADIUS * R[2]  # world -z, in the base frame
        J_legs = leg_jacobians(state[k, None, 7:NQ], offset[None, None, :])[0]
        p_WB = handles.base_body.EvalPoseInWorld(ctx).translation()
        feet_b = foot_positions_base(state[k, None, 7:NQ])[0]
        v_cols = world._gather[k, NQ:] - plant.num_positions()
        for j, foot in enumerate(handles.foot_bodies):
            X_WF = foot.EvalPoseInWorld(ctx)
            np.testing.assert_allclose(R @ feet_b[j] + p_WB, X_WF.translation(), atol=1e-12)
            p_F = X_WF.rotation().inverse().multiply(np.array([0.0, 0.0, -FOOT_RADIUS]))
            J = plant.CalcJacobianTranslationalVelocity(
                ctx, JacobianWrtVariable.kV, foot.body_frame(), p_F, plant.world_frame(),
                plant.world_frame())[:, v_cols]
            r = R @ (feet_b[j] + offset)  # base origin -> contact point, world frame
            np.testing.assert_allclose(J[:, 0:3], -np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]],
                                                             [-r[1], r[0], 0]]), atol=1e-12)
            np.testing.assert_allclose(J[:, 3:6], np.eye(3), atol=1e-12)
            expected = np.zeros((3, 12))
            expected[:, 3 * j:3 * j + 3] = R @ J_legs[j]
            np.testing.assert_allclose(J[:, 6:], expected, atol=1e-12)


def floor_worlds(time_step: float, count: int, base_z: float) -> list:
    """`count` EnvWorlds of 2 robots without tiles at physics dt `time_step`, each robot in the
    pit at rest with its base `base_z` above the floor (z = -1)."""
    from leeps_drake.config import SceneConfig
    from leeps_drake.env_instance import NV, EnvWorld, standing_q
    sc = SceneConfig()
    sc.physics.time_step = time_step
    worlds = [EnvWorld(sc, [1] * 2) for _ in range(count)]
    for w in worlds:
        for k in range(2):
            w.set_state(k, standing_q([0.0, 0.0, -1.0 + base_z]), np.zeros(NV))
    return worlds


@pytest.mark.parametrize("time_step", [0.02, 0.01])
def test_world_contact_reads_belong_to_the_step_about_to_be_taken(time_step):
    """EnvWorld's contact ports (unsampled) are the period's last step's, read before it and
    solved once: the step then lands where a world that read nothing lands (at dt 0.01 the
    read comes after the period's first physics step)."""
    from leeps_drake.env_instance import NQ, NV
    worlds = floor_worlds(time_step, 2, 0.30)
    rng = np.random.default_rng(3)
    tau, ff, bc = np.zeros((2, NV)), np.zeros((2, 4, 3)), np.zeros((2, 2), bool)
    states = np.zeros((2, 2, NQ + NV))
    for _ in range(20):
        a = rng.uniform(-0.5, 0.5, (2, 12))
        assert worlds[0].begin_step(a, 0.02)
        assert worlds[0].generalized_contact_forces(tau)
        worlds[0].read_contacts_of([0, 1], ff, bc)
        assert worlds[0].finish_step()
        assert worlds[1].step(a, 0.02)
        for w, out in zip(worlds, states):
            w.read_state(out)
        np.testing.assert_array_equal(states[0], states[1])
    # Standing on the floor: the four feet carry the weight (12.5 kg A1 at 9.81 m/s^2).
    np.testing.assert_allclose(ff[..., 2].sum(axis=1), tau[:, 5], rtol=1e-6)
    assert np.all(ff[..., 2].sum(axis=1) > 80.0) and not bc.any()


def test_a_failed_contact_solve_leaves_the_world_one_period_per_step():
    """A RuntimeError from Drake in the last step's contact solve (dt 0.01: after the period's
    first physics step) fails the period; the next one takes exactly two steps again."""
    from leeps_drake.env_instance import NV
    (world,) = floor_worlds(0.01, 1, 0.32)
    tau = np.zeros((2, NV))
    assert world.step(np.zeros((2, 12)), 0.02)

    class Failing:
        def Eval(self, context):
            raise RuntimeError("SAP did not converge (stand-in)")

    ports, world._tau_ports = world._tau_ports, [Failing()] * 2
    assert world.begin_step(np.zeros((2, 12)), 0.02)
    assert not world.generalized_contact_forces(tau)
    assert np.isnan(tau).all()
    world._tau_ports = ports
    taken = world._steps_taken
    assert taken == 3 and world.context.get_time() == pytest.approx(0.03)
    assert world.begin_step(np.zeros((2, 12)), 0.02)
    assert world.generalized_contact_forces(tau) and world.finish_step()
    assert world._steps_taken == taken + 2
    assert world.context.get_time() == pytest.approx(0.05)


def test_a_world_steps_as_drakes_simulator_would():
    """EnvWorld applies the plant's discrete update by hand: the same states as a Simulator
    advancing the same diagram, at dt 0.02 (one step a period) and 0.01 (two)."""
    from pydrake.systems.analysis import Simulator

    from leeps_drake.env_instance import NQ, NV
    for dt in (0.02, 0.01):
        worlds = floor_worlds(dt, 2, 0.32)
        sim = Simulator(worlds[1].diagram, worlds[1].context)
        sim.Initialize()
        rng = np.random.default_rng(4)
        states = np.zeros((2, 2, NQ + NV))
        for i in range(15):
            a = rng.uniform(-0.8, 0.8, (2, 12))
            assert worlds[0].step(a, 0.02)
            worlds[1]._action.GetMutableData().set_value(np.ravel(a))
            sim.AdvanceTo(0.02 * (i + 1))
            for w, out in zip(worlds, states):
                w.read_state(out)
            np.testing.assert_array_equal(states[0], states[1])
        assert worlds[0].context.get_time() == pytest.approx(0.3)


def proprio_rollout(config: EnvConfig, steps: int, amplitude: float, seed: int):
    """(steps, N, 46) proprioception under uniform random actions, and the env."""
    env = LeepsEnv(config)
    env.reset()
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(steps):
        obs, _, _, _ = env.step(rng.uniform(-amplitude, amplitude, (config.num_envs, 12)))
        frames.append(obs["proprio"].copy())
    return np.array(frames), env


def test_terrain_pools_grow_to_fit_and_do_not_change_the_rollout(monkeypatch):
    def run(pool):
        return proprio_rollout(EnvConfig(num_envs=3, seed=3, terrain_pool_size=pool, curriculum=(
            CurriculumConfig(kinds=["rough", "stairs", "flat"], max_init_level=9))), 30, 1.0, 0)

    sized, env = run(1)  # pools sized up front for each env's kind
    assert [i.pool_size for i in env.instances] == [80, 32, 32]
    import leeps_drake.env as env_module
    monkeypatch.setattr(env_module, "pool_size_for", lambda kind: 1)
    small, env = run(1)  # pools of one box, grown at the first reset
    assert all(i.pool_size >= t.num_boxes and i.pool_size % 16 == 0
               for i, t in zip(env.instances, env.tiles))
    assert env.instances[2].pool_size == 32  # flat needs 20 boxes: its ground in 0.5 m pieces
    big, _ = run(96)
    np.testing.assert_array_equal(small, big)
    np.testing.assert_array_equal(sized, big)


def test_robots_sharing_a_world_move_as_in_worlds_of_their_own():
    def run(robots_per_world):
        return proprio_rollout(EnvConfig(
            num_envs=4, seed=5, terrain_pool_size=8, robots_per_world=robots_per_world,
            curriculum=CurriculumConfig(kinds=["rough", "stairs"], max_init_level=9)), 40, 0.6, 1)

    alone, env1 = run(1)
    shared, env4 = run(4)
    assert len(env1.worlds) == 4 and len(env4.worlds) == 1
    # Same physics up to the solver's tolerance (one SAP problem for all four vs four).
    np.testing.assert_allclose(shared, alone, atol=1e-4)  # 1.2e-5 seen after 24 steps


def test_the_floor_lies_under_every_robot_of_a_big_world():
    from leeps_drake.config import SceneConfig
    from leeps_drake.env_instance import NQ, NV, EnvWorld, standing_q
    world = EnvWorld(SceneConfig(), [1] * 15)  # robot 14 sits 112 m out along +y
    for k in range(15):  # no tiles: every robot stands in the pit, on the floor at z = -1
        world.set_state(k, standing_q([0.0, 0.0, -1.0 + 0.32]), np.zeros(NV))
    for _ in range(25):
        world.step(np.zeros((15, 12)), 0.02)
    state = np.zeros((15, NQ + NV))
    world.read_state(state)
    assert np.all(np.abs(state[:, 6] - (-1.0 + 0.28)) < 0.05)  # standing height on the floor
