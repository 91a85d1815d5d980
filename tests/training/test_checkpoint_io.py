"""Atomic checkpoint writes, kind checks, numpy/config round trips."""
import dataclasses

import numpy as np
import pytest
import torch

from training.checkpoint import dataclass_from_dict, load_checkpoint, save_checkpoint
from training.train_config import TeacherTrainConfig


def test_round_trip_with_numpy_and_rng_like_values(tmp_path):
    path = tmp_path / "ck" / "last.pt"
    rng = np.random.default_rng(0)
    payload = {"kind": "teacher", "model": {"w": torch.ones(2)}, "iteration": 7,
               "state": {"a": np.arange(3.0), "rng": rng.bit_generator.state,
                         "py": (3, tuple(range(5)), None), "s": np.float64(2.5)}}
    save_checkpoint(path, payload)
    assert [p.name for p in path.parent.iterdir()] == ["last.pt"]  # no temp file left
    loaded = load_checkpoint(path, "teacher")
    assert loaded["iteration"] == 7 and torch.equal(loaded["model"]["w"], torch.ones(2))
    np.testing.assert_array_equal(loaded["state"]["a"], np.arange(3.0))
    assert loaded["state"]["rng"] == rng.bit_generator.state  # 128-bit ints survive
    assert loaded["state"]["py"] == (3, (0, 1, 2, 3, 4), None) and loaded["state"]["s"] == 2.5


def test_failed_write_keeps_the_previous_checkpoint(tmp_path):
    path = tmp_path / "last.pt"
    save_checkpoint(path, {"kind": "teacher", "iteration": 1})
    with pytest.raises(Exception):
        save_checkpoint(path, {"kind": "teacher", "iteration": 2, "bad": lambda: None})
    assert load_checkpoint(path, "teacher")["iteration"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["last.pt"]


def test_wrong_kind_and_corrupt_files_raise_one_line_value_errors(tmp_path):
    student = tmp_path / "student.pt"
    save_checkpoint(student, {"kind": "student"})
    with pytest.raises(ValueError, match=r"is not a leeps_drake teacher checkpoint \(it holds "
                                         r"a 'student'") as e:
        load_checkpoint(student, "teacher")
    assert "\n" not in str(e.value)
    torn = tmp_path / "torn.pt"
    torn.write_bytes(student.read_bytes()[:100])
    with pytest.raises(ValueError, match="is not a leeps_drake teacher checkpoint"):
        load_checkpoint(torn, "teacher")
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(ValueError, match="no 'leeps_drake' format stamp"):
        load_checkpoint(foreign, "teacher")
    with pytest.raises(ValueError, match="kind"):
        save_checkpoint(tmp_path / "x.pt", {"kind": "policy"})


def test_config_yaml_round_trip_with_drake_typed_yaml():
    from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
    cfg = TeacherTrainConfig()
    cfg.policy.apex_encoder.enabled = False
    cfg.policy.scan_encoder.output_activation = "identity"
    text = yaml_dump_typed(cfg)
    assert yaml_load_typed(schema=TeacherTrainConfig, data=text) == cfg
    with pytest.raises(RuntimeError, match="polcy"):
        yaml_load_typed(schema=TeacherTrainConfig, data="polcy: {}")


def test_config_dict_round_trip():
    cfg = TeacherTrainConfig()
    cfg.policy.scan_encoder.enabled = False
    cfg.ppo.roa.reg_coef_schedule = [0.0, 1.0, 10.0, 20.0]
    assert dataclass_from_dict(TeacherTrainConfig, dataclasses.asdict(cfg)) == cfg
    with pytest.raises(ValueError, match="unknown TeacherTrainConfig fields"):
        dataclass_from_dict(TeacherTrainConfig, {"polcy": {}})
