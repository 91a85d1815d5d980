"""training/evaluate.py's per-episode record on hand-built states (no policy, no Drake)."""
from types import SimpleNamespace

import numpy as np
import pytest

from training import evaluate as evaluate_mod

END_REASONS = ["time_out", "broken", "body_contact", "tilt", "low_base", "off_course"]


def rolled(q: np.ndarray, roll: float) -> np.ndarray:
    q[:, 0:4] = [np.cos(roll / 2), np.sin(roll / 2), 0.0, 0.0]  # w, x, y, z: about base x
    return q


def test_episode_record_mean_roll_is_a_constant_lean():
    """Held at roll +0.3 rad for 4 steps, then -0.1 for 1, the episode's record has roll_mean
    0.22 and pitch_mean 0 (means over the states before each step), roll_max 0.3 (the peak
    |roll|, its end state included)."""
    n = 2
    env = SimpleNamespace(num_envs=n, friction=np.ones(n), motor_strength=np.ones((n, 12)),
                          latency=np.zeros(n, int), added_mass=np.zeros(n),
                          q_full=np.zeros((n, 19)), v_full=np.zeros((n, 18)),
                          cfg=SimpleNamespace(control_dt=0.02))
    track = evaluate_mod._EpisodeTrack(env)
    for roll in [0.3, 0.3, 0.3, 0.3, -0.1]:
        rolled(env.q_full, roll)
        track.before_step(env)
    env.last_end_state = np.concatenate([rolled(np.zeros((n, 19)), -0.2), env.v_full], axis=1)
    env.last_success, env.last_end_reason = np.zeros(n, bool), np.zeros(n, int)
    env.last_traversed, env.last_distance = np.ones(n), np.ones(n)
    row = track.row(env, 0, "flat", 0.0, END_REASONS)
    assert set(row) | {"round", "env"} == set(evaluate_mod.EPISODE_FIELDS)  # evaluate() adds them
    assert row["roll_mean"] == pytest.approx(0.22)
    assert row["pitch_mean"] == pytest.approx(0.0, abs=1e-12)
    assert row["roll_max"] == pytest.approx(0.3) and row["t_end"] == pytest.approx(0.1)


def test_episode_record_approach_speed_is_the_mean_before_the_obstacle():
    """States at x = 0.5, 1.1, 1.4, 1.6 m moving at 1, 2, 3, 4 m/s: speed_approach is the mean
    over the two states in [1.0, 1.5) m, 2.5 m/s; an env never there records None."""
    n = 2
    env = SimpleNamespace(num_envs=n, friction=np.ones(n), motor_strength=np.ones((n, 12)),
                          latency=np.zeros(n, int), added_mass=np.zeros(n),
                          q_full=np.zeros((n, 19)), v_full=np.zeros((n, 18)),
                          cfg=SimpleNamespace(control_dt=0.02))
    env.q_full[:, 0] = 1.0  # identity quaternion
    track = evaluate_mod._EpisodeTrack(env)
    for x, speed in [(0.5, 1.0), (1.1, 2.0), (1.4, 3.0), (1.6, 4.0)]:
        env.q_full[0, 4], env.v_full[0, 3] = x, speed
        track.before_step(env)
    env.last_end_state = np.concatenate([env.q_full, env.v_full], axis=1)
    env.last_success, env.last_end_reason = np.zeros(n, bool), np.zeros(n, int)
    env.last_traversed, env.last_distance = np.ones(n), np.ones(n)
    assert track.row(env, 0, "barrier", 0.2, END_REASONS)["speed_approach"] == pytest.approx(2.5)
    assert track.row(env, 1, "barrier", 0.2, END_REASONS)["speed_approach"] is None
