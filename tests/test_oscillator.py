"""Hand-computed checks of the phase oscillators (mw_lib/oscillator.py, DESIGN.md section 2)."""

import numpy as np
import pytest
from scipy.integrate import quad

from mw_lib import oscillator as osc

PI = np.pi


def _angle_error(a, b):
    """Largest |a - b| round the ring (rad)."""
    return np.max(np.abs(np.mod(np.asarray(a) - b + PI, 2 * PI) - PI))


def _reference_integrate(phi, grf, omega_tilde, sigma, xi, duration, dt=osc.OSC_DT):
    """The lead's original loop over `phase_rate`, kept as the reference `integrate` must match."""
    n_steps = max(1, int(round(duration / dt)))
    step = duration / n_steps
    phi = np.asarray(phi, dtype=float)
    for _ in range(n_steps):
        phi = phi + step * osc.phase_rate(phi, grf, omega_tilde, sigma, xi)
    return osc.wrap(phi)


def _period(grf, omega, sigma, xi, dt=osc.OSC_DT):
    """Time (s) the integrated oscillator takes to go once round the ring, from phi = 0."""
    phi, travelled, t = np.zeros((1, 1)), 0.0, 0.0
    g, om, sg, x = np.array([[grf]]), np.array([omega]), np.array([sigma]), np.array([xi])
    while t < 100.0:
        new = osc.integrate(phi, g, om, sg, x, dt)
        d = float(np.mod(new - phi, 2 * PI)[0, 0])
        if travelled + d >= 2 * PI:
            return t + dt * (2 * PI - travelled) / d
        travelled, t, phi = travelled + d, t + dt, new
    raise AssertionError("no full cycle in 100 s")


def test_zero_grf_advances_exactly_omega_t():
    phi0 = np.array([[0.1, 1.0, 2.0, 5.0], [0.0, 0.0, 0.0, 0.0]])
    omega = np.array([2 * PI * 1.5, 2 * PI * 4.0])
    for duration in (0.001, 0.002, 0.01, 0.37):
        phi = osc.integrate(phi0, np.zeros((2, 4)), omega, osc.WALK_SIGMA, 0.0, duration)
        assert _angle_error(phi, phi0 + omega[:, None] * duration) < 1e-12


@pytest.mark.parametrize("grf, omega, sigma, xi", [
    (0.3, 2 * PI * 2.0, 2 * PI, 0.0),   # walk mode at 2 Hz
    (0.5, 2 * PI * 1.0, 2 * PI, 0.0),   # walk mode at 1 Hz, strong feedback
    (0.1, 1.0, 4.0, 1.0),               # stand parameters with a light load (no fixed point)
])
def test_constant_grf_period_matches_quadrature(grf, omega, sigma, xi):
    expected = quad(lambda p: 1.0 / (omega - sigma * grf * (np.cos(p) + xi)), 0.0, 2 * PI)[0]
    # Explicit Euler at 1 kHz over a whole cycle: measured relative error <= 4e-7.
    assert _period(grf, omega, sigma, xi) == pytest.approx(expected, rel=1e-5)


def test_stand_mode_settles_at_three_half_pi_under_standing_load():
    # Standing on four feet, each foot carries a quarter of the weight: G = 0.25, and
    # dphi/dt = 1 - 4 * 0.25 * (cos phi + 1) = -cos phi, zero and stable at 3 pi / 2.
    omega, sigma, xi = osc.mode_parameters(np.zeros(3), np.zeros(3))
    g = osc.normalized_grf(np.full((3, 4), osc.GRAVITY * 12.0 / 4), total_mass=12.0)
    np.testing.assert_allclose(g, 0.25)
    phi = np.array([[1.5 * PI] * 4, [1.5 * PI - 0.5] * 4, [1.5 * PI + 0.8, 4.0, 5.0, 1.5 * PI]])
    phi = osc.integrate(phi, g, omega, sigma, xi, 20.0)
    assert _angle_error(phi, 1.5 * PI) < 1e-6
    phi = osc.integrate(phi, g, omega, sigma, xi, 20.0)  # and it stays there
    assert _angle_error(phi, 1.5 * PI) < 1e-6


def test_lower_load_pair_for_both_orderings():
    forces = np.array([[10.0, 30.0, 30.0, 10.0],   # RF + LH lighter -> M = {RF, LH}
                       [30.0, 10.0, 10.0, 30.0],   # LF + RH lighter -> M = {LF, RH}
                       [20.0, 20.0, 20.0, 20.0]])  # tie -> the "otherwise" branch, {LF, RH}
    np.testing.assert_array_equal(osc.lower_load_pair(forces), [
        [True, False, False, True], [False, True, True, False], [False, True, True, False]])


def test_initial_phases_per_mode():
    forces = np.array([[10.0, 30.0, 30.0, 10.0]] * 4)
    vx = np.array([0.3, 0.5, 0.8, -0.8])  # stand, stand (boundary), walk, walk backwards
    phi0 = osc.initial_phases(vx, forces)
    np.testing.assert_allclose(phi0[0], [1.5 * PI] * 4)
    np.testing.assert_allclose(phi0[1], [1.5 * PI] * 4)
    np.testing.assert_allclose(phi0[2], [0.5 * PI, 1.5 * PI, 1.5 * PI, 0.5 * PI])
    np.testing.assert_allclose(phi0[3], [0.5 * PI, 1.5 * PI, 1.5 * PI, 0.5 * PI])
    omega, sigma, xi = osc.mode_parameters(vx, 2 * PI * 2.0)
    np.testing.assert_allclose(omega, [1.0, 1.0, 4 * PI, 4 * PI])
    np.testing.assert_allclose(sigma, [4.0, 4.0, 2 * PI, 2 * PI])
    np.testing.assert_allclose(xi, [1.0, 1.0, 0.0, 0.0])


def _run_with_physics(physics_dt, seconds=2.0, freq_hz=2.0):
    """Phases after `seconds` of the toy contact model sampled once per physics step."""
    phi = np.array([[0.5 * PI + 0.2, 1.5 * PI, 1.5 * PI - 0.3, 0.5 * PI]])
    omega, sigma, xi = osc.mode_parameters(np.array([0.8]), 2 * PI * freq_hz)
    for _ in range(int(round(seconds / physics_dt))):
        phi = osc.integrate(phi, osc.toy_contact_grf(phi), omega, sigma, xi, physics_dt)
    return phi


def test_500_hz_and_1000_hz_physics_agree():
    # G is held over the physics step (2 ms: two 1 kHz sub-steps), so the two runs differ by the
    # G sampling only; measured 0.014 rad after 2 s at 2 Hz (about 1 ms of phase). Tolerance 0.025 rad.
    assert _angle_error(_run_with_physics(0.002), _run_with_physics(0.001)) < 0.025


def test_integrate_is_bit_identical_to_the_phase_rate_loop():
    rng = np.random.default_rng(0)
    phi = rng.uniform(0, 2 * PI, (16, 4))
    grf = rng.uniform(0, 1, (16, 4))
    omega = rng.uniform(2 * PI, 8 * PI, 16)
    for duration in (0.001, 0.002, 0.01):
        np.testing.assert_array_equal(
            osc.integrate(phi, grf, omega, osc.WALK_SIGMA, 0.0, duration),
            _reference_integrate(phi, grf, omega, osc.WALK_SIGMA, 0.0, duration))


def test_single_and_batched_forms_agree():
    forces = np.array([[10.0, 30.0, 30.0, 10.0], [30.0, 10.0, 10.0, 30.0], [5.0, 5.0, 5.0, 5.0]])
    vx = np.array([0.8, 1.0, 0.2])
    omega_cmd = 2 * PI * np.array([1.5, 3.0, 2.0])
    singles = [osc.Oscillators() for _ in range(3)]
    for k, o in enumerate(singles):
        o.reset(vx[k], omega_cmd[k], forces[k])
    phi = osc.initial_phases(vx, forces)
    omega, sigma, xi = osc.mode_parameters(vx, omega_cmd)
    for _ in range(300):
        grf = osc.toy_contact_grf(phi)
        phi = osc.integrate(phi, grf, omega, sigma, xi, 0.002)
        for k, o in enumerate(singles):
            o.step(osc.toy_contact_grf(o.phi), 0.002)
    for k, o in enumerate(singles):
        np.testing.assert_array_equal(o.phi, phi[k])
        np.testing.assert_array_equal(o.observation(), osc.observation(phi)[k])
        np.testing.assert_array_equal(
            o.rate(grf[k]), osc.phase_rate(phi[k:k + 1], grf[k:k + 1], omega[k:k + 1],
                                           sigma[k:k + 1], xi[k:k + 1])[0])


def test_observation_layout():
    obs = osc.observation(np.array([[0.0, 0.5 * PI, PI, 1.5 * PI]]))
    np.testing.assert_allclose(obs, [[1, 0, 0, 1, -1, 0, 0, -1]], atol=1e-12)


def test_normalized_grf_saturates_at_one():
    np.testing.assert_allclose(osc.normalized_grf([0.0, 9.81 * 6.0, 9.81 * 12.0, 1000.0], 12.0),
                               [0.0, 0.5, 1.0, 1.0])


def test_grf_sources_and_mixture():
    g_sim, g_pred = np.array([[0.2, 0.8, 0.0, 0.6]]), np.array([[0.4, 1.4, 0.2, -0.2]])
    assert osc.rho_schedule(0, 200) == 0.0 and osc.rho_schedule(50, 200) == 0.25
    assert osc.rho_schedule(300, 200) == 1.0
    np.testing.assert_allclose(osc.mixed_grf(g_sim, g_pred, 0.0), g_sim)
    np.testing.assert_allclose(osc.mixed_grf(g_sim, g_pred, 0.5), [[0.3, 1.0, 0.1, 0.2]])
    np.testing.assert_allclose(osc.mixed_grf(g_sim, g_pred, 1.0), [[0.4, 1.0, 0.2, 0.0]])
    np.testing.assert_allclose(osc.grf_from_source("sim", g_sim), g_sim)
    np.testing.assert_allclose(osc.grf_from_source("constant", g_sim), np.full((1, 4), 0.25))
    np.testing.assert_allclose(osc.grf_from_source("predicted", g_pred=g_pred), [[0.4, 1.0, 0.2, 0.0]])
    with pytest.raises(ValueError, match="needs g_sim"):
        osc.grf_from_source("predicted", g_pred=g_pred, rho=0.5)
    with pytest.raises(ValueError, match="unknown grf source"):
        osc.grf_from_source("measured", g_sim)


def test_toy_contact_model_loads_stance_legs_only():
    trot = np.array([1.5 * PI, 0.5 * PI, 0.5 * PI, 1.5 * PI])  # RF + LH in mid stance
    np.testing.assert_allclose(osc.toy_contact_grf(trot), [0.5, 0.0, 0.0, 0.5])
    g = osc.toy_contact_grf(np.random.default_rng(1).uniform(0, 2 * PI, (100, 4)))
    assert g.min() >= 0.0 and g.max() <= 1.0


def test_walk_mode_holds_the_trot_from_the_m_based_start():
    # From the M-based start the diagonal pairs stay in phase and the pairs in anti-phase.
    phi0 = osc.initial_phases(np.array([0.8]), np.array([[10.0, 30.0, 30.0, 10.0]]))
    omega, sigma, xi = osc.mode_parameters(np.array([0.8]), 2 * PI * 3.0)
    phi = phi0
    for _ in range(2500):
        phi = osc.integrate(phi, osc.toy_contact_grf(phi), omega, sigma, xi, 0.002)
    rel = np.mod(phi - phi[:, :1], 2 * PI)[0]
    assert _angle_error(rel[3], 0.0) < 0.05 and _angle_error(rel[1], rel[2]) < 0.05
    assert _angle_error(rel[1], PI) < 0.15


def test_stable_phase_is_where_the_loaded_leg_stops():
    # Stand parameters: cos phi* = 1 / (4 G) - 1; G = 0.25 -> 3 pi / 2, G = 1 -> 2 pi - arccos(-0.75).
    np.testing.assert_allclose(osc.stable_phase([0.25, 1.0]), [1.5 * PI, 2 * PI - np.arccos(-0.75)])
    assert np.isnan(osc.stable_phase(0.1))  # too light: rate 1 - 0.4 (cos phi + 1) > 0 everywhere
    omega, sigma, xi = osc.mode_parameters(np.zeros(1), 0.0)
    phi = osc.integrate(np.full((1, 4), 4.0), np.full((1, 4), 0.6), omega, sigma, xi, 30.0)
    assert _angle_error(phi, osc.stable_phase(0.6)) < 1e-6


def test_rollout_samples_and_relative_phases():
    omega, sigma, xi = osc.mode_parameters(np.array([0.8, 0.8]), 2 * PI * np.array([1.0, 2.0]))
    t, phi, g = osc.rollout(np.zeros((2, 4)), omega, sigma, xi, 0.5, grf=0.0)
    assert t.shape == (251,) and phi.shape == g.shape == (251, 2, 4)
    assert _angle_error(phi[-1], (omega * 0.5)[:, None]) < 1e-12
    trot = np.array([0.5 * PI, 1.5 * PI, 1.5 * PI, 0.5 * PI])
    np.testing.assert_allclose(osc.relative_phases(trot), [0, PI, PI, 0])


def test_one_owner_of_the_frequency_command():
    # omega_tilde = 2 pi f_m + delta_omega, clipped once, in Hz: 2.0 Hz + 2 pi x 0.5 rad/s.
    assert osc.modulated_frequency_hz(2.0, 2 * np.pi * 0.5) == pytest.approx(2.5)
    f = osc.modulated_frequency_hz(np.array([1.2, 3.9, 2.0]), np.array([-6.0, 3.0, 0.0]))
    assert np.allclose(f, [osc.FREQ_MIN_HZ, osc.FREQ_MAX_HZ, 2.0])
    # The same as clipping omega in rad/s to 2 pi x the range (the former code path).
    rng = np.random.default_rng(0)
    fm, dw = rng.uniform(0.5, 4.5, 100), rng.uniform(-9, 9, 100)
    old = np.clip(2 * np.pi * fm + dw, 2 * np.pi * osc.FREQ_MIN_HZ, 2 * np.pi * osc.FREQ_MAX_HZ) / (2 * np.pi)
    assert np.allclose(osc.modulated_frequency_hz(fm, dw), old, atol=1e-12)
    assert osc.clip_frequency_hz(7.0) == osc.FREQ_MAX_HZ
