"""Chunked rollout workers: workers that act themselves hand back a chunk PPO can use as is."""
import sys
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from leeps_drake.config import load_config  # noqa: E402
from training.runner import OnPolicyRunner  # noqa: E402
from training.train import TrainRunConfig, make_rollout_env  # noqa: E402


def test_chunked_workers_feed_the_runner(tmp_path):
    cfg = load_config(TrainRunConfig, REPO / "training" / "configs" / "smoke.yaml",
                      "{workers: 2, rollout: chunked, teacher: {ppo: {bounds_loss_coef: 0.01, mirror_loss_coef: 0.1}}}")
    env = make_rollout_env(cfg)
    try:
        runner = OnPolicyRunner(env, cfg.teacher, tmp_path)
        sums, counts = {}, {}
        runner._collect(sums, counts)
        st = runner.storage
        T, n = cfg.teacher.ppo.num_steps_per_env, cfg.env.num_envs
        assert st.step == T and st.actions.shape == (T, n, 12)
        # The workers acted with the learner's weights and normalizer: re-evaluating the stored
        # actions gives the stored log-probs and values (no behaviour/learner mismatch).
        with torch.no_grad():
            obs = {g: x.reshape(T * n, -1) for g, x in st.obs.items()}
            ovr = {k: st.overrides[k].reshape(T * n, -1) for k in st.active_overrides}
            ev = runner.actor_critic.evaluate(obs, st.actions.reshape(T * n, -1), **ovr)
        torch.testing.assert_close(ev.log_prob, st.log_probs.reshape(-1), atol=1e-4, rtol=1e-4)
        torch.testing.assert_close(ev.value, st.values.reshape(-1), atol=1e-4, rtol=1e-4)
        assert torch.isfinite(st.returns).all()
        runner.learn(1)
        assert (tmp_path / "progress.csv").is_file()
        # The bounds loss reached the learner (and the workers' PPO accepted the env's bounds),
        header = (tmp_path / "progress.csv").read_text().splitlines()[0]
        assert "Loss/bounds_loss" in header
        assert "Loss/mirror_loss" in header  # and the mirror loss, with the env's mirror
        assert len(env.curriculum_state()) == 2
        # Each worker timed its own chunk, and the row has the slowest and the fastest.
        assert len(env.busy_seconds) == 2 and min(env.busy_seconds) > 0
        from training.report import report
        row = dict(zip(header.split(","), (tmp_path / "progress.csv").read_text()
                       .splitlines()[-1].split(",")))
        assert float(row["worker_busy_max"]) >= float(row["worker_busy_min"]) > 0
        assert "rollout workers over 1 iterations" in report(tmp_path)
    finally:
        env.close()
