"""The dance's level by expected coverage (`mw_lib.music.dance_level`) on hand-built levels."""

import math

import numpy as np
import pytest

from mw_lib.errors import CheckpointError
from mw_lib.music import dance_level

FMIN = 1.75  # tempo.DANCE_FMIN_HZ
WINDOW = dance_level.coverage_window(20.0)


def _grid(bpm, seconds=20.0, phase_s=0.0):
    return np.arange(phase_s, seconds, 60.0 / bpm)


# 220 BPM (3.67 Hz, fold 1) and every other beat of it, 110 BPM (1.83 Hz, fold 1): the fast
# level's steps land on every slow beat, the slow level's on half the fast ones. 150 BPM (2.5 Hz)
# stands in a 3:2 relation to 220 (neither covers the other).
FAST, SLOW, THIRD = _grid(220.0), _grid(220.0)[::2], _grid(150.0)


def test_window_is_five_seconds_in_to_two_before_the_end_or_the_whole_file():
    assert WINDOW == (5.0, 18.0)
    assert dance_level.coverage_window(6.0) == (0.0, 6.0)


def test_coverage_matrix_by_hand():
    cover = dance_level.coverage_matrix([FAST, SLOW, THIRD], FMIN, WINDOW)
    np.testing.assert_array_equal(cover, [[1, 1, 0], [0, 1, 0], [0, 0, 1]])


def test_a_slow_level_folded_up_covers_its_double():
    # 60 BPM folds by 2 into 2 Hz, so its steps land on every beat of 120 BPM.
    cover = dance_level.coverage_matrix([_grid(60.0), _grid(120.0)], FMIN, WINDOW)
    assert cover[0, 1] == 1.0


def test_an_off_beat_level_does_not_cover():
    period = 60.0 / 110.0
    cover = dance_level.coverage_matrix([SLOW, _grid(110.0, phase_s=period / 2)], FMIN, WINDOW)
    np.testing.assert_array_equal(cover, [[1, 0], [0, 1]])


def test_pick_moves_only_by_more_than_delta():
    levels, probs = [FAST, SLOW], np.array([0.4, 0.6])
    # expected coverage: FAST 0.4 + 0.6 = 1.0, SLOW 0.6; the chooser picks SLOW.
    assert dance_level.dance_pick(levels, probs, math.inf, FMIN, WINDOW) == 1
    assert dance_level.dance_pick(levels, probs, 0.0, FMIN, WINDOW) == 0
    assert dance_level.dance_pick(levels, probs, 0.39, FMIN, WINDOW) == 0
    assert dance_level.dance_pick(levels, probs, 0.41, FMIN, WINDOW) == 1


def test_pick_never_moves_to_a_level_that_covers_no_more():
    # 3:2 levels: each covers only itself, so the chooser's pick is kept at any delta.
    assert dance_level.dance_pick([FAST, THIRD], np.array([0.45, 0.55]), 0.0, FMIN, WINDOW) == 1


def test_pick_rejects_mismatched_probabilities():
    with pytest.raises(ValueError, match="2 probabilities for 3 levels"):
        dance_level.dance_pick([FAST, SLOW, THIRD], np.array([0.5, 0.5]), 0.0, FMIN, WINDOW)


def test_record_round_trip_and_bad_records(tmp_path):
    assert dance_level.load_delta(tmp_path) == math.inf  # no record: the chooser's pick
    dance_level.save(tmp_path, 0.1, {"chosen_on": "test"})
    assert dance_level.load_delta(tmp_path) == 0.1
    dance_level.save(tmp_path, math.inf, {})
    assert dance_level.load_delta(tmp_path) == math.inf
    (tmp_path / dance_level.FILE).write_text('{"delta": -1}')
    with pytest.raises(CheckpointError, match="delta must be null or a number >= 0"):
        dance_level.load_delta(tmp_path)
    (tmp_path / dance_level.FILE).write_text("not json")
    with pytest.raises(CheckpointError, match="not a dance-level record"):
        dance_level.load_delta(tmp_path)


def test_offline_decoder_steps_to_the_dance_pick_and_keeps_the_choosers_without_one(monkeypatch):
    from mw_lib.music.beat_hmm import HMMConfig
    from mw_lib.music.neural import offline_decode
    from tests.test_meter import chooser_preferring, flat_features, hornpipe_activation

    act, _ = hornpipe_activation(period=74)
    act2 = np.stack([act, np.zeros_like(act)], axis=1)
    feats, slow = flat_features(act.size), chooser_preferring("log2_ratio", -1.0)
    free, _ = offline_decode(act2, feats, HMMConfig())
    picked, levels = offline_decode(act2, feats, HMMConfig(), slow)
    same, _ = offline_decode(act2, feats, HMMConfig(), slow, dance_delta=math.inf)
    np.testing.assert_array_equal(picked, same)
    assert next(lv for lv in levels if lv["chosen"])["ratio"] == 0.5
    seen = {}

    def pick_free_level(beat_lists, probs, delta, fmin_hz, window_s, tol_s=dance_level.TOL_S):
        seen.update(delta=delta, fmin=fmin_hz, window=window_s, n=len(beat_lists))
        np.testing.assert_allclose(probs.sum(), 1.0)
        return [lv["ratio"] for lv in levels].index(1.0)

    monkeypatch.setattr(dance_level, "dance_pick", pick_free_level)
    danced, moved = offline_decode(act2, feats, HMMConfig(), slow, dance_delta=0.05)
    np.testing.assert_array_equal(danced, free)
    assert next(lv for lv in moved if lv["chosen"])["ratio"] == 1.0
    assert seen == {"delta": 0.05, "fmin": FMIN, "window": dance_level.coverage_window(act.size / 100),
                    "n": len(levels)}


def test_shipped_dance_level_is_v13_and_records_what_chose_it():
    from mw_lib.music.neural import CHECKPOINT_DIR

    delta = dance_level.load_delta(CHECKPOINT_DIR / "offline")
    assert delta in dance_level.DELTA_GRID and math.isfinite(delta)
    import json

    rec = json.loads((CHECKPOINT_DIR / "offline" / dance_level.FILE).read_text())["record"]
    assert "validation" in rec["chosen_on"] and "test" not in rec["chosen_on"]
    assert rec["validation_share"] >= rec["validation_share_incumbent"] + 0.01
