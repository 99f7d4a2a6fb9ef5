"""tools/ship_heard_level.py: it ships v19 only from its rule's records, replacing the causal
record (kept), and refuses by name when a record is missing or says no."""

import importlib.util
import json

import pandas as pd
import pytest

from mw_lib import REPO_ROOT


def _tool(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO_ROOT / "tools" / f"{name}.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    return tool


@pytest.fixture
def causal_incumbent(monkeypatch):
    """The shipped record as the study found it: the causal tracker (kept under 'replaced')."""
    from mw_lib.music import neural

    shipped = neural.online_decoder()
    causal = {**shipped["replaced"], "rejected_lookback": shipped["rejected_lookback"]}
    monkeypatch.setattr(neural, "online_decoder", lambda folder=None: causal)
    return causal


def test_the_shipped_record_is_what_the_tool_writes(causal_incumbent, capsys):
    from mw_lib.music.heard_level import HeardLevelConfig
    from mw_lib.music.neural import CHECKPOINT_DIR

    tool = _tool("ship_heard_level")
    assert tool.main(["--dry-run"]) == 0
    rec = json.loads(capsys.readouterr().out)
    shipped = json.loads((CHECKPOINT_DIR / "online" / "decoder.json").read_text())
    assert rec["decoder"] == shipped["decoder"] == "heard"
    assert HeardLevelConfig(**rec["heard_level"]) == HeardLevelConfig(**shipped["heard_level"]) \
        == HeardLevelConfig()  # v19: no phase share (v20's field defaults to None)
    assert all(rec["checks"].values()) and rec["checks"] == shipped["checks"]
    study = pd.read_csv(tool.STUDY).set_index("decoder")
    assert rec["validation_f"] == pytest.approx(study.loc["heard level (v19)", "validation_f_4sets"])
    assert rec["replaced"]["decoder"] == "causal" and "rejected_lookback" not in rec["replaced"]
    assert rec["rejected_lookback"] == causal_incumbent["rejected_lookback"]
    assert "validation" in rec["chosen_by"] and "test" not in rec["chosen_by"]


def test_a_gain_under_the_margin_or_a_missing_table_does_not_ship(causal_incumbent, monkeypatch, tmp_path):
    tool = _tool("ship_heard_level")
    study = pd.read_csv(tool.STUDY)
    small = study.copy()
    heard = small.decoder == "heard level (v19)"
    small.loc[heard, "validation_f_4sets"] = small.loc[~heard, "validation_f_4sets"].iloc[0] + 0.005
    small.to_csv(tmp_path / "study.csv", index=False)
    monkeypatch.setattr(tool, "STUDY", tmp_path / "study.csv")
    with pytest.raises(SystemExit, match="does not ship: four-set validation F gain >= 0.01"):
        tool.main(["--dry-run"])
    monkeypatch.setattr(tool, "STUDY", REPO_ROOT / "results/tables/no_such_study.csv")
    with pytest.raises(SystemExit, match="no_such_study.csv is missing"):
        tool.main(["--dry-run"])


def test_it_refuses_a_record_that_is_not_the_causal_incumbent():
    # The shipped record already names the heard level: shipping again is refused by name.
    with pytest.raises(SystemExit, match="is 'heard', not 'causal'"):
        _tool("ship_heard_level").main(["--dry-run"])


def test_the_candidate_folder_is_the_shipped_one_naming_the_heard_level(tmp_path):
    from mw_lib.music.neural import online_tracker

    tool = _tool("ship_heard_level")
    assert tool.main(["--candidate-folder", str(tmp_path / "online")]) == 0
    tr = online_tracker(22050, folder=tmp_path / "online")
    assert tr._heard is not None
    tr._heard.close()
    with pytest.raises(SystemExit, match="under results/"):
        tool.main(["--candidate-folder", str(REPO_ROOT / "results/checkpoints/beat_tracker/online")])


def test_the_causal_gates_tool_does_not_overwrite_a_heard_record():
    with pytest.raises(SystemExit, match="heard level"):
        _tool("online_decoder_gates").main(["--ship"])

