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
