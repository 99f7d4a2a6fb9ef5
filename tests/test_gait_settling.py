"""The trot error and the settle time of mw_lib/evaluation/settling.py, on hand-made phases."""

import numpy as np

from mw_lib.evaluation import settling as gs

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


def test_timing_phases_remove_the_ripple_of_a_feedback_free_trot():
    """G = 0.25 from a trot: the phase error ripples by 1 / f rad, the timing error is constant."""
    from mw_lib import oscillator as osc

    f, dt = 1.5, 0.002
    omega, sigma, xi = osc.mode_parameters(0.8, 2 * PI * f)
    phi0 = osc.initial_phases(0.8, [1.0, 2.0, 2.0, 1.0])[None]  # M = {RF, LH}
    _, phi, _ = osc.rollout(phi0, np.atleast_1d(omega), np.atleast_1d(sigma), np.atleast_1d(xi),
                            4.0, grf=osc.CONSTANT_G, physics_dt=dt)
    instant = gs.trot_error(phi[:, 0])
    assert np.isclose(instant.max(), 1 / f, rtol=0.05)
    psi = gs.timing_phases(phi[:, 0], dt)
    a = sigma * osc.CONSTANT_G  # the loaded oscillator's angular frequency is sqrt(omega^2 - a^2)
    np.testing.assert_allclose(np.diff(psi[np.isfinite(psi[:, 0]), 0]), np.sqrt(omega**2 - a**2) * dt,
                               rtol=1e-3)
    timing = gs.timing_trot_error(phi[:, 0], dt)
    assert np.ptp(timing) < 0.01 and timing.max() < gs.TROT_TOLERANCE_RAD
    assert np.all(gs.timing_trot_error(phi[:100, 0], dt) == PI)  # too short: no cycle, undefined
