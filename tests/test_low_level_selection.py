"""The rule that chooses a shipped low-level policy among candidates (validation data only)."""

import json

from mw_lib.training import low_level_selection as sel


def _row(name, falls, dev, rdev):
    return {"candidate": name, "falls_total": falls, "val_freq_max_abs_deviation_hz": dev,
            "randomized_deviation_abs_median_hz": rdev}


def test_choose_fewest_falls_then_deviation():
    rows = [_row("a", 2, 0.01, 0.01), _row("b", 0, 0.04, 0.05), _row("c", 0, 0.02, 0.09)]
    assert sel.choose(rows)["candidate"] == "c"
    rows = [_row("a", 1, 0.001, 0.001), _row("b", 1, 0.03, 0.01), _row("c", 1, 0.03, 0.02)]
    assert sel.choose(rows)["candidate"] == "a"
    # Deviations equal to 0.1 mHz tie: the randomized median decides.
    rows = [_row("a", 0, 0.03001, 0.02), _row("b", 0, 0.03002, 0.01)]
    assert sel.choose(rows)["candidate"] == "b"


def test_ship_candidate_records_the_selection(tmp_path):
    src, dest = tmp_path / "run", tmp_path / "shipped"
    src.mkdir()
    (src / "policy.json").write_text(json.dumps({"seed": 1}))
    (src / "policy.zip").write_bytes(b"zip")
    dest.mkdir()
    (dest / "stale.txt").write_text("old")
    selection = {"chosen": "new", "rows": [{"candidate": "new", "chosen": True}]}
    sel.ship_candidate(src, dest, selection, "results/tables/x.md")
    assert not (dest / "stale.txt").exists() and (dest / "policy.zip").read_bytes() == b"zip"
    record = json.loads((dest / "policy.json").read_text())["shipped_selection"]
    assert record["chosen"] == "new" and record["table"] == "results/tables/x.md"
    assert "validation" in record["data"] and "test" in record["data"]


def _select(tmp_path, *args):
    from mw_lib import cli

    return cli.main(["select-low", "--grf", "sim", "--table", str(tmp_path / "t"), "--json", *args])


def test_select_low_refuses_bad_candidates_and_sets(tmp_path, capsys):
    good = tmp_path / "good"
    good.mkdir()
    (good / "policy.zip").write_bytes(b"zip")
    for args, needle in [
        (["--candidate", "nofolder"], "expected NAME=FOLDER"),
        (["--candidate", f"a={tmp_path / 'missing'}"], "has no policy.zip"),
        (["--candidate", f"a={good}", "--candidate", f"a={good}"], "given twice"),
        (["--candidate", f"a={good}", "--sets", "train", "moon"], "not randomization sets"),
        (["--candidate", f"a={good}", "--episodes", "0"], "at least 1"),
    ]:
        assert _select(tmp_path, *args) == 3
        assert needle in capsys.readouterr().err
    # Nothing was scored, so no table was written.
    assert not (tmp_path / "t.md").exists()


def test_a_probe_is_named_by_the_flags_that_change_its_recipe():
    from mw_lib.training.low_level_selection import recipe_changes

    cmd = ("python -m mw_lib train-low --out runs/x --total-steps 8000000 --seed 2 --n-threads 1 "
           "--torch-threads 1 --no-progress-bar --prior-max-stroke-m 0.32 --freq-sampling log"
           "  # then ship checkpoints/step_000004000000")
    assert recipe_changes({"command": cmd}) == "--prior-max-stroke-m 0.32 --freq-sampling log"
    assert recipe_changes({"command": "python -m mw_lib train-low --out runs/y --seed 3"}) == ""
    assert recipe_changes({"command": "python -m mw_lib train-low --out r --total-steps 3000000"}) \
        == "--total-steps 3000000"
    assert recipe_changes({"command": "python -m mw_lib.train --out r --n-envs 128"}) == "--n-envs 128"


def test_the_validation_frequencies_reach_the_scorer_the_table_and_the_record(tmp_path, monkeypatch):
    from mw_lib.training.low_level import VALIDATION_FREQS_HZ, VALIDATION_FREQS_SLOW_BAND_HZ

    seen = []

    def fake_score(folder, grf, episodes, seconds, sets, freqs_hz=None):
        seen.append(freqs_hz)
        return {"folder": folder, "falls_total": 0, "val_freq_max_abs_deviation_hz": 0.01,
                "randomized_deviation_abs_median_hz": 0.02}

    monkeypatch.setattr(sel, "score_candidate", fake_score)
    slow = sel.validation_freq_sets()["slow-band"]
    assert slow == VALIDATION_FREQS_SLOW_BAND_HZ and 1.4 in slow and 1.5 not in slow
    res = sel.compare_candidates({"a": "x"}, "sim", tmp_path / "t.md", freqs_hz=slow, progress=False)
    assert seen == [slow] and res["validation_freqs_hz"] == list(slow)
    assert "[1.25, 1.4, 1.6, 1.75" in (tmp_path / "t.md").read_text()
    assert sel.compare_candidates({"a": "x"}, "sim", progress=False)["validation_freqs_hz"] \
        == list(VALIDATION_FREQS_HZ)
    src = tmp_path / "run"
    src.mkdir()
    (src / "policy.json").write_text(json.dumps({"seed": 1}))
    sel.ship_candidate(src, tmp_path / "shipped", res, "t.md")
    record = json.loads((tmp_path / "shipped" / "policy.json").read_text())["shipped_selection"]
    assert record["validation_freqs_hz"] == list(slow)


def test_kept_scores_are_read_not_rescored_and_only_under_the_same_protocol(tmp_path, monkeypatch):
    scored = []

    def fake_score(folder, grf, episodes, seconds, sets, freqs_hz=None):
        scored.append(folder)
        falls = {"x": 3, "y": 1, "z": 0}[folder]
        return {"folder": folder, "falls_total": falls, "val_freq_max_abs_deviation_hz": 0.01,
                "randomized_deviation_abs_median_hz": 0.02}

    monkeypatch.setattr(sel, "score_candidate", fake_score)
    keep = tmp_path / "scores"
    first = sel.compare_candidates({"a": "x", "b y": "y"}, "predicted", scores_dir=keep, progress=False)
    assert scored == ["x", "y"] and first["chosen"] == "b y" and len(list(keep.glob("*.json"))) == 2
    # Later: one more candidate; the two kept rows are read, and the choice spans all three.
    res = sel.compare_candidates({"a": "x", "b y": "y", "c": "z"}, "predicted", tmp_path / "t.md",
                                 scores_dir=keep, progress=False)
    assert scored == ["x", "y", "z"] and res["chosen"] == "c"
    assert [r["candidate"] for r in res["rows"]] == ["a", "b y", "c"]
    # Another protocol (fewer episodes) or another folder under a kept name is scored afresh.
    sel.compare_candidates({"a": "x"}, "predicted", episodes=5, scores_dir=keep, progress=False)
    sel.compare_candidates({"a": "z"}, "predicted", scores_dir=keep, progress=False)
    assert scored == ["x", "y", "z", "x", "z"]
