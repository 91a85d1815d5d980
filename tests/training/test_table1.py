"""training/table1.py: the sweep stops after `patience` misses in a row and reports the hardest
difficulty that reached the threshold with its critical dimension; the command writes its JSON
and refuses bad input in one line."""
import json
from pathlib import Path

import pytest

from training import table1, train

SMOKE = Path(__file__).resolve().parents[2] / "training" / "configs" / "smoke.yaml"


def fake(successes):
    calls = []

    def run(kind, d):
        calls.append(d)  # the swept values themselves: 0.3, not 0.30000000000000004
        return {"kind": kind, "difficulty": d, "success": successes(d)}
    return run, calls


def test_the_sweep_keeps_the_hardest_pass_and_stops_after_patience_misses():
    table = {0.0: 1.0, 0.1: 0.8, 0.2: 0.4, 0.3: 0.6, 0.4: 0.2, 0.5: 0.1, 0.6: 0.9}
    run, calls = fake(table.__getitem__)
    r = table1.sweep(run, "barrier", 0.1, 0.5, 2)
    assert r["hardest"] == pytest.approx(0.3) and calls == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
    assert r["dimension"] == "31.0 cm"  # 0.10 + (0.80 - 0.10) * 0.3
    assert len(r["cells"]) == 6


def test_a_kind_failed_at_every_difficulty_has_no_hardest_and_ends_early():
    run, calls = fake(lambda d: 0.0)
    r = table1.sweep(run, "gap", 0.25, 0.5, 2)
    assert r["hardest"] is None and r["dimension"] is None and calls == [0.0, 0.25]


def test_a_step_that_does_not_divide_one_still_ends_at_one():
    run, calls = fake(lambda d: 1.0)
    r = table1.sweep(run, "stepping_stones", 0.3, 0.5, 2)
    assert calls == [0.0, 0.3, 0.6, 0.9, 1.0] and r["hardest"] == 1.0
    assert r["dimension"] == "18.0 x 25.0 cm"  # the hardest stones, as the paper writes 20 x 20
    assert table1.dimension("rock_jumbles", 0.7) == "22.5 cm"  # 0.05 + 0.25 * 0.7, not 22


def test_the_command_writes_its_table_and_refuses_bad_input(tmp_path, capsys):
    smoke_run = tmp_path / "smoke"  # a two-iteration teacher: any policy will do
    train.main(["--config", str(SMOKE), "--run-dir", str(smoke_run)])
    out = tmp_path / "table1.json"
    table1.main(["--policy", str(smoke_run / "last.pt"), "--kinds", "barrier", "--step", "1",
                 "--episodes", "1", "--num-envs", "1", "--out", str(out)])
    saved = json.loads(out.read_text())
    assert [r["kind"] for r in saved["rows"]] == ["barrier"]
    assert 1 <= len(saved["rows"][0]["cells"]) <= 2 and saved["paper"]["barrier"] == "75 cm"
    assert "| barrier |" in capsys.readouterr().out
    for bad, culprit in ((["--kinds", "stairs"], "non-parkour kind"),
                         (["--kinds", "gap,gap"], "twice"), (["--step", "0.001"], "--step"),
                         (["--threshold", "2"], "--threshold"),
                         (["--out", str(tmp_path / "no" / "t.json")], "folder does not exist")):
        with pytest.raises(SystemExit, match=culprit):
            table1.main(["--policy", str(smoke_run / "last.pt"), *bad])
    with pytest.raises(SystemExit, match="does not exist"):
        table1.main(["--policy", str(tmp_path / "none.pt")])
