"""The env workers' malloc: chosen at spawn through LD_PRELOAD, bad choices refused."""
import multiprocessing as mp
import os
import sys
from pathlib import Path

import pytest

from leeps_drake import malloc

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
from training import train  # noqa: E402


def _maps_have_tcmalloc(q):
    with open("/proc/self/maps") as f:
        q.put("tcmalloc" in f.read())


def _child_has_tcmalloc(choice: str) -> bool:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_maps_have_tcmalloc, args=(q,))
    with malloc.spawning_with(choice):
        p.start()
    p.join(60)
    return q.get(timeout=5)


def test_unknown_malloc_is_an_error():
    with pytest.raises(ValueError,
                       match="unknown malloc 'jemalloc'; known: auto, tcmalloc, system"):
        malloc.check("jemalloc")


def test_tcmalloc_missing_is_an_error_and_auto_falls_back(monkeypatch, capsys):
    monkeypatch.setattr(malloc, "TCMALLOC_PATHS", ("/nonexistent/libtcmalloc_minimal.so.4",))
    monkeypatch.setattr(malloc, "_said_missing", False)
    with pytest.raises(FileNotFoundError, match="libtcmalloc-minimal4"):
        malloc.preload_for("tcmalloc")
    assert malloc.preload_for("auto") is None
    assert "system malloc" in capsys.readouterr().err  # said, not silent


def test_spawning_with_restores_the_environment(monkeypatch):
    monkeypatch.setenv("LD_PRELOAD", "/opt/mine/libmymalloc.so")
    with malloc.spawning_with("system"):
        assert "LD_PRELOAD" not in os.environ
    assert os.environ["LD_PRELOAD"] == "/opt/mine/libmymalloc.so"
    with malloc.spawning_with("auto"):  # a user's own preload passes on unchanged
        assert os.environ["LD_PRELOAD"] == "/opt/mine/libmymalloc.so"
    monkeypatch.delenv("LD_PRELOAD")
    with malloc.spawning_with("system"):
        assert "LD_PRELOAD" not in os.environ
    assert "LD_PRELOAD" not in os.environ


def test_system_child_runs_on_glibc(monkeypatch):
    monkeypatch.delenv("LD_PRELOAD", raising=False)
    assert not _child_has_tcmalloc("system")


@pytest.mark.skipif(malloc.find_tcmalloc() is None, reason="tcmalloc not installed")
def test_tcmalloc_child_runs_on_tcmalloc(monkeypatch):
    monkeypatch.delenv("LD_PRELOAD", raising=False)
    assert _child_has_tcmalloc("tcmalloc")
    assert _child_has_tcmalloc("auto")
    assert "LD_PRELOAD" not in os.environ


def test_train_config_refuses_an_unknown_malloc(tmp_path):
    with pytest.raises(SystemExit, match="unknown malloc 'fast'"):
        train.main(["--config", str(REPO / "training/configs/smoke.yaml"),
                    "--run-dir", str(tmp_path / "x"), "--set", "{malloc: fast}"])


def test_train_refuses_a_missing_tcmalloc_before_writing_the_run(tmp_path, monkeypatch):
    monkeypatch.setattr(malloc, "TCMALLOC_PATHS", ("/nonexistent/libtcmalloc_minimal.so.4",))
    with pytest.raises(SystemExit, match="libtcmalloc-minimal4"):
        train.main(["--config", str(REPO / "training/configs/smoke.yaml"),
                    "--run-dir", str(tmp_path / "x"), "--set", "{malloc: tcmalloc}"])
    assert not (tmp_path / "x").exists()
