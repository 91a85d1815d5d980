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


def test_a_resumed_runs_first_chunk_starts_on_tiles_of_the_loaded_levels(tmp_path):
    """train.py loads a resumed run's curriculum after the workers start: their envs must not be
    reset (tiles made) before it arrives, or every env's first episode runs on a level-0 tile
    and is judged against the loaded level."""
    import dataclasses

    import numpy as np

    from leeps_drake.env import LeepsEnv
    cfg = load_config(TrainRunConfig, REPO / "training" / "configs" / "smoke.yaml",
                      "{workers: 2, rollout: chunked}")
    env = make_rollout_env(cfg)
    try:
        states = env.curriculum_state()
        for st in states:
            st["levels"] = np.full_like(np.asarray(st["levels"]), cfg.env.curriculum.num_levels - 1)
        env.load_curriculum_state(states)
        runner = OnPolicyRunner(env, cfg.teacher, tmp_path)
        runner._collect({}, {})
        first = {g: env.chunk(f"raw/{g}")[0] for g in ("proprio", "scan", "factors")}
    finally:
        env.close()

    def first_obs(load: bool) -> dict:
        """The same workers' envs, built here, reset with or without the loaded levels."""
        out = {g: [] for g in first}
        for ids, st in zip(env.parts, states):
            e = LeepsEnv(dataclasses.replace(cfg.env, num_envs=len(ids)), env_ids=ids)
            if load:
                e.curriculum.load_state_dict(st)
            obs = e.reset()
            for g in first:
                out[g].append(obs[g].copy())
        return {g: np.concatenate(v) for g, v in out.items()}
    loaded, initial = first_obs(True), first_obs(False)
    assert any(not np.array_equal(loaded[g], initial[g]) for g in first)  # the test can tell
    for g in first:
        np.testing.assert_array_equal(first[g], loaded[g])


def test_two_runs_of_one_seed_collect_the_same_first_chunk(tmp_path):
    """The workers' action noise comes from the run's seed, not from each process's start."""
    cfg = load_config(TrainRunConfig, REPO / "training" / "configs" / "smoke.yaml",
                      "{workers: 2, rollout: chunked}")
    chunks = []
    for run in range(2):
        env = make_rollout_env(cfg)
        try:
            runner = OnPolicyRunner(env, cfg.teacher, tmp_path / str(run))
            runner._collect({}, {})
            chunks.append(runner.storage.actions.clone())
        finally:
            env.close()
    torch.testing.assert_close(chunks[0], chunks[1], atol=0.0, rtol=0.0)
