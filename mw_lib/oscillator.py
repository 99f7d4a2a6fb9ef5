"""The four decentralized phase oscillators with GRF feedback (paper eq. 5-7, docs/conventions.md, oscillators).

    dphi_i/dt = omega_tilde - sigma * G_i * (cos phi_i + xi)

Phases are in radians, wrapped to [0, 2 pi); swing is [0, pi), stance [pi, 2 pi). Every function
here is batched over a leading environment axis: arrays of phases have shape (n_envs, 4) in the
paper's leg order (RF, LF, RH, LH). The integration step is `OSC_DT` (1 kHz) whatever the physics
step is: a physics step of length T is sub-stepped into round(T / OSC_DT) Euler steps.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi
# Integration step of the oscillators (s): the paper integrates them at 1000 Hz.
OSC_DT = 1e-3
# Commanded forward speeds at or below this (m/s) select the "stand" parameter set.
STAND_SPEED_MPS = 0.5
# Stand mode: omega_tilde (rad/s), sigma, xi, initial phase.
STAND_OMEGA = 1.0
STAND_SIGMA = 4.0
STAND_XI = 1.0
STAND_PHI0 = 1.5 * np.pi
# Walk mode: sigma, xi, initial phases for the legs in M and the others.
WALK_SIGMA = TWO_PI
WALK_XI = 0.0
WALK_PHI0_IN_M = 0.5 * np.pi
WALK_PHI0_OTHERS = 1.5 * np.pi
# Fixed normalized GRF of the feedback-free mode.
CONSTANT_G = 0.25
# Commanded stepping frequencies the low level is trained on (Hz).
FREQ_MIN_HZ = 1.0
FREQ_MAX_HZ = 4.0


def clip_frequency_hz(freq_hz):
    """The one clip of a stepping-frequency command (Hz) to the trained FREQ_MIN_HZ-FREQ_MAX_HZ:
    the low level's command, the modulated omega_tilde, the music's folded frequency all pass
    here (in Hz; rad/s only inside the oscillator equations)."""
    return np.clip(freq_hz, FREQ_MIN_HZ, FREQ_MAX_HZ)


def modulated_frequency_hz(step_freq_hz, delta_omega):
    """omega_tilde / 2 pi (Hz) the oscillators run at: the music's step frequency f_m (Hz) plus
    the modulator's delta_omega (rad/s), clipped once (`clip_frequency_hz`). The training task and
    the real-time controller both take it from here."""
    return clip_frequency_hz(np.asarray(step_freq_hz, dtype=float)
                             + np.asarray(delta_omega, dtype=float) / TWO_PI)


# Gravity (m/s^2) that turns a foot force into a fraction of the robot's weight.
GRAVITY = 9.81
# Where the G of the oscillators comes from (docs/conventions.md, oscillators): the simulator's foot forces,
# the feedback-free constant, or the GRF estimator (mixed with the simulator's G during training).
GRF_SOURCES = ("sim", "constant", "predicted")
# Index of each leg's diagonal partner in the paper's order: RF <-> LH, LF <-> RH.
DIAGONAL_PARTNER = np.array([3, 2, 1, 0])
# Toy contact model (`toy_contact_grf`): share of a leg's stance load that it carries without its
# diagonal partner on the ground, and the total stance weight below which the body is partly airborne.
TOY_SOLO_SUPPORT = 0.3
TOY_MIN_SUPPORT = 0.5


def wrap(phi):
    """Returns the phase(s) wrapped to [0, 2 pi)."""
    return np.mod(phi, TWO_PI)


def is_stand(vx_cmd):
    """Returns True where the command selects the stand parameter set (|v_x| <= 0.5 m/s)."""
    return np.abs(np.asarray(vx_cmd, dtype=float)) <= STAND_SPEED_MPS


def mode_parameters(vx_cmd, omega_cmd):
    """Returns (omega_tilde, sigma, xi), each shaped like `vx_cmd`, from docs/conventions.md, oscillators.

    Args:
      vx_cmd: forward velocity command(s) in m/s.
      omega_cmd: commanded angular frequency(ies) 2 pi f in rad/s (used in walk mode).
    """
    stand = is_stand(vx_cmd)
    omega_cmd = np.broadcast_to(np.asarray(omega_cmd, dtype=float), stand.shape)
    omega_tilde = np.where(stand, STAND_OMEGA, omega_cmd)
    sigma = np.where(stand, STAND_SIGMA, WALK_SIGMA)
    xi = np.where(stand, STAND_XI, WALK_XI)
    return omega_tilde, sigma, xi


def lower_load_pair(foot_forces):
    """Returns a boolean mask (..., 4) of the diagonal pair M carrying less load.

    M = {RF, LH} if N_RF + N_LH < N_LF + N_RH, else {LF, RH}.
    Args:
      foot_forces: (..., 4) contact normal forces in the paper's leg order (N).
    """
    n = np.asarray(foot_forces, dtype=float)
    rf_lh = n[..., 0] + n[..., 3]
    lf_rh = n[..., 1] + n[..., 2]
    first = (rf_lh < lf_rh)[..., None]
    mask_rf_lh = np.array([True, False, False, True])
    return np.where(first, mask_rf_lh, ~mask_rf_lh)


def initial_phases(vx_cmd, foot_forces):
    """Returns the initial phases (..., 4) for the mode selected by `vx_cmd` (docs/conventions.md, oscillators)."""
    in_m = lower_load_pair(foot_forces)
    walk = np.where(in_m, WALK_PHI0_IN_M, WALK_PHI0_OTHERS)
    stand = is_stand(vx_cmd)[..., None]
    return np.where(stand, STAND_PHI0, walk)


def phase_rate(phi, grf, omega_tilde, sigma, xi):
    """Returns dphi/dt (rad/s) of eq. 6; `omega_tilde`, `sigma`, `xi` broadcast over the legs."""
    omega_tilde = np.asarray(omega_tilde, dtype=float)[..., None]
    sigma = np.asarray(sigma, dtype=float)[..., None]
    xi = np.asarray(xi, dtype=float)[..., None]
    return omega_tilde - sigma * grf * (np.cos(phi) + xi)


def integrate(phi, grf, omega_tilde, sigma, xi, duration, dt=OSC_DT):
    """Integrates the oscillators over `duration` seconds in Euler steps of `dt`, G held constant.

    Returns the wrapped phases. `duration` is rounded to a whole number of steps (at least 1), so a
    2 ms physics step gives two 1 kHz oscillator steps and a 1 ms step gives one. Each step computes
    exactly `phi + step * phase_rate(phi, grf, omega_tilde, sigma, xi)`, with the broadcasts and
    the product sigma * G hoisted out of the loop (bit-identical, fewer operations per step).
    """
    n_steps = max(1, int(round(duration / dt)))
    step = duration / n_steps
    omega_tilde = np.asarray(omega_tilde, dtype=float)[..., None]
    sigma_g = np.asarray(sigma, dtype=float)[..., None] * grf
    xi = np.asarray(xi, dtype=float)[..., None]
    phi = np.asarray(phi, dtype=float)
    for _ in range(n_steps):
        phi = phi + step * (omega_tilde - sigma_g * (np.cos(phi) + xi))
    return wrap(phi)


def observation(phi):
    """Returns the phase observation (..., 8): (cos phi_i, sin phi_i) for each leg, interleaved."""
    phi = np.asarray(phi, dtype=float)
    return np.stack([np.cos(phi), np.sin(phi)], axis=-1).reshape(*phi.shape[:-1], 2 * phi.shape[-1])


def normalized_grf(foot_forces, total_mass, g=GRAVITY):
    """Returns G = min(N / (g M), 1) per foot (docs/conventions.md, G), shaped like `foot_forces`.

    Args:
      foot_forces: contact normal forces N (N), any shape, e.g. (n_envs, 4).
      total_mass: the robot's total mass M (kg).
      g: gravitational acceleration (m/s^2).
    """
    return np.minimum(np.asarray(foot_forces, dtype=float) / (g * total_mass), 1.0)


def rho_schedule(iteration, n_iterations):
    """Returns the estimator's weight rho = iteration / N in the mixed G, clipped to [0, 1]."""
    return float(np.clip(iteration / max(n_iterations, 1), 0.0, 1.0))


def mixed_grf(g_sim, g_pred, rho):
    """Returns the training-time G = min((1 - rho) G_sim + rho G_pred, 1) (paper eq. 8).

    The result is also floored at 0 (an untrained estimator can output negative values, which would
    flip the sign of the feedback); for non-negative inputs this is exactly the paper's formula.
    `rho` is a scalar (or broadcasts against the G arrays); rho = 1 gives the deployment-time G_pred.
    """
    g_sim = np.asarray(g_sim, dtype=float)
    g_pred = np.asarray(g_pred, dtype=float)
    return np.clip((1.0 - rho) * g_sim + rho * g_pred, 0.0, 1.0)


def constant_grf(shape=(4,)):
    """Returns the feedback-free G: `CONSTANT_G` (0.25) for every leg, an array of `shape`."""
    return np.full(shape, CONSTANT_G)


def grf_from_source(source, g_sim=None, g_pred=None, rho=1.0):
    """Returns the G that drives the oscillators for one of `GRF_SOURCES`.

    Args:
      source: "sim" (G_sim), "constant" (0.25, shaped like whichever input is given, else (4,)), or
        "predicted" (`mixed_grf(g_sim, g_pred, rho)`; with rho = 1, g_sim may be omitted).
      g_sim: normalized simulated foot forces, (..., 4).
      g_pred: the GRF estimator's output, (..., 4).
      rho: estimator weight from `rho_schedule` (training), 1 at deployment.
    """
    if source == "sim":
        return np.asarray(g_sim, dtype=float)
    if source == "constant":
        like = g_sim if g_sim is not None else g_pred
        return constant_grf(np.shape(like) if like is not None else (4,))
    if source == "predicted":
        if g_sim is None:
            if rho != 1.0:
                raise ValueError(f"grf source 'predicted' with rho={rho} needs g_sim")
            g_sim = np.zeros_like(np.asarray(g_pred, dtype=float))
        return mixed_grf(g_sim, g_pred, rho)
    raise ValueError(f"unknown grf source {source!r}; expected one of {GRF_SOURCES}")


def toy_contact_grf(phi, solo_support=TOY_SOLO_SUPPORT, min_support=TOY_MIN_SUPPORT):
    """Returns G (..., 4) of a toy contact model in which each leg carries load during its stance.

    Not physics: a stand-in that lets the oscillators run without a robot (notebook 02, tests).
    Leg i wants the stance load s_i = max(0, -sin phi_i) (0 in swing, peak at 3 pi / 2). A leg
    balances the body best together with its diagonal partner d(i), so its share of the weight is
    w_i = s_i (s_d(i) + solo_support), and the body weight is shared over the stance legs:
    G_i = w_i / max(sum_j w_j, min_support) (with too little support the body is partly airborne
    and the legs carry less than its weight). Every G_i is in [0, 1].
    """
    s = np.maximum(0.0, -np.sin(np.asarray(phi, dtype=float)))
    w = s * (s[..., DIAGONAL_PARTNER] + solo_support)
    return w / np.maximum(w.sum(axis=-1, keepdims=True), min_support)


class Oscillators:
    """The four oscillators of one robot, built on the batched functions (identical numbers).

    Holds the phases (4,) and the current (omega_tilde, sigma, xi). Typical use per physics step:
    `osc.step(G, physics_dt)`, and `osc.observation()` for the policy.
    """

    def __init__(self, dt=OSC_DT):
        """Creates the oscillators; `dt` is the integration step (s), 1 kHz by default."""
        self.dt = dt
        self.phi = np.full(4, STAND_PHI0)
        self.omega_tilde, self.sigma, self.xi = (float(v) for v in mode_parameters(0.0, 0.0))

    def reset(self, vx_cmd, omega_cmd, foot_forces=(1.0, 1.0, 1.0, 1.0)):
        """Sets the mode from the command and the initial phases from the foot forces; returns phi."""
        self.set_command(vx_cmd, omega_cmd)
        self.phi = np.array(initial_phases(vx_cmd, foot_forces), dtype=float)
        return self.phi.copy()

    def set_command(self, vx_cmd, omega_cmd):
        """Selects the stand or walk parameters for a new command without touching the phases."""
        self.omega_tilde, self.sigma, self.xi = (float(v) for v in mode_parameters(vx_cmd, omega_cmd))

    def set_omega_tilde(self, omega_tilde):
        """Sets the intrinsic frequency (rad/s), e.g. omega_m + delta_omega from the high level."""
        self.omega_tilde = float(omega_tilde)

    def rate(self, grf):
        """Returns dphi/dt (4,) in rad/s at the current phases for normalized forces `grf` (4,)."""
        return phase_rate(self.phi[None], np.asarray(grf, dtype=float)[None],
                          np.array([self.omega_tilde]), np.array([self.sigma]), np.array([self.xi]))[0]

    def step(self, grf, duration):
        """Advances the phases by `duration` seconds with `grf` (4,) held constant; returns phi."""
        self.phi = integrate(self.phi[None], np.asarray(grf, dtype=float)[None],
                             np.array([self.omega_tilde]), np.array([self.sigma]),
                             np.array([self.xi]), duration, self.dt)[0]
        return self.phi.copy()

    def observation(self):
        """Returns (cos phi_i, sin phi_i) for the four legs, interleaved (8,)."""
        return observation(self.phi)


def relative_phases(phi):
    """Returns each leg's phase minus the RF phase, wrapped to [0, 2 pi) (..., 4); RF's is 0.

    A trot is (0, pi, pi, 0): diagonal pairs in phase, the two pairs in anti-phase.
    """
    phi = np.asarray(phi, dtype=float)
    return wrap(phi - phi[..., :1])


def rollout(phi0, omega_tilde, sigma, xi, seconds, grf=toy_contact_grf, physics_dt=0.002):
    """Runs the batched oscillators for `seconds` with G re-evaluated once per physics step.

    Args:
      phi0: initial phases (n_envs, 4).
      omega_tilde, sigma, xi: parameters (n_envs,), e.g. from `mode_parameters`.
      grf: a callable phi -> G (n_envs, 4) (a contact model, `toy_contact_grf` by default), or a
        fixed G array that broadcasts to (n_envs, 4) (0 for free running, `CONSTANT_G` feedback-free).
      physics_dt: the step (s) at which G is sampled; the oscillators sub-step it at `OSC_DT`.
    Returns:
      (t (n_t,), phi (n_t, n_envs, 4), G (n_t, n_envs, 4)): samples at the start of every physics
      step plus the final state, G being the force applied over the step that starts there.
    """
    n = int(round(seconds / physics_dt))
    phi = np.array(phi0, dtype=float)
    phis, gs = [phi], []
    for _ in range(n):
        g = grf(phi) if callable(grf) else np.broadcast_to(np.asarray(grf, dtype=float), phi.shape)
        phi = integrate(phi, g, omega_tilde, sigma, xi, physics_dt)
        phis.append(phi)
        gs.append(g)
    gs.append(grf(phi) if callable(grf) else gs[-1] if gs else np.zeros_like(phi))
    return np.arange(n + 1) * physics_dt, np.stack(phis), np.stack(gs)


def stable_phase(grf, omega_tilde=STAND_OMEGA, sigma=STAND_SIGMA, xi=STAND_XI):
    """Returns the phase (rad) where a leg under constant load G stops, or NaN where it keeps turning.

    dphi/dt = 0 at cos phi* = omega_tilde / (sigma G) - xi; the zero is stable where
    d(dphi/dt)/dphi = sigma G sin phi < 0, i.e. on the stance half: phi* = 2 pi - arccos(...).
    With the stand parameters and the standing load G = 0.25 this is exactly 3 pi / 2.
    """
    g = np.asarray(grf, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = omega_tilde / (sigma * g) - xi
    return np.where(np.abs(c) <= 1.0, TWO_PI - np.arccos(np.clip(c, -1.0, 1.0)), np.nan)
