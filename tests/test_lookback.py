"""The look-back online decoder (`mw_lib.music.lookback`): beats of a known activation, beats
committed before their time, causality against a centred (non-causal) activation, the delay, and
its configuration errors."""

import numpy as np
import pytest

from mw_lib.music.beat_hmm import HMMConfig
from mw_lib.music.lookback import LookbackConfig, LookbackDecoder, PassCache, lookback_track
from mw_lib.music.neural import filter_track

PERIOD, FIRST = 50, 7  # 120 BPM at 100 fps


def periodic(lo, hi):
    """Activation (beat, downbeat) of frames lo..hi-1: peaks every PERIOD frames from FIRST."""
    k = np.arange(lo, hi)
    beat = np.where((k - FIRST) % PERIOD == 0, 0.9, 0.02)
    return np.stack([beat, np.zeros_like(beat)], axis=1)


def test_known_activation_decodes_to_its_beats_each_committed_before_its_time():
    n = 1500
    dec = LookbackDecoder(periodic, HMMConfig(), LookbackConfig(delay_frames=30))
    committed_at = {}
    for t in range(n):
        for b in dec.push(np.zeros(64, np.float32)):
            committed_at[b] = dec.heard
    beats = np.array(sorted(committed_at))
    late = beats[beats > 500]
    # On the peaks, every one, where the causal filter on the same activation puts them (the
    # HMM's most likely position trails a peak by a frame; the beat offset corrects it).
    assert np.all(np.abs((late - FIRST + 1) % PERIOD - 1) <= 1)
    assert np.array_equal(np.diff(late), np.full(late.size - 1, PERIOD))
    causal = np.round(filter_track(periodic(0, n)[:, 0], HMMConfig())["beats"] * 100)
    assert set(late[late < n - 50]) <= set(causal.astype(int))
    # Predicted: a beat at frame b was committed when n <= b frames had been heard, i.e. before
    # its own frame was heard.
    assert all(b >= heard for b, heard in committed_at.items())
    assert dec.fed == n - 30


def test_a_different_future_changes_nothing_committed_before_it():
    rng = np.random.default_rng(3)
    feats = rng.normal(size=(1200, 64)).astype(np.float32)
    feats[::50, 0] += 6.0  # a periodic accent the centred activation sees

    class Centred:
        """A non-causal activation: a centred moving average of feature 0 (sees +-5 frames)."""

        @staticmethod
        def activations(x):
            a = np.convolve(x[:, 0], np.ones(11) / 11, mode="same")
            p = 1 / (1 + np.exp(-(a - 0.5)))
            return np.stack([p, np.zeros_like(p)], axis=1)

    def commits(f):
        dec, out = LookbackDecoder(Centred, HMMConfig(), LookbackConfig(delay_frames=20)), []
        for row in f:
            out += [(dec.heard, b) for b in dec.push(row)]
        return out

    poisoned = feats.copy()
    poisoned[900:] = rng.normal(size=(300, 64))
    a, b = commits(feats), commits(poisoned)
    assert [c for c in a if c[0] < 900] == [c for c in b if c[0] < 900]
    assert a != b  # the poison did reach later commits


def test_pass_cache_and_model_paths_agree():
    class Model:
        calls = 0

        def activations(self, x):
            Model.calls += 1
            lo = int(x[0, 0])  # features carry their frame index
            return periodic(lo, lo + x.shape[0])

    feats = np.repeat(np.arange(800, dtype=np.float32)[:, None], 64, axis=1)
    direct = lookback_track(feats, Model(), HMMConfig(), LookbackConfig(delay_frames=10))
    cache = PassCache(Model(), feats)
    for d in (10, 10):
        cached = lookback_track(feats, cache, HMMConfig(), LookbackConfig(delay_frames=d))
    assert np.array_equal(direct["beats"], cached["beats"]) and direct["beats"].size > 5
    assert Model.calls == 2 * 80  # one pass per 10 frames; the second cached run made none


@pytest.mark.parametrize("kwargs", [{"every_frames": 0}, {"delay_frames": -1},
                                    {"buffer_frames": 30, "delay_frames": 30}])
def test_bad_configurations_say_what_is_wrong(kwargs):
    with pytest.raises(ValueError, match="LookbackConfig needs"):
        LookbackConfig(**kwargs)


def test_streaming_tracker_announces_the_decoders_beats_once_heard():
    from mw_lib.music.activation import spectral_frames
    from mw_lib.music.neural import OnlineLookbackTracker, hmm_config, load_model
    from mw_lib.music.online import track_online
    from mw_lib.music.synth import synthesize_track

    audio, sr, truth = synthesize_track(120.0, 12.0, seed=2)
    model, hmm = load_model("offline"), hmm_config("offline")
    offline = lookback_track(spectral_frames(audio, sr), model, hmm)["beats"]
    tr = track_online(audio, sr, block_s=0.02, tracker_class=OnlineLookbackTracker)
    ann = np.asarray(tr.announced_beats)
    # The same beats as the whole-input decoder (the streamed frames are the same frames), up
    # to the last one predicted but not yet heard.
    assert ann.size >= offline.size - 1 and np.allclose(ann, offline[:ann.size])
    assert np.all(ann <= tr.heard_s)
    late = ann[ann > 4.0]
    assert np.max(np.min(np.abs(late[:, None] - truth[None, :]), axis=1)) < 0.03
    assert abs(tr.tempo_bpm - 120.0) < 2.0
    with pytest.raises(Exception, match="centred"):
        OnlineLookbackTracker(sr, model=load_model("online"))


def _copy_shipped(tmp_path):
    """The shipped beat-tracker folders copied into tmp_path (to edit decoder.json there)."""
    import shutil

    from mw_lib.music.neural import CHECKPOINT_DIR

    for v in ("offline", "online"):
        shutil.copytree(CHECKPOINT_DIR / v, tmp_path / v)
    return tmp_path / "online"


def test_the_shipped_online_tracker_is_the_decoder_its_record_names(tmp_path):
    import json

    from mw_lib.errors import CheckpointError
    from mw_lib.music.lookback import DECODER_FILE
    from mw_lib.music.neural import (CHECKPOINT_DIR, OnlineLookbackTracker, OnlineNeuralTracker,
                                     lookback_record, lookback_tracker, online_decoder, online_tracker)

    # The shipped record: the causal tracker with v19's heard level; the causal record it replaced
    # and the look-back decoder the gates rejected are kept in it.
    rec = online_decoder()
    assert rec is not None and rec["decoder"] == "heard"
    assert rec["replaced"]["decoder"] == "causal"
    assert rec["replaced"]["gates"]["passes"] == {"look-back decoder": False, "causal TCN": True}
    tr = online_tracker(22050)
    assert type(tr) is OnlineNeuralTracker and tr._heard is not None
    tr._heard.close()
    lb = lookback_record()
    assert lb is rec["rejected_lookback"] or lb == rec["rejected_lookback"]
    for key in ("validation_f", "chosen_by", "git_commit", "low_confidence", "beat_offset_s"):
        assert key in lb
    assert "validation" in lb["chosen_by"] and "test" not in lb["chosen_by"]
    tr = lookback_tracker(22050)
    assert isinstance(tr, OnlineLookbackTracker)
    assert tr.hmm.beat_offset_s == lb["beat_offset_s"]
    assert tr.lookback == LookbackConfig(**lb["lookback"])
    assert tr._level is not None and tr.low_confidence_threshold == lb["low_confidence"]
    assert not tr.model.cfg.causal
    # A record that names the look-back decoder makes it the online tracker.
    online = _copy_shipped(tmp_path)
    (online / DECODER_FILE).write_text(json.dumps(lb))
    assert type(online_tracker(22050, folder=online)) is OnlineLookbackTracker
    # Without a record: the causal tracker, and no look-back decoder; a broken record: an error
    # naming the file.
    (online / DECODER_FILE).unlink()
    assert type(online_tracker(22050, folder=online)) is OnlineNeuralTracker
    with pytest.raises(CheckpointError, match="records no look-back decoder"):
        lookback_tracker(22050, folder=online)
    (online / DECODER_FILE).write_text(json.dumps({"decoder": "oracle"}))
    with pytest.raises(CheckpointError, match="unknown online decoder 'oracle'"):
        online_tracker(22050, folder=online)
    (online / DECODER_FILE).write_text(json.dumps({"decoder": "lookback", "model": "offline"}))
    with pytest.raises(CheckpointError, match="lacks hmm_of"):
        online_tracker(22050, folder=online)
    (online / DECODER_FILE).write_text(json.dumps({"decoder": "causal", "rejected_lookback": {"model": "offline"}}))
    with pytest.raises(CheckpointError, match="rejected_lookback.*lacks hmm_of"):
        online_tracker(22050, folder=online)
    (online / DECODER_FILE).write_text("{")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        online_tracker(22050, folder=online)
    assert (CHECKPOINT_DIR / "online" / DECODER_FILE).exists()  # the shipped one untouched


@pytest.mark.parametrize("flags", [{}, {"lookback": True}], ids=["shipped", "lookback"])
def test_online_tracker_ignores_the_future(flags):
    """Causality of the whole streaming tracker (the shipped one and the look-back decoder):
    audio after t changes nothing announced or estimated up to t."""
    from mw_lib.music.neural import track_online_neural
    from mw_lib.music.synth import synthesize_track

    audio, sr, _ = synthesize_track(110.0, 14.0, seed=5, style="house")
    cut = int(9.0 * sr)
    poisoned = audio.copy()
    poisoned[cut:] = np.random.default_rng(0).normal(scale=0.5, size=audio.size - cut)
    a, b = track_online_neural(audio, sr, **flags), track_online_neural(poisoned, sr, **flags)
    t_cut = cut / sr
    ea = [(e.heard_s, e.tempo_bpm, e.beat_ref_s) for e in a.estimates if e.heard_s <= t_cut]
    eb = [(e.heard_s, e.tempo_bpm, e.beat_ref_s) for e in b.estimates if e.heard_s <= t_cut]
    assert len(ea) > 20 and ea == eb
    assert [t for t in a.announced_beats if t <= t_cut] == [t for t in b.announced_beats if t <= t_cut]


def test_shipped_online_tracker_relocks_after_a_phase_jump_and_a_tempo_step():
    """Half a beat cut out of the music, and a 120 -> 140 BPM step, at 15 s: locked before, and
    a run of 4 true beats each hit within 70 ms starts within 4 s (8 beats) of the change."""
    from mw_lib.music.evaluate import OURS_ONLINE, recovery_table

    rows = recovery_table(trackers=(OURS_ONLINE,)).set_index("perturbation")
    assert rows["locked_before"].all()
    assert rows.loc["phase jump", "relock_s"] < 4.0
    assert rows.loc["tempo step", "relock_s"] < 4.0


def test_held_share_counts_true_beats_hit_after_the_change():
    """evaluate.held_share (the gates' lock-held measure) by hand: beats from change + 5 s on, 70 ms."""
    from mw_lib.music import evaluate as gates

    truth = np.arange(0.0, 30.0, 0.5)  # 20.0 ... 29.5 count: 20 beats after 15 + 5 s
    est = truth.copy()
    est[(truth >= 20.0) & (truth < 25.0)] += 0.1  # 10 of them missed by 100 ms
    assert gates.held_share(truth, est, 15.0) == pytest.approx(0.5)
    assert gates.held_share(truth, est[truth < 20.0], 15.0) == pytest.approx(0.0)
    assert gates.held_share(truth, np.array([]), 15.0) == 0.0
    assert np.isnan(gates.held_share(truth, est, 40.0))
