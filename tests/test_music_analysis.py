"""Offline analysis: tempo, beats, phase, smoothed beat train, tempo folding, the beats command."""

import json
import subprocess
import sys

import mir_eval
import numpy as np
import pytest
import soundfile as sf

from mw_lib.errors import TempoError
from mw_lib.music import FPS, analyze, beat_phase, smoothed_beat_train, tempo_to_step_freq
from mw_lib.music.synth import synthesize_track

CLEAN_TEMPOS = [60.0, 75.0, 89.6, 105.0, 120.0, 140.0, 160.0, 181.8, 200.0]


def f_measure(reference, estimated):
    return mir_eval.beat.f_measure(mir_eval.beat.trim_beats(np.asarray(reference)),
                                   mir_eval.beat.trim_beats(np.asarray(estimated)))


# Up to recipe v5 the neural tracker took the slowest synthetic house stand-in (kick on every
# beat, hats on every off-beat) at double tempo, where the classic tracker's dance prior found 60
# BPM; v5's metrical-level chooser (mw_lib.music.meter) fixed the 75-BPM one and recipe v6 (with
# its chooser) the 60-BPM one. Tempos the shipped tracker is known to double go here (xfail).
# The offline v8 ensemble (shipped 2026-12-24, chosen on validation) doubles the 60-BPM one again:
# a regression on the stand-ins, reported in README and docs/beat_tracking.md; strict, so a
# tracker that fixes it makes this test fail until the entry is removed. v9's level chooser
# (shipped offline 2026-12-24, chosen on validation) takes it at its true tempo again: none is
# doubled now (the test below is then skipped as an empty parameter set).
DOUBLED = ()


@pytest.mark.parametrize("bpm", [b if b not in DOUBLED else pytest.param(
    b, marks=pytest.mark.xfail(strict=True, reason="neural tracker doubles the slowest house stand-ins"))
    for b in CLEAN_TEMPOS])
def test_offline_tempo_and_beats_on_clean_standins(bpm):
    audio, sr, truth = synthesize_track(bpm, 20.0, seed=int(bpm), style="house")
    feats = analyze(audio, sr)
    ratio = feats.tempo_bpm / bpm
    for octave in (0.5, 2.0, 1 / 3, 3.0):
        assert abs(ratio / octave - 1) > 0.02, (
            f"octave error at {bpm} BPM: estimated {feats.tempo_bpm:.2f} BPM = {ratio:.2f} x truth")
    assert abs(ratio - 1) < 0.01, f"tempo {feats.tempo_bpm:.2f} BPM is off {bpm} BPM by more than 1 %"
    assert f_measure(truth, feats.beat_times) > 0.95


@pytest.mark.parametrize("style", ["hiphop", "jazz", "waltz", "breakbeat"])
def test_offline_other_styles_with_swing_and_drift(style):
    audio, sr, truth = synthesize_track(110.0, 20.0, seed=7, style=style, swing=1 / 6, drift=0.01,
                                        noise=0.05)
    feats = analyze(audio, sr)
    assert f_measure(truth, feats.beat_times) > 0.9


def test_stereo_and_any_sample_rate_give_the_same_tempo():
    audio, sr, truth = synthesize_track(128.0, 12.0, seed=3, sr=44100)
    stereo = np.stack([audio, 0.5 * audio], axis=1)
    a = analyze(stereo, sr)
    b = analyze(audio[::2], 22050)
    c = analyze(np.interp(np.arange(0, audio.size, 44100 / 16000), np.arange(audio.size), audio), 16000)
    for feats in (a, b, c):
        assert abs(feats.tempo_bpm / 128.0 - 1) < 0.01
        assert f_measure(truth, feats.beat_times) > 0.95


def test_features_are_100_fps_and_aligned():
    audio, sr, _ = synthesize_track(120.0, 6.0, seed=1)
    feats = analyze(audio, sr)
    n = feats.times.size
    assert abs(n - 6.0 * FPS) <= 1
    np.testing.assert_allclose(np.diff(feats.times), 1.0 / FPS)
    for arr in (feats.envelope, feats.beat_train_smoothed, feats.phase, feats.tempo_curve_bpm):
        assert arr.shape == (n,)
    frame = feats.to_frame()
    assert list(frame.columns)[:2] == ["time_s", "envelope"] and len(frame) == n


def test_theta_is_three_half_pi_at_beats_and_linear_between():
    beats = np.array([0.3, 0.8, 1.3, 1.9, 2.4])
    np.testing.assert_allclose(beat_phase(beats, beats), 1.5 * np.pi, atol=1e-9)
    t = np.linspace(0.8, 1.3, 11)[:-1]  # one inter-beat interval
    theta = np.unwrap(beat_phase(beats, t))
    np.testing.assert_allclose(np.diff(theta), 2 * np.pi / 10, atol=1e-9)
    theta_all = beat_phase(beats, np.linspace(0, 3, 301))
    assert theta_all.min() >= 0 and theta_all.max() < 2 * np.pi


def test_feature_phase_hits_three_half_pi_on_every_beat_frame():
    audio, sr, _ = synthesize_track(100.0, 8.0, seed=4)
    feats = analyze(audio, sr)
    np.testing.assert_allclose(beat_phase(feats.beat_times, feats.beat_times), 1.5 * np.pi, atol=1e-9)
    idx = np.round(feats.beat_times * FPS).astype(int)
    idx = idx[idx < feats.times.size]
    # On the frame nearest a beat the phase is within half a frame of 3 pi / 2.
    err = np.angle(np.exp(1j * (feats.phase[idx] - 1.5 * np.pi)))
    assert np.max(np.abs(err)) <= 2 * np.pi * 0.5 / (0.6 * FPS) + 1e-9


def test_smoothed_beat_train_peaks_at_beats():
    beats = np.array([0.5, 1.0, 1.5, 2.03, 2.5])
    train = smoothed_beat_train(beats, 300)
    peaks = [i for i in range(1, 299) if train[i] > train[i - 1] and train[i] >= train[i + 1]]
    assert peaks == list(np.round(beats * FPS).astype(int))
    np.testing.assert_allclose(train[peaks], 1.0, atol=1e-6)


@pytest.mark.parametrize("tempo, freq, fold", [
    (120.0, 2.0, 1.0), (60.0, 1.0, 1.0), (240.0, 4.0, 1.0), (30.0, 1.0, 2.0), (45.0, 1.5, 2.0),
    (300.0, 2.5, 0.5), (181.8, 181.8 / 60, 1.0), (500.0, 500 / 240, 0.25), (20.0, 4 / 3, 4.0)])
def test_tempo_to_step_freq_folds_by_powers_of_two(tempo, freq, fold):
    f, k = tempo_to_step_freq(tempo)
    assert f == pytest.approx(freq) and k == fold
    assert 1.0 <= f <= 4.0 and f == pytest.approx(tempo / 60 * k)


@pytest.mark.parametrize("tempo", [0.0, -10.0, float("nan"), float("inf"), "fast"])
def test_tempo_to_step_freq_rejects_unfoldable_tempos(tempo):
    with pytest.raises(TempoError, match="tempo"):
        tempo_to_step_freq(tempo)


def test_tempo_to_step_freq_rejects_a_range_narrower_than_an_octave():
    with pytest.raises(TempoError, match="range"):
        tempo_to_step_freq(120.0, fmin=1.5, fmax=2.5)


def test_beats_command_json(tmp_path):
    audio, sr, truth = synthesize_track(120.0, 12.0, seed=5)
    path = tmp_path / "track.wav"
    sf.write(path, audio, sr)
    for online in (False, True):
        cmd = [sys.executable, "-m", "mw_lib", "beats", str(path), "--json"] + (["--online"] if online else [])
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        result = json.loads(out.stdout)
        assert result["online"] is online
        assert abs(result["tempo_bpm"] - 120.0) < 1.2
        assert f_measure(truth, result["beats"]) > 0.9


def test_beats_command_reports_a_missing_file(tmp_path):
    out = subprocess.run([sys.executable, "-m", "mw_lib", "beats", str(tmp_path / "none.wav"), "--json"],
                         capture_output=True, text=True)
    assert out.returncode != 0 and out.stdout == ""
    assert "not found" in out.stderr and "none.wav" in out.stderr


@pytest.mark.parametrize("bpm", DOUBLED)
def test_slow_standins_keep_the_true_tempo_among_the_candidates_and_every_beat(bpm):
    """Where the neural tracker doubles the tempo, the true tempo is still a candidate it weighed,
    every true beat is found (recall 1: the extra beats are the off-beats), and the classic
    tracker is there for comparison."""
    audio, sr, truth = synthesize_track(bpm, 20.0, seed=int(bpm), style="house")
    feats = analyze(audio, sr)
    assert any(abs(c["bpm"] / bpm - 1) < 0.03 for c in feats.meta["tempo_candidates"])
    ref = mir_eval.beat.trim_beats(truth)
    est = mir_eval.beat.trim_beats(feats.beat_times)
    hits = [np.min(np.abs(est - b)) <= 0.07 for b in ref]
    assert np.mean(hits) == 1.0
    classic = analyze(audio, sr, tracker="classic")
    assert classic.tempo_bpm == pytest.approx(bpm, rel=0.01)


def test_rhythm_irregular_beats_tool_measures_a_short_bar_by_hand():
    """tools/rhythm_irregular_beats.irregularity: 0 on a grid; a bar half a beat short makes one
    interval half the median, 0.5; beats outside the window do not count."""
    import importlib.util

    from mw_lib import REPO_ROOT

    spec = importlib.util.spec_from_file_location(
        "rhythm_irregular_beats", REPO_ROOT / "tools" / "rhythm_irregular_beats.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    grid = np.arange(0.0, 20.0, 0.5)
    assert tool.irregularity(grid) == pytest.approx(0.0)
    short = np.concatenate([np.arange(0.0, 5.0, 0.5), np.arange(4.75, 20.0, 0.5)])
    assert tool.irregularity(short) == pytest.approx(0.5)
    assert tool.irregularity(np.concatenate([grid, [20.1, 20.3]])) == pytest.approx(0.0)
