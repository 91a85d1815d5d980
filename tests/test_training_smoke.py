"""Training smoke: train.py runs, resumes, and its checkpoint drives simulate and evaluate."""
import csv
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from leeps_drake import simulate  # noqa: E402
from training import evaluate as evaluate_mod  # noqa: E402
from training import train  # noqa: E402

SMOKE = REPO / "training" / "configs" / "smoke.yaml"


class RawPolicy:
    """A stand-in teacher for the tools' tests: acts with act_fn(raw observations), no
    normalizer."""

    normalizer = None

    def __init__(self, obs_sizes, act_fn):
        self.obs_sizes, self._act = obs_sizes, act_fn

    def normalize(self, obs):
        return {g: np.asarray(x, dtype=np.float32) for g, x in obs.items()}

    def act(self, obs, **_):
        return self._act(obs)


def _rows(run_dir: Path):
    with open(run_dir / "progress.csv") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("runs") / "smoke"
    train.main(["--config", str(SMOKE), "--run-dir", str(run_dir)])
    return run_dir


def test_smoke_run_writes_its_files(smoke_run):
    for name in ("config.yaml", "commands.txt", "progress.csv", "last.pt",
                 "learning_curves.png"):
        assert (smoke_run / name).is_file(), name
    rows = _rows(smoke_run)
    assert [int(r["iteration"]) for r in rows] == [0, 1]
    assert float(rows[-1]["samples"]) == 2 * 4 * 8


def test_resume_continues_the_iterations(smoke_run, tmp_path):
    import shutil
    run_dir = tmp_path / "resumed"
    shutil.copytree(smoke_run, run_dir)
    train.main(["--resume", str(run_dir), "--iterations", "3"])
    assert [int(r["iteration"]) for r in _rows(run_dir)] == [0, 1, 2]


def test_resume_on_more_workers_keeps_the_curriculum_levels(smoke_run, tmp_path):
    """The 1-worker smoke run, its levels set by hand, resumed on 2 chunked workers: the
    checkpoint's one curriculum part is dealt over the two (flat envs at 2 and 3, barrier
    envs at 1 and 4 before the resume), so each worker's flat and barrier env hold one of
    those levels, give or take the one promotion or demotion of a finished episode."""
    import shutil

    from training.checkpoint import load_checkpoint, save_checkpoint
    run_dir = tmp_path / "resumed"
    shutil.copytree(smoke_run, run_dir)
    payload = load_checkpoint(run_dir / "last.pt", "teacher")
    (part,) = payload["extra"]["curriculum"]
    assert list(part["kind_index"]) == [0, 0, 1, 1]
    part["levels"] = np.array([2, 3, 1, 4])
    save_checkpoint(run_dir / "last.pt", payload)
    train.main(["--resume", str(run_dir), "--workers", "2", "--set",
                "{rollout: chunked}", "--iterations", "3"])
    parts = load_checkpoint(run_dir / "last.pt", "teacher")["extra"]["curriculum"]
    assert len(parts) == 2
    flat = sorted(int(p["levels"][list(p["kind_index"]).index(0)]) for p in parts)
    barrier = sorted(int(p["levels"][list(p["kind_index"]).index(1)]) for p in parts)
    assert all(abs(a - b) <= 1 for a, b in zip(flat, [2, 3])), flat
    assert all(abs(a - b) <= 1 for a, b in zip(barrier, [1, 4])), barrier


def test_new_run_refuses_an_existing_run_dir(smoke_run):
    with pytest.raises(SystemExit, match="already holds a run"):
        train.main(["--config", str(SMOKE), "--run-dir", str(smoke_run)])


def test_bad_config_key_is_one_clear_error(tmp_path):
    with pytest.raises(SystemExit, match="kindz"):
        train.main(["--config", str(SMOKE), "--run-dir", str(tmp_path / "x"),
                    "--set", "{env: {curriculum: {kindz: [flat]}}}"])


def test_flat_sprint_overlay_keeps_the_teacher_config_it_does_not_name():
    from leeps_drake.config import load_config
    configs = REPO / "training" / "configs"
    teacher = load_config(train.TrainRunConfig, configs / "teacher.yaml")
    sprint = load_config(train.TrainRunConfig, [configs / "teacher.yaml",
                                                configs / "flat_sprint.yaml"])
    assert sprint.env.curriculum.kinds == ["flat"] and sprint.env.target_distance == 3.0
    assert (sprint.env.num_envs, sprint.teacher.ppo.learning_rate) == (40, 4e-4)
    assert sprint.teacher.ppo.learning_rate_steps == []
    assert sprint.env.rewards["orientation"] == teacher.env.rewards["orientation"] == -5.0
    assert sprint.teacher.policy == teacher.teacher.policy


def test_an_env_factory_without_chunked_workers_is_one_clear_error():
    import dataclasses
    from leeps_drake.config import load_config
    cfg = load_config(train.TrainRunConfig, REPO / "training" / "configs" / "smoke.yaml")
    with pytest.raises(ValueError, match="env factory needs chunked rollout workers"):
        train.make_rollout_env(dataclasses.replace(cfg, rollout="serial"), env_factory=print)


def test_mirror_loss_on_an_env_without_a_mirror_is_one_clear_error(tmp_path):
    grid = "{x_min: 0.0, x_max: 0.6, y_min: 0.0, y_max: 0.3, spacing: 0.1}"
    with pytest.raises(SystemExit, match=r"train.py: error: scan dot .* has no mirror image"):
        train.main(["--config", str(SMOKE), "--run-dir", str(tmp_path / "x"), "--set",
                    f"{{env: {{scan: {{terrain_grids: [{grid}]}}}}, "
                    "teacher: {ppo: {mirror_loss_coef: 0.1}}}"])


def test_checkpoint_drives_simulate_headless(smoke_run):
    out = simulate.run(simulate.parse_args(["--policy", str(smoke_run / "last.pt"),
                                            "--terrain", "barrier", "--duration", "0.3"]))
    assert np.all(np.isfinite(out["final_base"]))
    assert out["final_base"][2] > 0.0  # still on the course, not in the pit


def test_simulate_with_a_policy_runs_from_outside_the_repository(smoke_run, tmp_path):
    """`python -m leeps_drake.simulate --policy` loads checkpoints with training's loaders,
    which the install provides (pyproject's packages), whatever the working directory."""
    import os
    import subprocess
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([sys.executable, "-m", "leeps_drake.simulate", "--policy",
                           str(smoke_run / "last.pt"), "--terrain", "flat", "--duration", "0.1"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "final base" in done.stdout


def test_a_policy_trained_on_near_targets_walks_to_one_in_a_scene(smoke_run):
    import dataclasses

    from leeps_drake.config import SceneConfig, TerrainConfig
    from leeps_drake.scene import build_scene
    from leeps_drake.systems.policy import load_policy_checkpoint
    ckpt = load_policy_checkpoint(smoke_run / "last.pt")
    cfg = SceneConfig(terrain=TerrainConfig(kind="flat"))
    assert np.array_equal(build_scene(cfg, policy=ckpt).target, build_scene(cfg).tile.target)
    near = dataclasses.replace(ckpt, env_config=dataclasses.replace(ckpt.env_config,
                                                                    target_distance=3.0))
    np.testing.assert_allclose(build_scene(cfg, policy=near).target, [3.0, 0.0, 0.0])


def test_evaluate_reports_a_success_rate(smoke_run):
    from leeps_drake.env import END_REASONS
    from leeps_drake.systems.policy import load_policy_checkpoint
    r = evaluate_mod.evaluate(load_policy_checkpoint(smoke_run / "last.pt"), "flat", 0.0,
                              episodes=2, num_envs=2)
    assert r["episodes"] >= 2 and 0.0 <= r["success"] <= 1.0
    assert r["median_distance"] >= 0.0
    assert r["ended"] and set(r["ended"]) <= set(END_REASONS)


def test_evaluate_episode_details_agree_with_the_summary(smoke_run, tmp_path):
    import json

    from leeps_drake.systems.policy import load_policy_checkpoint
    ckpt = load_policy_checkpoint(smoke_run / "last.pt")
    details = []
    r = evaluate_mod.evaluate(ckpt, "stairs", 0.5, episodes=3, num_envs=2, details=details)
    assert len(details) == r["episodes"] == 3
    assert set(details[0]) == set(evaluate_mod.EPISODE_FIELDS)
    assert np.mean([e["success"] for e in details]) == r["success"]
    assert np.mean([e["traversed"] for e in details]) == pytest.approx(r["traversed"])
    for e in details:
        assert 0.0 < e["t_end"] <= ckpt.env_config.episode_length + 1e-9
        assert e["ended"] != "time_out" or e["t_end"] == pytest.approx(
            ckpt.env_config.episode_length)  # the first episode's length, not a later one's
        assert e["speed_max"] >= e["speed_end"] >= 0.0 and e["roll_max"] >= 0.0
        assert 0.6 <= e["friction"] <= 1.5 and e["latency"] in (0, 1)
    out = tmp_path / "episodes.jsonl"
    evaluate_mod.main(["--policy", str(smoke_run / "last.pt"), "--kinds", "flat",
                       "--difficulties", "0", "--episodes", "2", "--num-envs", "2",
                       "--episodes-out", str(out)])
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert len(lines) == 2 and {e["kind"] for e in lines} == {"flat"}


def test_stochastic_evaluation_samples_other_actions(smoke_run):
    from leeps_drake.systems.policy import load_policy_checkpoint
    ckpt = load_policy_checkpoint(smoke_run / "last.pt")
    a, b, c = (evaluate_mod.evaluate(ckpt, "rough", 0.5, episodes=2, num_envs=2, stochastic=s)
               for s in (False, True, False))
    assert a == c  # the mean policy is deterministic
    assert b["median_distance"] != a["median_distance"]


def test_evaluate_json_names_the_checkpoint_iteration(smoke_run, tmp_path):
    import json
    import torch
    out = tmp_path / "eval.json"
    evaluate_mod.main(["--policy", str(smoke_run / "last.pt"), "--kinds", "flat",
                       "--difficulties", "0", "--episodes", "1", "--num-envs", "1",
                       "--out", str(out)])
    result = json.loads(out.read_text())
    saved = torch.load(smoke_run / "last.pt", weights_only=False, map_location="cpu")
    assert result["iteration"] == saved["iteration"] > 0
    assert result["results"][0]["kind"] == "flat"


def test_evaluate_set_changes_the_env_and_rejects_unknown_keys(smoke_run, tmp_path):
    import json
    out = tmp_path / "eval.json"
    base = ["--policy", str(smoke_run / "last.pt"), "--kinds", "flat", "--difficulties", "0",
            "--episodes", "1", "--num-envs", "1", "--out", str(out)]
    episodes = tmp_path / "episodes.jsonl"
    evaluate_mod.main(base + ["--set", "{episode_length: 1.0, task_start: 0.5}",
                              "--episodes-out", str(episodes)])
    result = json.loads(out.read_text())
    assert result["overrides"] == "{episode_length: 1.0, task_start: 0.5}"
    assert (result["num_envs"], result["seed"]) == (1, evaluate_mod.EVAL_SEED)
    assert json.loads(episodes.read_text())["t_end"] == pytest.approx(1.0)  # not 8 s
    out.unlink()
    with pytest.raises(SystemExit, match="bad config in --set overrides.*no_such_key"):
        evaluate_mod.main(base + ["--set", "{no_such_key: 1}"])
    assert not out.exists()


@pytest.mark.parametrize("argv, message", [
    (["--terrain", "lava"], "unknown terrain 'lava'"),
    (["--difficulty", "1.5"], "outside [0, 1]"),
    (["--policy", "missing.pt"], "does not exist"),
])
def test_simulate_bad_input_is_one_error_line(argv, message, capsys):
    with pytest.raises(SystemExit) as e:
        simulate.main(argv + ["--duration", "0.1"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_simulate_rejects_a_file_that_is_not_a_checkpoint(tmp_path, capsys):
    bogus = tmp_path / "bogus.pt"
    bogus.write_bytes(b"not a checkpoint")
    with pytest.raises(SystemExit):
        simulate.main(["--policy", str(bogus), "--duration", "0.1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bogus.pt" in err[0]


def _diagram_and_env_paths(ck, teacher, steps: int, sampled_outputs: bool):
    """Base positions after each control step: the policy in a Drake diagram (PolicySystem +
    ScanDotSensor, plant with or without sampled output ports), and in the env on the same tile
    without randomization at latency 0 after one zero-action step and at latency 1."""
    import dataclasses

    from pydrake.systems.analysis import Simulator

    from leeps_drake.config import TerrainConfig
    from leeps_drake.env import LeepsEnv
    from leeps_drake.scene import build_scene
    ec = ck.env_config
    cur = dataclasses.replace(ec.curriculum, kinds=["flat"], eval_difficulty=0.0)
    paths = {}
    for latency in (0, 1):
        still = dataclasses.replace(ec.randomization, added_mass=[0.0, 0.0],
                                    motor_strength=[1.0, 1.0], friction=[1.0, 1.0],
                                    latency_steps=[latency, latency], xy_noise=0.0,
                                    yaw_noise=0.0, joint_noise=0.0)
        env = LeepsEnv(dataclasses.replace(ec, num_envs=1, randomization=still, curriculum=cur))
        obs, path = env.reset(), []
        for k in range(steps):
            if latency == 0 and k == 0:
                a = np.zeros((1, 12))  # as the diagram's first step
            else:
                a = teacher.act(teacher.normalize({g: obs[g] for g in teacher.obs_sizes}),
                                estimated_priv=False, adapted_latent=False).numpy()
            obs, *_ = env.step(a)
            path.append(env.q_full[0, 4:7].copy())
        paths[latency] = np.array(path)
    scene = build_scene(dataclasses.replace(ec.scene, terrain=TerrainConfig(kind="flat")),
                        tile=env.tiles[0], policy=dataclasses.replace(ck, teacher=teacher),
                        sampled_outputs=sampled_outputs)
    sim = Simulator(scene.diagram)
    ctx = sim.get_mutable_context()
    scene.set_start(ctx)
    sim.Initialize()
    pc = scene.plant.GetMyContextFromRoot(ctx)
    path = []
    for k in range(steps):
        sim.AdvanceTo(ec.control_dt * (k + 1))
        path.append(scene.plant.GetPositions(pc)[4:7].copy())
    return np.array(path), paths


def test_policy_system_matches_the_env(smoke_run):
    """The teacher in a Drake diagram moves the robot as it does in the training env with the
    same tile and no randomization, at the latency the diagram's plant gives
    (systems.policy.PolicySystem)."""
    from leeps_drake.systems.policy import load_policy_checkpoint
    ck = load_policy_checkpoint(smoke_run / "last.pt")
    diagram, env = _diagram_and_env_paths(ck, ck.teacher, 15, sampled_outputs=True)
    np.testing.assert_allclose(diagram, env[0], atol=5e-3)


@pytest.mark.parametrize("sampled_outputs, latency", [(True, 0), (False, 1)])
def test_policy_system_acts_at_the_latency_it_reports(smoke_run, sampled_outputs, latency):
    """A policy whose joints follow a 2.5 Hz sine of the episode time it observes (time_left):
    the diagram's robot follows the env's at the latency the PolicySystem feeds the policy,
    and not the other one."""
    import math

    import torch

    from leeps_drake.observations import FACTOR, PROPRIO
    from leeps_drake.systems.policy import load_policy_checkpoint
    ck = load_policy_checkpoint(smoke_run / "last.pt")
    seen = []

    def swing(obs):
        seen.append(float(obs["factors"][0, FACTOR["latency"]][0]))
        t = (1.0 - torch.as_tensor(obs["proprio"][:, PROPRIO["time_left"]])) * 8.0
        return (1.5 * torch.sin(2 * math.pi * 2.5 * t)).repeat(1, 12)

    diagram, env = _diagram_and_env_paths(ck, RawPolicy(ck.teacher.obs_sizes, swing), 25,
                                          sampled_outputs)
    err = {k: float(np.abs(diagram - p).max()) for k, p in env.items()}
    assert seen[-1] == latency  # the diagram's factor (the env ones come first)
    assert err[latency] < 5e-3 and err[1 - latency] > 3 * err[latency], err


def test_gait_reports_every_joint_and_the_base(smoke_run, tmp_path, capsys):
    import json

    from training import gait as gait_mod
    out = tmp_path / "gait.json"
    gait_mod.main(["--policy", str(smoke_run / "last.pt"), "--envs", "2", "--seconds", "0.3",
                   "--skip", "0.1", "--out", str(out)])
    r = json.loads(out.read_text())
    printed = capsys.readouterr().out
    assert len(r["joints"]) == 12 and "| RL_hip_joint |" in printed
    for j in r["joints"].values():
        assert 0.0 <= j["action_saturated"] <= 1.0 and 0.0 <= j["beyond_soft_limit"] <= 1.0
        assert j["dq_std"] >= 0.0 and np.isfinite(j["action_mean"])
    assert abs(r["roll_mean"]) < 1.0  # the episodes end by tilt past 1 rad
    assert r["mirror_error"] >= 0.0 and "mirror error" in printed
    with pytest.raises(SystemExit, match="need 0 <= skip < seconds"):
        gait_mod.main(["--policy", str(smoke_run / "last.pt"), "--seconds", "0.1",
                       "--skip", "0.2"])


def test_gait_finds_a_leg_held_on_its_stop(smoke_run):
    """A policy that stands in the default pose but drives the rear-left hip with +8 (beyond
    its +2.8 bound): that hip sits at its upper stop, its action is always saturated and beyond
    the soft limit; the front-left hip is at its default."""
    import dataclasses

    import torch

    from leeps_drake.robot import DEFAULT_Q, Q_LOWER, Q_UPPER
    from leeps_drake.systems.policy import load_policy_checkpoint
    from training import gait as gait_mod
    ckpt = load_policy_checkpoint(smoke_run / "last.pt")

    def hip_on_stop(obs):
        a = torch.zeros(len(next(iter(obs.values()))), 12)
        a[:, 6] = 8.0  # RL hip (robot.JOINT_NAMES order)
        return a

    hip_policy = RawPolicy(ckpt.teacher.obs_sizes, hip_on_stop)
    r = gait_mod.gait(dataclasses.replace(ckpt, teacher=hip_policy), envs=2, seconds=1.0)
    hip, other = r["joints"]["RL_hip_joint"], r["joints"]["FL_hip_joint"]
    assert hip["dq_mean"] == pytest.approx(Q_UPPER[6] - DEFAULT_Q[6], abs=0.03)
    assert hip["dq_std"] < 0.02 and hip["action_mean"] == pytest.approx(8.0)
    assert hip["action_saturated"] == 1.0 and hip["beyond_soft_limit"] == 1.0
    assert abs(other["dq_mean"]) < 0.05 and other["action_saturated"] == 0.0
    # Its mirror image drives the rear-right hip with -8 instead: (8^2 + 8^2) / 12 per joint.
    assert r["mirror_error"] == pytest.approx(128.0 / 12.0)
    # Acting with the mirror image puts the rear-right hip on its lower stop instead.
    r = gait_mod.gait(dataclasses.replace(ckpt, teacher=hip_policy), envs=2, seconds=1.0,
                      mirrored=True)
    hip, other = r["joints"]["RR_hip_joint"], r["joints"]["FR_hip_joint"]
    assert hip["dq_mean"] == pytest.approx(Q_LOWER[9] - DEFAULT_Q[9], abs=0.03)
    assert hip["action_mean"] == pytest.approx(-8.0) and hip["action_saturated"] == 1.0
    assert abs(other["dq_mean"]) < 0.05 and r["mirrored"]


def test_sensitivity_finds_the_one_group_a_policy_reads(smoke_run, capsys):
    """A policy whose action is its first 12 scan dots: shuffling the scan moves it, shuffling
    any other group moves nothing; the smoke run's own policy prints a row per group."""
    import dataclasses

    import torch

    from leeps_drake.systems.policy import load_policy_checkpoint
    from training import sensitivity as sens
    ckpt = load_policy_checkpoint(smoke_run / "last.pt")

    scan_only = RawPolicy(ckpt.teacher.obs_sizes,
                          lambda obs: torch.as_tensor(obs["scan"][:, :12]).clone())
    r = sens.sensitivity(dataclasses.replace(ckpt, teacher=scan_only), kind="barrier",
                         difficulty=0.5, envs=2, seconds=0.6)
    assert 2 <= r["states"] <= 60 and r["z_std"] is None
    assert r["scan"]["change"] > 0.0
    for g in ckpt.teacher.obs_sizes:
        if g != "scan":
            assert r[g]["change"] == 0.0, g
    sens.main(["--policy", str(smoke_run / "last.pt"), "--envs", "2", "--seconds", "0.2"])
    printed = capsys.readouterr().out
    for g in ckpt.teacher.obs_sizes:
        assert f"| {g} |" in printed
    assert "factor latent z_t" in printed
    with pytest.raises(SystemExit, match="does not exist"):
        sens.main(["--policy", str(smoke_run / "missing.pt")])


def test_grow_obs_adds_apex_dots_without_changing_the_policy_and_the_run_resumes(tmp_path):
    """A run trained with the forward apex grid only, grown to the default grids (6 more dots
    behind the base): same actions, values and latents for any values of the new dots."""
    import torch

    from training import grow_obs
    from training.teacher import load_teacher
    run_dir = tmp_path / "forward_apex"
    ahead = "{env: {scan: {apex_grids: [{x_min: 0.0, x_max: 1.2, y_min: -0.15, y_max: 0.15, " \
            "spacing: 0.15}]}}}"
    train.main(["--config", str(SMOKE), "--run-dir", str(run_dir), "--set", ahead])
    old = load_teacher(run_dir / "last.pt")
    with pytest.raises(SystemExit, match="teacher.policy differs"):
        grow_obs.main(["--checkpoint", str(run_dir / "last.pt"), "--config", str(SMOKE),
                       "--set", "{teacher: {policy: {actor_hidden: [16]}}}"])
    grow_obs.main(["--checkpoint", str(run_dir / "last.pt"), "--config", str(SMOKE)])
    new = load_teacher(run_dir / "last.pt")
    assert (old.obs_sizes["apex"], new.obs_sizes["apex"]) == (27, 33)
    rng = np.random.default_rng(0)
    obs = {g: rng.normal(size=(5, n)).astype(np.float32) for g, n in old.obs_sizes.items()}
    for seed in (1, 2):  # the new dots' values do not matter
        grown = dict(obs, apex=np.concatenate(
            [obs["apex"], np.random.default_rng(seed).normal(size=(5, 6)) * 5], axis=1))
        with torch.no_grad():
            a_old = old.act(old.normalize(obs), estimated_priv=False, adapted_latent=False)
            a_new = new.act(new.normalize(grown), estimated_priv=False, adapted_latent=False)
            v_old = old.actor_critic.value(old.normalize(obs))
            v_new = new.actor_critic.value(new.normalize(grown))
        torch.testing.assert_close(a_new, a_old, rtol=0, atol=1e-6)
        torch.testing.assert_close(v_new, v_old, rtol=0, atol=1e-6)
    train.main(["--resume", str(run_dir), "--config", str(SMOKE), "--iterations", "3"])
    assert [int(r["iteration"]) for r in _rows(run_dir)] == [0, 1, 2]
    with pytest.raises(SystemExit, match="shrink"):
        grow_obs.main(["--checkpoint", str(run_dir / "last.pt"), "--config", str(SMOKE),
                       "--set", ahead])


def test_trace_records_every_state_of_evaluate_s_episodes(smoke_run, tmp_path, capsys):
    import json

    from leeps_drake.env import END_REASONS
    from training import trace
    out = tmp_path / "trace.json"
    trace.main(["--policy", str(smoke_run / "last.pt"), "--kind", "barrier", "--difficulty",
                "0.5", "--episodes", "2", "--num-envs", "2", "--out", str(out)])
    data = json.loads(out.read_text())
    assert len(data["episodes"]) == 2
    for e in data["episodes"]:
        rows = np.array(e["trace"], dtype=float)
        assert rows.shape[1] == len(data["columns"]) == len(trace.COLUMNS)
        assert e["ended"] in END_REASONS
        assert np.all(np.diff(rows[:, 0]) > 0)  # one row per control step, the end included
        assert any(what == "top" for *_, what in e["boxes"])  # the barrier stands out
    assert "of 2 succeeded" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="unknown terrain kind 'stairz'"):
        trace.main(["--policy", str(smoke_run / "last.pt"), "--kind", "stairz",
                    "--difficulty", "0.5"])


def test_promotion_sums_count_a_success_only_when_the_episode_ran_to_its_time_limit(tmp_path):
    """Episode records written before the present definition: a 'success' that ended by tilt
    does not count; records that do not match their .json are one clear error."""
    import json

    from training import promotion
    rows = [{"kind": "rough", "difficulty": 0.5, "success": True, "ended": "time_out"},
            {"kind": "rough", "difficulty": 0.5, "success": True, "ended": "tilt"},
            {"kind": "gap", "difficulty": 0.5, "success": False, "ended": "time_out"}]
    (tmp_path / "eval_t_g_episodes.jsonl").write_text("\n".join(json.dumps(r) for r in rows))
    results = [{"kind": "rough", "difficulty": 0.5, "episodes": 2, "success": 1.0},
               {"kind": "gap", "difficulty": 0.5, "episodes": 1, "success": 0.0}]
    (tmp_path / "eval_t_g.json").write_text(json.dumps({"results": results}))
    assert promotion.group_success(tmp_path, "t", "g") == (0.5, 2)
    results[1]["episodes"] = 2
    (tmp_path / "eval_t_g.json").write_text(json.dumps({"results": results}))
    with pytest.raises(ValueError, match="does not hold the episodes of eval_t_g.json"):
        promotion.group_success(tmp_path, "t", "g")


def test_promotion_check_runs_each_group_once_and_compares(smoke_run, tmp_path, monkeypatch):
    """The promotion suite on the smoke checkpoint (two one-episode groups): it writes what
    evaluate.py and training.gait write, skips groups already there, and the same policy under
    two tags is even in every group; a tag with no outputs is one clear error."""
    import json

    from training import promotion
    suite = [("flat", ["--kinds", "flat", "--difficulties", "0", "--episodes", "1"]),
             ("rough", ["--kinds", "rough", "--difficulties", "0.5", "--episodes", "1"])]
    gait = ["--kind", "flat", "--envs", "1", "--seconds", "1.0"]
    policy = smoke_run / "last.pt"
    for tag in ("a", "b"):
        promotion.run_suite(policy, tag, tmp_path, suite=suite, gait_args=gait, num_envs=1)
    for name in ("eval_a_flat.json", "eval_a_flat.md", "eval_a_flat_episodes.jsonl",
                 "eval_b_rough.json", "gait_a.json", "gait_a.md"):
        assert (tmp_path / name).is_file(), name
    assert "| flat | 0.00 | 1 |" in (tmp_path / "eval_a_flat.md").read_text()
    first = (tmp_path / "eval_a_rough.json").stat().st_mtime_ns
    promotion.run_suite(policy, "a", tmp_path, suite=suite, gait_args=gait, num_envs=1)
    assert (tmp_path / "eval_a_rough.json").stat().st_mtime_ns == first  # not run again
    table, ok = promotion.compare(tmp_path, "a", "b", suite=suite)
    assert ok and "| flat (1) |" in table and "m/s" in table
    assert "| 0 / 0 |" in table  # the same policy on the same episodes: none won or lost
    success = json.loads((tmp_path / "eval_a_flat.json").read_text())["results"][0]["success"]
    assert promotion.group_success(tmp_path, "a", "flat") == (success, 1)
    with pytest.raises(SystemExit, match="promotion.py: error: no eval_c_goal32.json"):
        promotion.main(["--tag", "c", "--against", "a", "--dir", str(tmp_path),
                        "--compare-only"])
    # Each file records its code; one of another iteration is not taken for this policy's.
    assert set(json.loads((tmp_path / "eval_a_flat.json").read_text())["code"]) == {
        "commit", "dirty", "paths", "digest"}
    stale = json.loads((tmp_path / "eval_a_flat.json").read_text())
    (tmp_path / "eval_c_flat.json").write_text(json.dumps({**stale, "iteration": 999}))
    with pytest.raises(SystemExit, match="eval_c_flat.json holds iteration 999, not the poli"):
        promotion.run_suite(policy, "c", tmp_path, suite=suite, gait_args=gait, num_envs=1)
    # Groups compared must have run alike: the same seed, and env code not known to differ.
    rough_b = tmp_path / "eval_b_rough.json"
    kept = rough_b.read_text()
    rough_b.write_text(json.dumps({**json.loads(kept), "seed": 7}))
    with pytest.raises(ValueError, match="group rough: a ran with seed 123, b with 7"):
        promotion.compare(tmp_path, "a", "b", suite=suite)
    rough_b.write_text(kept)
    monkeypatch.setattr(promotion, "same_code", lambda x, y: False)
    with pytest.raises(ValueError, match="group flat: a and b ran on other env code"):
        promotion.compare(tmp_path, "a", "b", suite=suite)
    table, ok = promotion.compare(tmp_path, "a", "b", suite=suite, allow_code_change=True)
    assert ok and "note: the groups flat, rough are not known" in table


@pytest.mark.parametrize("workers", [1, 2])
def test_resume_is_exact_with_the_drake_env(tmp_path, workers):
    """2 iterations, resume, 2 more give bitwise the networks and per-iteration rewards of 4
    straight: the envs' worlds, tiles, episode clocks, RNGs (and a chunked worker's action
    noise) come back from last.pt. Short episodes and a new tile each, so episodes end, tiles
    are remade and levels move within the 4 iterations."""
    import torch

    from training.checkpoint import load_checkpoint
    over = ("{env: {episode_length: 0.3, task_start: 0.1, curriculum: {tile_refresh_episodes: "
            "1}}, rollout: chunked}")
    args = ["--config", str(SMOKE), "--set", over, "--workers", str(workers)]
    train.main(args + ["--run-dir", str(tmp_path / "straight"), "--iterations", "4"])
    train.main(args + ["--run-dir", str(tmp_path / "split"), "--iterations", "2"])
    train.main(["--resume", str(tmp_path / "split"), "--iterations", "4"])
    a, b = (load_checkpoint(tmp_path / d / "last.pt", "teacher") for d in ("straight", "split"))
    for key, value in a["model"]["actor_critic"].items():
        assert torch.equal(value, b["model"]["actor_critic"][key]), key
    ra, rb = _rows(tmp_path / "straight"), _rows(tmp_path / "split")
    assert [r["mean_step_reward"] for r in ra] == [r["mean_step_reward"] for r in rb]
    assert float(ra[-1]["Episode/length_s"]) > 0  # episodes ended


@pytest.mark.parametrize("change, culprit", [
    ("{teacher: {policy: {actor_hidden: [16, 16]}}}", "networks that do not fit"),
    ("{env: {history_length: 5}}", "history"),
    (None, "not a leeps_drake teacher checkpoint"),  # a torn last.pt
])
def test_failed_resume_is_one_line_and_leaves_the_run_as_it_was(smoke_run, tmp_path, change,
                                                                   culprit):
    import shutil
    run_dir = tmp_path / "resumed"
    shutil.copytree(smoke_run, run_dir)
    if change is None:
        data = (run_dir / "last.pt").read_bytes()
        (run_dir / "last.pt").write_bytes(data[:len(data) // 2])
    before = {n: (run_dir / n).read_bytes() for n in ("config.yaml", "commands.txt", "last.pt")}
    args = ["--resume", str(run_dir)] + (["--set", change] if change else [])
    with pytest.raises(SystemExit) as e:
        train.main(args)
    msg = str(e.value)
    assert msg.startswith("train.py: error:") and culprit in msg and "\n" not in msg, msg
    assert {n: (run_dir / n).read_bytes() for n in before} == before


def test_chunked_workers_all_restart_when_one_refuses_its_state(tmp_path):
    """A state one worker refuses (another worker's env ids): the load raises, and every worker
    resets its envs at the next collect, the one that took its part too (episode clocks at one
    chunk's length, not two)."""
    from leeps_drake.config import load_config
    from training.train import TrainRunConfig, make_rollout_env
    from training.runner import OnPolicyRunner
    cfg = load_config(TrainRunConfig, SMOKE, "{workers: 2, rollout: chunked}")
    env = make_rollout_env(cfg)
    try:
        runner = OnPolicyRunner(env, cfg.teacher, tmp_path, config_text="")  # its networks
        weights = {"actor_critic": runner.actor_critic.state_dict()}
        if runner.adaptation is not None:
            weights["adaptation"] = runner.adaptation.state_dict()
        if runner.estimator is not None:
            weights["estimator"] = runner.estimator.state_dict()
        env.collect(weights, None, 0)
        state = env.state_dict()
        bad = dict(state["parts"][1], env=dict(state["parts"][1]["env"],
                                               env_ids=state["parts"][0]["env"]["env_ids"]))
        with pytest.raises(ValueError, match="env ids"):
            env.load_state_dict({"parts": [state["parts"][0], bad]})
        env.collect(weights, None, 1)
        T = cfg.teacher.ppo.num_steps_per_env * cfg.env.control_dt
        for part in env.state_dict()["parts"]:
            assert np.all(part["env"]["arrays"]["t"] <= T + 1e-9)
    finally:
        env.close()


def test_a_worker_that_dies_is_named_in_one_line():
    """Workers whose env cannot be built (here: an unknown terrain kind, past the learner's own
    checks): the first command to them is a RuntimeError naming the worker, not an EOFError."""
    import dataclasses
    import functools

    from leeps_drake.config import load_config
    from leeps_drake.vec_env import leeps_env_factory
    from training.train import TrainRunConfig, make_rollout_env
    cfg = load_config(TrainRunConfig, SMOKE, "{workers: 2, rollout: chunked}")
    broken = dataclasses.replace(cfg.env, curriculum=dataclasses.replace(
        cfg.env.curriculum, kinds=["lava"]))
    env = make_rollout_env(cfg, env_factory=functools.partial(leeps_env_factory, broken))
    try:
        with pytest.raises(RuntimeError, match=r"env worker process 0 exited \(exit code 1"):
            env.curriculum_state()
    finally:
        env.close()


@pytest.mark.parametrize("flag, value", [("--workers", "0"), ("--iterations", "-3")])
def test_bad_command_line_numbers_are_one_line_and_write_nothing(tmp_path, flag, value):
    with pytest.raises(SystemExit, match=f"train.py: error: {flag} must be an integer"):
        train.main(["--config", str(SMOKE), "--run-dir", str(tmp_path / "r"), flag, value])
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("args, culprit", [
    (["--kinds", "lava"], "unknown terrain kind(s) lava in --kinds"),
    (["--difficulties", "0,2"], "--difficulties must be"),
    (["--difficulties", "easy"], "--difficulties must be a comma list"),
    (["--episodes", "0"], "--episodes must be an integer >= 1"),
])
def test_evaluate_refuses_bad_arguments_in_one_line(smoke_run, args, culprit):
    with pytest.raises(SystemExit) as e:
        evaluate_mod.main(["--policy", str(smoke_run / "last.pt")] + args)
    assert str(e.value).startswith("evaluate.py: error:") and culprit in str(e.value)
    assert "\n" not in str(e.value)
