"""train_student.py: DAgger on the Drake env with depth frames runs, logs, checkpoints, resumes
exactly, and refuses bad input with one line."""
import csv
import sys
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from training import train, train_student  # noqa: E402
from training.checkpoint import load_checkpoint  # noqa: E402
from training.dagger import load_student  # noqa: E402

SMOKE = REPO / "training" / "configs" / "smoke.yaml"
STUDENT_SMOKE = REPO / "training" / "configs" / "student_smoke.yaml"
# Short episodes, so that episodes end and tiles are remade within a few windows.
SHORT = "{env: {episode_length: 0.1, task_start: 0.05, curriculum: {tile_refresh_episodes: 1}}}"


def _rows(run_dir: Path):
    with open(run_dir / "progress.csv") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def teacher_ckpt(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("runs") / "teacher"
    train.main(["--config", str(SMOKE), "--run-dir", str(run_dir)])
    return run_dir / "last.pt"


@pytest.fixture(scope="module")
def student_run(teacher_ckpt, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("runs") / "student"
    train_student.main(["--teacher", str(teacher_ckpt), "--config", str(STUDENT_SMOKE),
                        "--run-dir", str(run_dir)])
    return run_dir


def test_student_run_writes_its_files_and_a_loadable_student(student_run):
    for name in ("config.yaml", "commands.txt", "progress.csv", "last.pt", "teacher.pt",
                 "learning_curves.png"):
        assert (student_run / name).is_file(), name
    rows = _rows(student_run)
    assert [int(r["iteration"]) for r in rows] == [0, 1, 2]
    assert float(rows[-1]["samples"]) == 3 * 2 * 4
    assert all(float(r["Loss/action"]) > 0 for r in rows)
    student, payload = load_student(student_run / "last.pt")
    assert payload["iteration"] == 3
    assert "depth" in student.input_groups and "scan" not in student.input_groups
    # The resolved config names the env in full, depth frames on.
    text = (student_run / "config.yaml").read_text()
    assert "depth_enabled: true" in text and "num_envs: 2" in text


def test_dagger_lowers_the_action_loss_on_one_env_state(teacher_ckpt, tmp_path):
    """More windows from the same start: the student's error against the teacher falls (the
    learning signal reaches the student's weights through the whole pipeline)."""
    run_dir = tmp_path / "longer"
    train_student.main(["--teacher", str(teacher_ckpt), "--config", str(STUDENT_SMOKE),
                        "--run-dir", str(run_dir), "--iterations", "25",
                        "--set", "{dagger: {learning_rate: 0.003}, env: {num_envs: 2}}"])
    loss = [float(r["Loss/action"]) for r in _rows(run_dir)]
    assert sum(loss[-5:]) < 0.5 * sum(loss[:5]), loss


@pytest.mark.parametrize("workers", [1, 2])
def test_resume_is_exact(teacher_ckpt, tmp_path, workers):
    """3 windows straight = 1, resume, 2 more: the student's weights and every logged loss,
    bitwise (env state, raw obs, GRU state and optimizer come back from last.pt), with the envs
    in this process or on lockstep workers."""
    short = SHORT.replace("env: {", f"env: {{num_envs: {2 * workers}, ")  # every kind an env
    args = ["--teacher", str(teacher_ckpt), "--config", str(STUDENT_SMOKE), "--set", short,
            "--workers", str(workers)]
    train_student.main(args + ["--run-dir", str(tmp_path / "straight")])
    train_student.main(args + ["--run-dir", str(tmp_path / "split"), "--iterations", "1"])
    train_student.main(["--resume", str(tmp_path / "split"), "--iterations", "3"])
    a, b = (load_checkpoint(tmp_path / d / "last.pt", "student") for d in ("straight", "split"))
    for key, value in a["model"]["student"].items():
        assert torch.equal(value, b["model"]["student"][key]), key
    ra, rb = _rows(tmp_path / "straight"), _rows(tmp_path / "split")
    assert [r["Loss/action"] for r in ra] == [r["Loss/action"] for r in rb]
    assert float(ra[-1]["Episode/length_s"]) > 0  # episodes ended


@pytest.mark.parametrize("argv, message", [
    (["--config", str(STUDENT_SMOKE)], "no teacher"),
    (["--config", "/nonexistent.yaml"], "config file /nonexistent.yaml does not exist"),
    (["--teacher", "/nonexistent.pt"], "does not exist"),
    (["--teacher", "TEACHER", "--set", "{dagger: {window: 3}}"], "window"),
    (["--teacher", "TEACHER", "--set", "{env: {depth_enabled: false}}"], "depth_enabled"),
    (["--teacher", "TEACHER", "--set", "{depth: {image_width: 80}}"], "image_width"),
    (["--teacher", "TEACHER", "--set", "{env: {history_length: 5}}"], "history"),
])
def test_bad_input_is_one_clear_error(teacher_ckpt, tmp_path, argv, message):
    argv = [str(teacher_ckpt) if a == "TEACHER" else a for a in argv]
    with pytest.raises(SystemExit) as e:
        train_student.main(argv + ["--run-dir", str(tmp_path / "run")])
    msg = str(e.value)
    assert msg.startswith("train_student.py: error:") and message in msg and "\n" not in msg, msg
    assert not (tmp_path / "run").exists()


def test_a_student_checkpoint_is_not_a_teacher_to_distil(student_run, tmp_path):
    with pytest.raises(SystemExit, match="not a leeps_drake teacher checkpoint"):
        train_student.main(["--teacher", str(student_run / "last.pt"),
                            "--run-dir", str(tmp_path / "run")])


def _student_paths(ck, steps: int, depth_phase: int):
    """After each control step, the base position and the depth frame the student sees: in a
    Drake diagram (PolicySystem on the RgbdSensor, plant with sampled output ports), and in
    the env on the same tile without randomization, at latency 0 after one zero-action step,
    its step clock started at depth_phase (its frames fall due on that clock)."""
    import dataclasses

    import numpy as np
    from pydrake.systems.analysis import Simulator

    from leeps_drake.config import TerrainConfig
    from leeps_drake.env import LeepsEnv
    from leeps_drake.observations import PROPRIO_SIZE
    from leeps_drake.scene import build_scene
    ec = ck.env_config
    cur = dataclasses.replace(ec.curriculum, kinds=["flat"], eval_difficulty=0.0)
    still = dataclasses.replace(ec.randomization, added_mass=[0.0, 0.0],
                                motor_strength=[1.0, 1.0], friction=[1.0, 1.0],
                                latency_steps=[0, 0], xy_noise=0.0, yaw_noise=0.0,
                                joint_noise=0.0, camera_pitch_noise=0.0)
    env = LeepsEnv(dataclasses.replace(ec, num_envs=1, randomization=still, curriculum=cur))
    obs = env.reset()
    env._steps[:] = depth_phase
    student, hidden = ck.student, ck.student.initial_hidden(1)
    env_path, env_depth = [], []
    for k in range(steps):
        if k == 0:
            a = np.zeros((1, 12))  # as the diagram's first step
        else:
            norm = ck.normalizer.normalize({g: obs[g] for g in student.input_groups})
            with torch.no_grad():
                a, hidden = student({g: torch.as_tensor(x) for g, x in norm.items()}, hidden)
            a = a.numpy()
        obs, *_ = env.step(a)
        env_path.append(env.q_full[0, 4:7].copy())
        env_depth.append(obs["depth"][0].copy())
    scene = build_scene(dataclasses.replace(ec.scene, terrain=TerrainConfig(kind="flat")),
                        tile=env.tiles[0], policy=ck)
    sim = Simulator(scene.diagram)
    ctx = sim.get_mutable_context()
    scene.set_start(ctx)
    sim.Initialize()
    pc = scene.plant.GetMyContextFromRoot(ctx)
    policy = scene.diagram.GetSubsystemByName("policy")
    start = 12 + ec.history_length * PROPRIO_SIZE + 2 + student.initial_hidden(1).numel()
    frame = ec.depth.out_height * ec.depth.out_width
    path, depth = [], []
    for k in range(steps):
        sim.AdvanceTo(ec.control_dt * (k + 1))
        path.append(scene.plant.GetPositions(pc)[4:7].copy())
        x = policy.GetMyContextFromRoot(ctx).get_discrete_state(0).get_value()
        depth.append(x[start:start + frame].copy())  # the oldest buffered frame: what it saw
    return (np.array(path), np.array(depth)), (np.array(env_path), np.array(env_depth))


def test_student_system_matches_the_env(student_run):
    """The student in a Drake diagram (its depth camera an RgbdSensor) sees the frames it saw
    in the training env and moves the robot as there, on the same tile: after the first frame
    (the diagram's is of the state after its zero-action step, the env's of the reset state),
    its frames are of the states the env renders; an env clock one step off renders frames of
    other states."""
    import numpy as np

    from leeps_drake.systems.policy import load_policy_checkpoint
    ck = load_policy_checkpoint(student_run / "last.pt", students=True)
    assert ck.kind == "student" and ck.teacher is None
    d = ck.env_config.depth
    every = int(round(1.0 / (d.update_rate * ck.env_config.control_dt)))
    steps, settled = 4 * every, (d.latency_frames + 1) * every  # frames of shared states
    (path, depth), (env_path, env_depth) = _student_paths(ck, steps, depth_phase=0)
    assert np.abs(path - env_path).max() < 2e-3

    def differing(a, b):  # pixels off by over 1 cm (normalized depth: 1 = 2 m), per frame
        return (np.abs(a[settled:] - b[settled:]) > 0.005).sum(axis=1)
    # (a pixel or two on an edge the 0.2 mm apart poses see otherwise)
    assert differing(depth, env_depth).max() <= 5, differing(depth, env_depth)
    _, (_, env_off) = _student_paths(ck, steps, depth_phase=1)
    assert differing(depth, env_off).min() > 50, differing(depth, env_off)


def test_student_system_counts_env_steps_past_the_episode_length(student_run):
    """Its frame clock is not the episode clock, which stops at the episode length: past it,
    frames still fall due once per frame period, not at every step."""
    import dataclasses

    from pydrake.systems.analysis import Simulator

    from leeps_drake.config import TerrainConfig
    from leeps_drake.observations import PROPRIO_SIZE
    from leeps_drake.scene import build_scene
    from leeps_drake.systems.policy import load_policy_checkpoint
    ck = load_policy_checkpoint(student_run / "last.pt", students=True)
    ec = dataclasses.replace(ck.env_config, episode_length=0.1, task_start=0.05)
    scene = build_scene(dataclasses.replace(ec.scene, terrain=TerrainConfig(kind="flat")),
                        policy=dataclasses.replace(ck, env_config=ec))
    sim = Simulator(scene.diagram)
    scene.set_start(sim.get_mutable_context())
    sim.Initialize()
    at = 12 + ec.history_length * PROPRIO_SIZE + 1
    policy = scene.diagram.GetSubsystemByName("policy")
    frame = ec.depth.out_height * ec.depth.out_width
    frames = []
    for k in range(20):
        sim.AdvanceTo(ec.control_dt * (k + 1))
        x = policy.GetMyContextFromRoot(sim.get_context()).get_discrete_state(0).get_value()
        frames.append(x[-frame:].copy())  # the newest frame
    assert x[at - 1] == ec.episode_length and x[at] == 20  # (env step 1 at the first update)
    changes = sum(not (a == b).all() for a, b in zip(frames, frames[1:]))
    assert changes <= 4, changes  # at env steps 5, 10, 15, 20


def test_simulate_runs_a_student_checkpoint(student_run):
    from leeps_drake import simulate
    out = simulate.run(simulate.parse_args(["--policy", str(student_run / "last.pt"),
                                            "--duration", "0.5", "--terrain", "barrier"]))
    assert out["final_base"][2] > 0.1


def test_evaluate_reports_a_student_s_success_rate(student_run, tmp_path, capsys):
    import json

    from training import evaluate
    out = tmp_path / "eval.json"
    evaluate.main(["--policy", str(student_run / "last.pt"), "--kinds", "flat",
                   "--difficulties", "0", "--episodes", "2", "--num-envs", "2",
                   "--set", "{episode_length: 0.2, task_start: 0.1}", "--out", str(out)])
    result = json.loads(out.read_text())["results"][0]
    assert result["episodes"] == 2 and 0.0 <= result["success"] <= 1.0
    assert "| flat | 0.00 | 2 |" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="a student acts deterministically"):
        evaluate.main(["--policy", str(student_run / "last.pt"), "--stochastic"])
    with pytest.raises(SystemExit, match="the env gives 'depth' not at all values"):
        evaluate.main(["--policy", str(student_run / "last.pt"), "--set",
                       "{depth_enabled: false}"])


def test_resume_merges_changes_over_the_run_s_config(student_run, tmp_path):
    """--set and --config on resume change only what they name (the env stays the run's), and
    a new learning rate reaches the optimizer, whose saved state would restore the old one."""
    import shutil

    from leeps_drake.config import load_config
    from training.dagger_runner import StudentRunConfig
    run_dir = tmp_path / "resumed"
    shutil.copytree(student_run, run_dir)
    over = tmp_path / "over.yaml"
    over.write_text("save_every: 2\n")
    train_student.main(["--resume", str(run_dir), "--iterations", "4", "--config", str(over),
                        "--set", "{dagger: {learning_rate: 0.0005}}"])
    cfg = load_config(StudentRunConfig, run_dir / "config.yaml")
    assert cfg.save_every == 2 and cfg.dagger.learning_rate == 0.0005
    assert cfg.env.num_envs == 2 and cfg.env.depth_enabled  # the run's, not EnvConfig's
    state = load_checkpoint(run_dir / "last.pt", "student")["optimizer"]["optimizer"]
    assert all(g["lr"] == 0.0005 for g in state["param_groups"])


def test_resume_on_another_env_layout_restarts_the_episodes(student_run, tmp_path, capsys):
    import shutil
    run_dir = tmp_path / "resumed"
    shutil.copytree(student_run, run_dir)
    train_student.main(["--resume", str(run_dir), "--iterations", "4",
                        "--set", "{env: {robots_per_world: 1}}"])
    assert "the episodes in" in capsys.readouterr().out
    assert [int(r["iteration"]) for r in _rows(run_dir)] == [0, 1, 2, 3]


def test_promotion_compares_a_student_with_its_teacher_episode_by_episode(
        student_run, teacher_ckpt, tmp_path, capsys):
    from training import promotion
    suite = [("flat", ["--kinds", "flat", "--difficulties", "0", "--episodes", "2",
                       "--set", "{episode_length: 0.2, task_start: 0.1}"])]
    gait = ["--kind", "flat", "--envs", "1", "--seconds", "0.6"]
    promotion.run_suite(student_run / "last.pt", "s", tmp_path / "student", suite=suite,
                        gait_args=gait, num_envs=2)
    promotion.run_suite(teacher_ckpt, "t", tmp_path / "teacher", suite=suite, gait_args=gait,
                        num_envs=2)
    table, _ = promotion.compare(tmp_path / "student", "s", "t", suite=suite,
                                 against_dir=tmp_path / "teacher")
    row = next(line for line in table.splitlines() if line.startswith("| flat (1)"))
    assert row.count("|") == 5 and row.split("|")[4].strip() != "--"  # episodes paired
    # The same episodes: depth frames draw from a stream of their own (the camera pitch), so
    # the student's env deals the teacher's tiles, dynamics and starts.
    import json
    records = [[json.loads(x) for x in (tmp_path / d / f"eval_{t}_flat_episodes.jsonl")
                .read_text().splitlines()] for d, t in (("student", "s"), ("teacher", "t"))]
    for a, b in zip(*records):
        assert [a[f] for f in promotion.EPISODE_DRAWS] == [b[f] for f in promotion.EPISODE_DRAWS]
    bad = tmp_path / "teacher" / "eval_t_flat_episodes.jsonl"
    bad.write_text("".join(json.dumps({**r, "friction": r["friction"] + 0.1}) + "\n"
                           for r in records[1]))
    assert promotion.paired_episodes(tmp_path / "student", "s", "t", "flat",
                                     tmp_path / "teacher") is None  # other draws: not paired
    gait_row = next(line for line in table.splitlines() if line.startswith("| gait"))
    assert "mirror error --" in gait_row.split("|")[2]  # the student's: no mirror


def test_a_resume_keeps_its_own_teacher(student_run, teacher_ckpt):
    with pytest.raises(SystemExit, match="--teacher has no effect on --resume"):
        train_student.main(["--resume", str(student_run), "--teacher", str(teacher_ckpt)])
