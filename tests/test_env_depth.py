"""Depth frames in the training env (for DAgger): what they see and when they refresh."""
import numpy as np

from leeps_drake.config import load_config
from leeps_drake.env import EnvConfig, LeepsEnv

STILL = ("randomization: {xy_noise: 0.0, yaw_noise: 0.0, joint_noise: 0.0, "
         "camera_pitch_noise: 0.0}")


def _env(kind, difficulty, extra=""):
    cfg = load_config(EnvConfig, overrides=(
        f"{{num_envs: 1, depth_enabled: true, {STILL}, curriculum: {{kinds: [{kind}], "
        f"eval_difficulty: {difficulty}}} {extra}}}"))
    return LeepsEnv(cfg)


def _metres(frame, cfg):
    return (frame.reshape(cfg.depth.out_height, cfg.depth.out_width) + 0.5) * 2.0


def test_depth_sees_a_barrier_ahead():
    env = _env("barrier", 1.0)
    obs = env.reset()
    assert env.obs_sizes["depth"] == 58 * 87
    d = _metres(obs["depth"][0], env.cfg)
    tile = env.tiles[0]
    k = np.argmax(tile.box_centers[:, 2] + 0.5 * tile.box_sizes[:, 2])  # the wall: the top box
    wall = tile.box_centers[k, 0] - 0.5 * tile.box_sizes[k, 0]
    camera_x = env.q_full[0, 4] + 0.27
    # The 0.8 m wall fills the image centre at its distance from the camera (+-5 cm).
    assert abs(d[29, 43] - (wall - camera_x)) < 0.05
    flat = _metres(_env("flat", 0.0).reset()["depth"][0], env.cfg)
    assert flat[29, 43] > d[29, 43] + 0.3  # on flat ground the centre ray meets the ground


def test_depth_refreshes_at_its_rate_with_one_frame_of_latency():
    env = _env("flat", 0.0)
    env.reset()
    seen = []
    for _ in range(16):
        obs, *_ = env.step(np.full((1, 12), 0.5))  # crouch: the view changes every step
        seen.append(obs["depth"][0].copy())
    changed = [k for k in range(1, 16) if not np.array_equal(seen[k], seen[k - 1])]
    # Renders at steps 5, 10, 15 (10 Hz); the obs shows the previous render, so the frame
    # rendered at step 5 first appears at step 10 (index 9).
    assert changed == [9, 14]


def test_env_runs_the_combined_course_on_a_longer_map():
    cfg = load_config(EnvConfig, overrides=(
        f"{{num_envs: 2, {STILL}, curriculum: {{kinds: [course, flat], eval_difficulty: 0.5}}}}"))
    env = LeepsEnv(cfg)
    obs = env.reset()
    course = env.tiles[0]
    assert course.kind == "course" and course.grid.nx > 481 and env.grid.nx >= course.grid.nx
    np.testing.assert_allclose(env.height_maps[0, :course.grid.nx], course.height, atol=1e-6)
    for _ in range(3):
        obs, *_ = env.step(np.zeros((2, 12)))
    assert all(np.isfinite(v).all() for v in obs.values())


def test_camera_pitch_is_drawn_per_episode_and_moves_the_view():
    """With camera_pitch_noise each episode's camera pitches by its own draw on the mount (the
    same state seen from two draws differs); with 0 every env sees from the model's pitch."""
    from leeps_drake.robot import CAMERA_PITCH
    env = _env("flat", 0.0, ", num_envs: 2, randomization: {xy_noise: 0.0, yaw_noise: 0.0, "
               "joint_noise: 0.0, camera_pitch_noise: 5.0}")
    obs = env.reset()
    pitch = env.camera_pitch.copy()
    assert np.all(np.abs(pitch - CAMERA_PITCH) <= np.radians(5.0)) and pitch[0] != pitch[1]
    # The two envs stand on the same tile in the same state: only the pitch differs.
    assert np.abs(obs["depth"][0] - obs["depth"][1]).max() > 0.05
    env.worlds[env._world[1]].set_camera_pitch(env._robot[1], pitch[0])
    same = env.instances[0].render_depth(), env.instances[1].render_depth()
    np.testing.assert_allclose(same[0], same[1], atol=1e-4)
    still = _env("flat", 0.0)
    still.reset()
    assert still.camera_pitch[0] == CAMERA_PITCH


def test_depth_cameras_leave_the_physics_bitwise_as_without_them():
    """The cameras live in a diagram of their own (env_cameras.EnvCameras): an env that renders
    steps the same states, bit for bit, as one that does not."""
    def states(depth):
        cfg = load_config(EnvConfig, overrides=(
            f"{{num_envs: 2, depth_enabled: {depth}, {STILL}, "
            "curriculum: {kinds: [stairs, rock_jumbles], eval_difficulty: 0.6}}"))
        env, rng = LeepsEnv(cfg), np.random.default_rng(3)
        env.reset()
        out = []
        for _ in range(12):
            env.step(rng.uniform(-0.4, 0.4, (2, 12)))
            out.append(env.q_full.copy())
        return np.array(out)
    np.testing.assert_array_equal(states("true"), states("false"))
