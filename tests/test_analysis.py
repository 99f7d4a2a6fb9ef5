"""Metrics against hand-computed cases: touchdowns, frequency deviation, kinematic beats, alignment."""

import numpy as np
import pytest

from mw_lib.evaluation import metrics as analysis

DT = 0.002


def square_gait(freq_hz, seconds=4.0, duty=0.5, peak=0.6, bounce_s=None):
    """A G trace: load `peak` for the first `duty` of each cycle, optionally a short lift-off."""
    t = np.arange(0, seconds, DT)
    cycle = np.mod(t * freq_hz, 1.0)
    g = np.where(cycle < duty, peak * np.sin(np.pi * cycle / duty) + 0.1, 0.0)
    if bounce_s is not None:  # the foot lifts off for bounce_s right after mid-stance
        mid = (cycle > duty / 2) & (cycle < duty / 2 + bounce_s * freq_hz)
        g[mid] = 0.0
    return g


def test_touchdowns_and_per_cycle_frequency():
    g = square_gait(2.0)
    td = analysis.touchdown_times(g, DT)
    np.testing.assert_allclose(np.diff(td), 0.5, atol=DT)
    dev = analysis.frequency_deviation(g, DT, 2.0)
    assert dev["n_cycles"] == len(td) - 1
    assert abs(dev["deviation_mean_hz"]) < 0.01 and dev["deviation_var"] < 1e-4
    assert analysis.frequency_deviation(g, DT, 2.5)["deviation_mean_hz"] == pytest.approx(-0.5, abs=0.01)


def test_a_short_lift_off_is_not_a_step_but_a_real_swing_is():
    bounced = square_gait(1.5, bounce_s=0.03)
    # Raw rising edges see two touchdowns per cycle; the 50-ms rule sees one.
    raw = analysis.touchdown_indices(bounced)
    debounced = analysis.touchdown_times(bounced, DT)
    assert len(raw) > 1.8 * len(debounced)
    assert analysis.frequency_deviation(bounced, DT, 1.5)["deviation_mean_hz"] == pytest.approx(0, abs=0.01)
    # At 4 Hz the swing (125 ms) is well above the 50-ms rule.
    fast = analysis.frequency_deviation(square_gait(4.0), DT, 4.0)
    assert abs(fast["deviation_mean_hz"]) < 0.02 and fast["n_cycles"] >= 14


def test_kinematic_beats_are_the_per_cycle_force_peaks():
    g = square_gait(2.0)  # peak at a quarter of each 0.5-s cycle
    beats = analysis.kinematic_beats(g, DT)
    np.testing.assert_allclose(np.mod(beats, 0.5), 0.125, atol=2 * DT)


def test_beat_alignment_hand_case():
    music = np.array([1.0, 1.5, 2.0, 2.5])
    kin = np.array([1.02, 1.49, 2.05, 2.5])
    m = analysis.beat_alignment(music, kin)
    assert m["dt_max_s"] == pytest.approx(0.05)
    assert m["dt_mean_s"] == pytest.approx((0.02 + 0.01 + 0.05 + 0.0) / 4)
    np.testing.assert_allclose(m["dt_s"], [0.02, -0.01, 0.05, 0.0], atol=1e-12)


def test_omega_std_and_base_height_stats():
    assert analysis.omega_std([1.0, 3.0]) == pytest.approx(1.0)
    stats = analysis.base_height_stats([0.27, 0.29, 0.28])
    assert stats["base_height_range_m"] == pytest.approx(0.02)
    assert stats["base_height_mean_m"] == pytest.approx(0.28)
