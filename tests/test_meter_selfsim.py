"""Melodic-repetition level evidence (recipe v16, mw_lib.music.meter_selfsim) on hand-built cases."""

import numpy as np
import pytest

from mw_lib.music import meter_selfsim as ms


def _repeating(period: int, n: int = 1200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.tile(rng.normal(size=(period, 16)), (n // period, 1))


def test_unit_frames_remove_the_mean_spectrum_and_have_unit_length():
    x = _repeating(30)
    z = ms.unit_frames(x + 5.0)  # a constant offset in every band is not repetition
    assert np.allclose(z, ms.unit_frames(x))
    assert np.allclose(np.linalg.norm(z, axis=1), 1.0)
    assert np.all(ms.unit_frames(np.zeros((5, 3))) == 0.0)  # silence stays zero, no NaN


def test_similarity_peaks_at_the_period_of_repetition():
    z = ms.unit_frames(_repeating(30))
    assert ms.similarity_at(z, 30) == pytest.approx(1.0)
    assert ms.similarity_at(z, 60) == pytest.approx(1.0)
    assert abs(ms.similarity_at(z, 15)) < 0.2 and abs(ms.similarity_at(z, 20)) < 0.2
    # a fractional lag interpolates between its two integer lags
    assert ms.similarity_at(z, 29.5) == pytest.approx(0.5 * ms.similarity_at(z, 29) + 0.5)
    assert np.isnan(ms.similarity_at(z, z.shape[0]))
    with pytest.raises(ValueError, match="positive lag"):
        ms.similarity_at(z, 0)


def test_the_level_whose_beat_the_melody_repeats_with_scores_higher():
    # A figure of three "eighths" of 10 frames each repeats every 30 frames: the candidate with a
    # 30-frame beat (the jig's dotted quarter) sees selfsim_beat 1, the one with a 20-frame beat
    # (3:2 of the tempo) does not, and its bar of 3 beats (60 frames) does.
    z = ms.unit_frames(_repeating(30))
    right = ms.selfsim_features(np.arange(0, 1200, 30.0), z)
    wrong = ms.selfsim_features(np.arange(0, 1200, 20.0), z)
    names = dict(zip(ms.SELFSIM_FEATURES, zip(right, wrong)))
    assert names["selfsim_beat"][0] == pytest.approx(1.0) and names["selfsim_beat"][1] < 0.2
    assert names["selfsim_bar3"][1] == pytest.approx(1.0)  # 3 x 20 frames
    assert len(ms.SELFSIM_FEATURES) == len(ms.LAGS) == right.size
    assert np.isnan(ms.selfsim_features(np.array([10.0]), z)).all()


def test_peak_features_remove_the_fall_with_the_lag():
    # A melody of 10-frame notes whose figure repeats every 30 frames, each note held (its frames
    # alike): the peak height is at the figure's period, not at the faster level's.
    rng = np.random.default_rng(4)
    notes = np.repeat(rng.normal(size=(3, 16)), 10, axis=0)
    z = ms.unit_frames(np.tile(notes, (40, 1)) + 0.05 * rng.normal(size=(1200, 16)))
    right = ms.selfsim_peak_features(np.arange(0, 1200, 30.0), z)
    wrong = ms.selfsim_peak_features(np.arange(0, 1200, 20.0), z)
    beat = ms.SELFSIM_PEAK_FEATURES.index("selfsim_peak_beat")
    assert right[beat] > 0.5 > wrong[beat]
    assert np.isnan(ms.selfsim_peak_features(np.array([3.0]), z)).all()
