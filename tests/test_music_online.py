"""The online tracker: accuracy after the warm-up, causality, cost."""

import numpy as np
import pytest

from mw_lib.music import OnlineBeatTracker, track_online
from mw_lib.music.evaluate import score_beats
from mw_lib.music.synth import synthesize_track


@pytest.mark.parametrize("bpm", [60.0, 89.6, 120.0, 150.0, 181.8, 200.0])
def test_online_f_measure_after_warmup(bpm):
    audio, sr, truth = synthesize_track(bpm, 20.0, seed=11, style="house")
    tracker = track_online(audio, sr, block_s=0.02)
    assert abs(tracker.tempo_bpm / bpm - 1) < 0.01
    assert score_beats(truth, tracker.announced_beats)["f_measure"] > 0.9  # mir_eval trims 5 s


def test_online_phase_at_beats_after_warmup():
    audio, sr, truth = synthesize_track(120.0, 15.0, seed=2)
    tracker = track_online(audio, sr)
    late = truth[truth > 6.0]
    err = np.angle(np.exp(1j * (np.array([tracker.phase_at(t) for t in late]) - 1.5 * np.pi)))
    assert np.max(np.abs(err)) < 2 * np.pi * 0.07 / 0.5  # within 70 ms of a beat


def test_online_cannot_see_the_future():
    audio, sr, _ = synthesize_track(110.0, 14.0, seed=5)
    cut = int(9.0 * sr)
    poisoned = audio.copy()
    poisoned[cut:] = np.random.default_rng(0).standard_normal(audio.size - cut) * 0.9
    a, b = OnlineBeatTracker(sr), OnlineBeatTracker(sr)
    block = int(0.03 * sr)
    answers_a, answers_b = [], []
    for start in range(0, audio.size, block):
        a.push(audio[start:start + block], start / sr)
        b.push(poisoned[start:start + block], start / sr)
    times = np.arange(3.5, 9.0, 0.05)
    answers_a = [a.phase_at(t) for t in times]
    answers_b = [b.phase_at(t) for t in times]
    np.testing.assert_array_equal(answers_a, answers_b)
    beats_a = [t for t in a.announced_beats if t <= 9.0]
    beats_b = [t for t in b.announced_beats if t <= 9.0]
    assert beats_a == beats_b and len(beats_a) > 5
    # ... while after the cut the answers may differ.
    assert a.estimates[-1] != b.estimates[-1]


def test_online_accepts_stereo_blocks_and_timestamps_with_an_offset():
    audio, sr, truth = synthesize_track(100.0, 12.0, seed=8, sr=16000)
    tracker = OnlineBeatTracker(sr)
    t0 = 1000.0  # e.g. a wall-clock origin
    block = int(0.05 * sr)
    for start in range(0, audio.size, block):
        chunk = audio[start:start + block]
        tracker.push(np.stack([chunk, chunk], axis=1), t0 + start / sr)
    assert abs(tracker.tempo_bpm - 100.0) < 1.0
    assert score_beats(truth, np.array(tracker.announced_beats) - t0)["f_measure"] > 0.9


def test_online_cost_per_block_is_small():
    audio, sr, _ = synthesize_track(120.0, 10.0, seed=1)
    tracker = track_online(audio, sr, block_s=0.02)
    assert np.median(tracker.block_costs_s) < 0.005  # 20 ms blocks, far faster than real time
