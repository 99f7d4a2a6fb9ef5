"""Each bad input gives an error that names the problem."""

import numpy as np
import pytest
import soundfile as sf

from mw_lib.errors import AudioError, MwError, TempoError
from mw_lib.music import analyze
from mw_lib.music.online import OnlineBeatTracker
from mw_lib.music.synth import synthesize_track


def test_missing_file(tmp_path):
    with pytest.raises(AudioError, match="not found"):
        analyze(tmp_path / "missing.wav")


def test_empty_file(tmp_path):
    path = tmp_path / "empty.wav"
    path.write_bytes(b"")
    with pytest.raises(AudioError, match="empty"):
        analyze(path)


def test_corrupt_file(tmp_path):
    path = tmp_path / "corrupt.wav"
    path.write_bytes(b"RIFF\x24\x00\x00\x00WAVEfmt garbage" + bytes(range(256)) * 4)
    with pytest.raises(AudioError, match="cannot decode"):
        analyze(path)


def test_empty_array():
    with pytest.raises(AudioError, match="empty"):
        analyze(np.zeros(0), 22050)


def test_silent_audio_names_no_beats(tmp_path):
    path = tmp_path / "silence.wav"
    sf.write(path, np.zeros(22050 * 5, np.float32), 22050)
    with pytest.raises(AudioError, match="silent.*no beats"):
        analyze(path)


def test_too_short_for_a_tempo():
    audio, sr, _ = synthesize_track(120.0, 1.0, seed=0)
    with pytest.raises(AudioError, match="too short"):
        analyze(audio, sr)


def test_non_finite_samples():
    audio, sr, _ = synthesize_track(120.0, 5.0, seed=0)
    audio[1000] = np.nan
    with pytest.raises(AudioError, match="non-finite"):
        analyze(audio, sr)
    tracker = OnlineBeatTracker(sr)
    with pytest.raises(AudioError, match="non-finite"):
        tracker.push(audio[:2205], 0.0)


def test_array_without_sample_rate():
    with pytest.raises(AudioError, match="sample rate"):
        analyze(np.ones(10000))


def test_noise_without_a_beat_is_refused_not_invented():
    rng = np.random.default_rng(0)
    noise = rng.standard_normal(22050 * 8).astype(np.float32) * 0.1
    with pytest.raises(TempoError, match="no periodic beat"):
        analyze(noise, 22050)


def test_online_phase_before_warmup():
    tracker = OnlineBeatTracker(22050)
    tracker.push(np.zeros(441, np.float32), 0.0)
    with pytest.raises(TempoError, match="no tempo yet"):
        tracker.phase_at(0.01)


def test_errors_are_library_errors():
    assert issubclass(AudioError, MwError) and issubclass(TempoError, MwError)


def test_no_beat_gate_needs_both_below_their_thresholds():
    """`features.no_beat`, the gate `analyze` refuses by and tools/no_beat_gate.py counts with."""
    from mw_lib.music.features import no_beat

    assert no_beat(0.05, 0.2) and not no_beat(0.05, 0.5) and not no_beat(0.5, 0.2)
    assert no_beat(np.array([0.05, 0.05, 0.5]), np.array([0.2, 0.5, 0.2])).tolist() == [True, False, False]
