"""The trot error and the settle time of mw_lib/gait_settling.py, on hand-made phases."""

import numpy as np

from mw_lib import gait_settling as gs

PI = np.pi


def test_trot_error_of_known_gaits():
    assert gs.trot_error([0.0, PI, PI, 0.0]) == 0.0  # trot
    assert np.isclose(gs.trot_error([0.3, 0.3 + PI, 0.3 + PI, 0.3 + 2 * PI]), 0.0)  # wraps
    assert np.isclose(gs.trot_error([1.5 * PI] * 4), PI)  # pronk: the pairs are in phase
    assert np.isclose(gs.trot_error([0.0, PI, PI, 0.2]), 0.2)  # RF-LH off by 0.2 rad
    assert np.isclose(gs.trot_error([0.0, PI - 0.5, PI, 0.0]), 0.5)
    assert gs.trot_error(np.zeros((3, 7, 4))).shape == (3, 7)


def test_settle_time_is_the_start_of_the_first_held_stretch():
    dt = 0.1
    err = np.array([3.0] * 5 + [0.1] * 5 + [3.0] + [0.1] * 12)  # a 0.5-s stretch, then 1.2 s
    assert np.isclose(gs.settle_time(err, dt, tolerance=0.5, hold_s=1.0), 1.1)
    assert np.isclose(gs.settle_time(np.zeros(20), dt, hold_s=1.0), 0.0)
    assert np.isnan(gs.settle_time(err[:15], dt, tolerance=0.5, hold_s=1.0))
