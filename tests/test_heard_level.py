"""v19's emulation (`mw_lib.music.heard_level`): what the offline decisions may read, how a
decision is read against the filter's tempo, and what a decision does to the filter."""

import numpy as np
import pytest

from mw_lib.music.beat_hmm import HMMConfig
from mw_lib.music.envelope import FPS
from mw_lib.music.heard_level import (HeardLevelConfig, filter_track_heard, heard_frames, level_ratio,
                                      offline_decisions)


def _clicks(n_frames: int, period: int, start: int = 0) -> np.ndarray:
    act = np.full(n_frames, 0.02)
    act[start::period] = 0.95
    return act


class _ClickModel:
    """A stand-in for the offline model: the activation is the features' first column."""

    def activations(self, features):
        a = np.asarray(features[:, 0], float)
        return np.stack([a, np.full_like(a, 0.1)], axis=1)


def test_heard_frames_counts_windows_heard_by_hand():
    # Frame k is centred at k / 100 s and heard 32 ms later.
    assert heard_frames(0.0) == 0
    assert heard_frames(0.032) == 1
    assert heard_frames(1.0) == 97  # frames 0..96: 0.96 + 0.032 <= 1.0 < 0.97 + 0.032


def test_level_ratio_by_hand():
    assert level_ratio(120.0, 60.0, 0.08) == 2.0
    assert level_ratio(100.0, 100.0, 0.08) == 1.0
    assert level_ratio(95.0, 140.0, 0.08) == pytest.approx(2 / 3)
    assert level_ratio(130.0, 100.0, 0.08) is None  # 1.3: neither 1 nor 3/2 within 8 %


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="HeardLevelConfig"):
        HeardLevelConfig(history_s=3.0)


def test_decisions_are_causal_and_read_the_tempo():
    n = 20 * FPS
    feats = np.zeros((n, 4), np.float32)
    feats[:, 0] = _clicks(n, 50)  # 120 BPM
    cfg = HeardLevelConfig()
    dec = offline_decisions(feats, _ClickModel(), HMMConfig(), None, cfg)
    assert [d["apply_frame"] for d in dec] == [850, 1250, 1650]
    assert all(d["bpm"] == pytest.approx(120.0, rel=0.02) for d in dec)
    assert dec[0]["heard_frames"] == heard_frames(6.0)
    # Poison everything after the first decode's audio: its decision does not move.
    poisoned = feats.copy()
    poisoned[dec[0]["heard_frames"]:, 0] = _clicks(n - dec[0]["heard_frames"], 37)
    first = offline_decisions(poisoned, _ClickModel(), HMMConfig(), None, cfg)[0]
    assert first == dec[0]


def test_a_decision_moves_the_filter_to_its_level_and_holds_it():
    from mw_lib.music.neural import hmm_config, load_meter

    n = 20 * FPS
    act = _clicks(n, 50)  # the filter locks at 120 BPM
    feats = np.zeros((n, 64), np.float32)
    hmm, chooser = hmm_config("online"), load_meter("online")
    # The offline tracker says 60 BPM (every other click), from 8.5 s on.
    dec = [{"apply_frame": 850, "bpm": 60.0, "last_beat_frame": 800, "heard_frames": 597}]
    out = filter_track_heard(act, hmm, chooser, np.full(n, 0.1), feats, dec)
    assert out["moves"] == [(850, 0.5)]
    beats = out["beats"]
    before, after = np.diff(beats[beats < 8.0]), np.diff(beats[beats > 10.0])
    assert np.median(before) == pytest.approx(0.5, abs=0.02)
    assert np.median(after) == pytest.approx(1.0, abs=0.02)
    # On the clicks: every later beat is on a click (the grid the decision named).
    frames = np.round((beats[beats > 10.0] - hmm.beat_offset_s) * FPS).astype(int)
    assert np.all(frames % 50 <= 1)
    # A decision at the filter's own level moves nothing.
    same = filter_track_heard(act, hmm, chooser, np.full(n, 0.1), feats,
                              [{**dec[0], "bpm": 121.0}])
    assert same["moves"] == []


def test_v20_moves_the_phase_at_the_filters_own_level_only_past_its_share():
    from mw_lib.music.neural import hmm_config, load_meter

    n = 20 * FPS
    act = _clicks(n, 50)  # the filter locks at 120 BPM on the clicks (frames 0, 50, ...)
    feats = np.zeros((n, 64), np.float32)
    hmm, chooser = hmm_config("online"), load_meter("online")
    off = {"apply_frame": 850, "bpm": 120.0, "last_beat_frame": 825, "heard_frames": 597}  # half a beat off
    args = (act, hmm, chooser, np.full(n, 0.1), feats)
    assert filter_track_heard(*args, [off])["moves"] == []  # v19: the level is held, the phase kept
    out = filter_track_heard(*args, [off], phase_share=0.25)
    assert out["moves"] == [(850, 1.0)]
    first = out["beats"][out["beats"] > 8.5][0]
    frame = int(round((first - hmm.beat_offset_s) * FPS))
    assert abs(frame % 50 - 25) <= 2  # the next beat is on the offline grid, between two clicks
    # In phase within the share (5 of 50 frames off), or at another tempo within the band: no phase move.
    near = {**off, "last_beat_frame": 805}
    assert filter_track_heard(*args, [near], phase_share=0.25)["moves"] == []
    with pytest.raises(ValueError, match="phase_share"):
        HeardLevelConfig(phase_share=0.5)


def test_the_stream_gives_the_emulation_beats_and_moves():
    """`OnlineNeuralTracker(heard=...)` (the decode in a worker thread, each decision awaited at
    its frame) announces the beats `filter_track_heard` computes from the whole signal's frames."""
    from mw_lib.music import evaluate as ev
    from mw_lib.music.activation import spectral_frames
    from mw_lib.music.neural import hmm_config, load_meter, load_model, track_online_neural

    audio, sr, _, _ = ev.perturbed_tracks(bpm=96.0, step_bpm=112.0, style="pop", seed=205)["tempo step"]
    cfg = HeardLevelConfig()
    tr = track_online_neural(audio, sr, causal=True, heard=cfg)
    feats = spectral_frames(audio, sr)
    act = load_model("online").activations(feats)
    dec = offline_decisions(feats, load_model("offline"), hmm_config("offline"), load_meter("offline"), cfg)
    em = filter_track_heard(act[:, 0], hmm_config("online"), load_meter("online"), act[:, 1], feats, dec)
    assert np.allclose(tr.announced_beats, em["beats"], atol=1e-9)
    assert [(m["t_s"], m["ratio"]) for m in tr.level_moves if m["t_s"] >= cfg.first_s + cfg.latency_s] == \
        [(round(f / FPS, 3), round(r, 4)) for f, r in em["moves"]]
    assert [d["bpm"] for d in tr._heard.decisions] == [d["bpm"] for d in dec]
    # Each block's wait for a late decode is recorded apart, within the block's cost.
    waits = np.asarray(tr.block_waits_s)
    assert waits.size == len(tr.block_costs_s) and (waits >= 0).all()
    assert (waits <= np.asarray(tr.block_costs_s) + 1e-9).all()
    assert waits.sum() == pytest.approx(tr._heard.wait_s)


def test_a_record_naming_the_heard_level_makes_it_the_online_tracker(tmp_path):
    import json
    import shutil

    from mw_lib.errors import CheckpointError
    from mw_lib.music.lookback import DECODER_FILE
    from mw_lib.music.neural import CHECKPOINT_DIR, OnlineNeuralTracker, online_tracker

    online = tmp_path / "online"
    shutil.copytree(CHECKPOINT_DIR / "online", online)
    rec = json.loads((online / DECODER_FILE).read_text())
    (online / DECODER_FILE).write_text(json.dumps({**rec, "decoder": "heard",
                                                   "heard_level": {"latency_s": 3.0}}))
    tr = online_tracker(22050, folder=online)
    assert type(tr) is OnlineNeuralTracker and tr._heard.cfg == HeardLevelConfig(latency_s=3.0)
    tr._heard.close()
    assert OnlineNeuralTracker(22050)._heard is None  # the causal tracker alone ('ours-causal')
    (online / DECODER_FILE).write_text(json.dumps({"decoder": "heard", "heard_level": {"band": 0.5}}))
    with pytest.raises(CheckpointError, match="bad heard_level record"):
        online_tracker(22050, folder=online)
    (online / DECODER_FILE).write_text(json.dumps({"decoder": "heard"}))
    with pytest.raises(CheckpointError, match="lacks its heard_level"):
        online_tracker(22050, folder=online)
