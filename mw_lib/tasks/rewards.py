"""Reward terms for the low-level phase tracker and the high-level phase modulator (docs/conventions.md, rewards).

Every function is batched over a leading environment axis (numpy): phases and per-leg forces have
shape (n_envs, 4) in the paper's leg order (RF, LF, RH, LH), vectors (n_envs, 3) and joint arrays
(n_envs, 12); one value per environment comes back. Tracking terms are rewards in [0, 1]; names
starting with `cost_` are non-negative penalties that the config scales by a negative number.

The combiner follows MuJoCo Playground: `RewardConfig` holds a named scale per term,
`compute_terms(config, **quantities)` returns a dict name -> scaled term (n_envs,) so that each term
can be logged as `reward/<name>`, and `total(terms)` sums them. Multiplying by the control step
(as legged_gym does) is left to the caller.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from dm_control.utils import rewards as dm_rewards

from mw_lib import oscillator
from mw_lib.conventions import BEAT_PHASE  # noqa: F401 (re-exported)

# Phase of the RF oscillator at which its kinematic beat (peak ground force) belongs (rad):
# mw_lib.conventions.BEAT_PHASE.
# Default sharpness of r_Rhythm: exp(-sigma d^2), d^2 in [0, 4] the squared chord between the two
# phase points; the paper gives no value. With 1.0 the reward is 1 in phase, 0.37 a quarter cycle
# off (d^2 = 2) and 0.018 in anti-phase.
RHYTHM_SIGMA = 1.0
# Reward2: a music beat counts as met when a kinematic beat lies within this many seconds of it.
REWARD2_TOLERANCE_S = 0.07
# Reward2 streaming: how late (s) a kinematic beat can be reported after it happened (a per-contact
# peak detector reports the peak at lift-off, up to one stance, 0.5 s at 1 Hz, after the peak).
REWARD2_REPORT_DELAY_S = 0.5
# G of the RF foot above which `KinematicBeatStream` considers the foot loaded.
KINEMATIC_BEAT_THRESHOLD = 0.05


# ---------------------------------------------------------------------------------------------
# Phase rewards (paper eq. 4, 9, 10 and the r_Rhythm of section III-B).
# ---------------------------------------------------------------------------------------------

def wrapped_difference(a, b):
    """Returns a - b wrapped to [-pi, pi) (rad): the signed shortest way round the phase ring."""
    return np.mod(np.asarray(a, dtype=float) - b + np.pi, oscillator.TWO_PI) - np.pi


def phase_reward(phi, grf):
    """Returns r_Phase = -sum_i G_i sin(phi_i) (n_envs,), dimensionless, in [-4, 4].

    Rewards load in stance (phi in [pi, 2 pi), sin < 0) and penalizes it in swing.
    Args:
      phi: oscillator phases (n_envs, 4), rad.
      grf: normalized ground reaction forces G (n_envs, 4), in [0, 1].
    """
    return -np.sum(np.asarray(grf, dtype=float) * np.sin(phi), axis=-1)


def stance_grf_reward(phi, grf):
    """Returns sum_i G_i max(0, -sin phi_i) (n_envs,): the stance half of r_Phase, >= 0."""
    return np.sum(np.asarray(grf, dtype=float) * np.maximum(0.0, -np.sin(phi)), axis=-1)


def cost_swing_grf(phi, grf):
    """Returns sum_i G_i max(0, sin phi_i) (n_envs,): the swing half of r_Phase, >= 0.

    r_Phase = stance_grf_reward - cost_swing_grf, so the two halves can be weighted and logged apart.
    """
    return np.sum(np.asarray(grf, dtype=float) * np.maximum(0.0, np.sin(phi)), axis=-1)


# G above which a foot counts as touching the ground (the touchdown threshold of docs/metrics.md).
SWING_CONTACT_THRESHOLD = 0.05


def cost_swing_contact(phi, grf, threshold=SWING_CONTACT_THRESHOLD):
    """Returns the number of feet touching the ground in swing, smoothed: sum_i [phi_i < pi] min(G_i / threshold, 1).

    r_Phase weighs swing load by sin phi, which vanishes right after lift-off (phi -> 0) and before
    touchdown (phi -> pi): a foot that taps the ground early in a long swing (slow gaits) costs
    little, yet counts as an extra step. This term (in the spirit of walk-these-ways' contact
    tracking) costs any swing contact alike. (n_envs,), in [0, 4].
    """
    phi = np.mod(np.asarray(phi, dtype=float), 2 * np.pi)
    swing = phi < np.pi
    return np.sum(swing * np.minimum(np.asarray(grf, dtype=float) / threshold, 1.0), axis=-1)


def phase_error_potential(phi_rf, theta, scale: float = 1.0):
    """Returns the shaping potential Phi = -scale |wrap(phi_RF - theta)| / pi (n_envs,), in
    [-scale, 0]: 0 in phase, -scale in antiphase, with the same slope everywhere (also next to
    antiphase, where r_Rhythm is flat: exp(-4 sigma) .. exp(-3.5 sigma) over the last 0.5 rad).

    Used as potential-based shaping gamma Phi(s') - Phi(s) (Ng, Harada & Russell 1999), which leaves
    the optimal policy of the shaped reward unchanged.
    Args:
      phi_rf: RF oscillator phase (n_envs,), rad.
      theta: (calibrated) music phase (n_envs,), rad.
    """
    err = np.angle(np.exp(1j * (np.asarray(phi_rf, dtype=float) - np.asarray(theta, dtype=float))))
    return -scale * np.abs(err) / np.pi


def rhythm_reward(phi_rf, theta, sigma=RHYTHM_SIGMA):
    """Returns r_Rhythm = exp(-sigma |obs(phi_RF) - obs(theta)|^2) (n_envs,), in [exp(-4 sigma), 1].

    obs(x) = (cos x, sin x), so the squared distance is 2 - 2 cos(phi_RF - theta) (no wrap issue):
    1 when the RF phase equals the music phase, smallest in anti-phase.
    Args:
      phi_rf: RF oscillator phase (n_envs,), rad.
      theta: music phase (n_envs,), rad (3 pi / 2 at each beat).
      sigma: sharpness (dimensionless).
    """
    obs_phi = np.stack([np.cos(phi_rf), np.sin(phi_rf)], axis=-1)
    obs_theta = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    return np.exp(-sigma * np.sum((obs_phi - obs_theta) ** 2, axis=-1))


def reward1(beat_smoothed, phi_rf):
    """Returns Reward1 r1 = B(t) exp(-(phi_RF - 3 pi / 2)^2) (n_envs,), in [0, max B] (paper eq. 9).

    The phase difference is wrapped to [-pi, pi) before squaring, so phi_RF = 0.1 counts as 1.67 rad
    from the beat phase (not 4.61): the paper writes phi in [0, 2 pi) and leaves the wrap implicit.
    Args:
      beat_smoothed: the smoothed beat train B sampled at the current time (n_envs,), peak ~1 on beats.
      phi_rf: RF oscillator phase (n_envs,), rad.
    """
    d = wrapped_difference(phi_rf, BEAT_PHASE)
    return np.asarray(beat_smoothed, dtype=float) * np.exp(-d ** 2)


def reward2(step_times_s, music_beats_s, kinematic_beats_s, tolerance_s=REWARD2_TOLERANCE_S):
    """Returns Reward2 for a whole episode offline (n_steps,): -1 on a missed beat, else +1 (eq. 10).

    Step k covers (t_{k-1}, t_k] (the first step covers (-inf, t_0]). It gets -1 if a music beat
    falls in it and no kinematic beat lies within `tolerance_s` of that music beat (either side),
    else +1. This is the non-causal reference; `Reward2Stream` is the form a training loop can use.
    Args:
      step_times_s: increasing times of the reward steps (s).
      music_beats_s, kinematic_beats_s: event times (s).
    """
    t = np.asarray(step_times_s, dtype=float)
    music = np.sort(np.asarray(music_beats_s, dtype=float))
    kin = np.sort(np.asarray(kinematic_beats_s, dtype=float))
    r = np.ones(t.shape)
    for b in music:
        met = kin.size > 0 and np.min(np.abs(kin - b)) <= tolerance_s
        k = int(np.searchsorted(t, b, side="left"))
        if not met and k < t.size:
            r[k] = -1.0
    return r


class Reward2Stream:
    """Causal, batched Reward2 (n_envs,): decide each music beat once its tolerance window has closed.

    Call `step(t, music_beat_s, kinematic_beat_s)` once per high-level step with the current time t
    and, per environment, the time of a music beat / kinematic beat reported since the last call
    (NaN if none; a kinematic beat may be reported up to `report_delay_s` after it happened). A music
    beat b is met when a kinematic beat k with |k - b| <= tolerance_s is reported (before or after
    b). An unmet beat is decided when t > b + tolerance_s + report_delay_s, and that step returns -1;
    every other step returns +1. So each missed beat costs exactly one -1, as in `reward2`, but it
    arrives tolerance_s + report_delay_s late. One pending beat per environment: beats must be more
    than tolerance_s + report_delay_s apart (a new beat decides the pending one at once).
    """

    def __init__(self, n_envs, tolerance_s=REWARD2_TOLERANCE_S, report_delay_s=REWARD2_REPORT_DELAY_S):
        """Creates the tracker for `n_envs` environments; times in seconds."""
        self.tolerance_s = tolerance_s
        self.report_delay_s = report_delay_s
        self.last_kinematic = np.full(n_envs, -np.inf)
        self.pending = np.full(n_envs, np.nan)

    def reset(self, mask=None):
        """Forgets the events of the environments in `mask` (all if None), e.g. at episode start."""
        mask = slice(None) if mask is None else mask
        self.last_kinematic[mask] = -np.inf
        self.pending[mask] = np.nan

    def step(self, t, music_beat_s, kinematic_beat_s):
        """Returns r2 (n_envs,) in {-1, +1} for the step ending at time `t` (s)."""
        music = np.asarray(music_beat_s, dtype=float)
        kin = np.asarray(kinematic_beat_s, dtype=float)
        r = np.ones(self.pending.shape)
        has_kin = ~np.isnan(kin)
        # A reported kinematic beat meets the pending music beat if close enough.
        met = has_kin & (np.abs(kin - self.pending) <= self.tolerance_s)
        self.pending[met] = np.nan
        self.last_kinematic[has_kin] = np.maximum(self.last_kinematic[has_kin], kin[has_kin])
        # A new music beat decides a still pending one (missed), then waits itself unless the last
        # kinematic beat already meets it.
        has_music = ~np.isnan(music)
        superseded = has_music & ~np.isnan(self.pending)
        r[superseded] = -1.0
        already_met = np.abs(music - self.last_kinematic) <= self.tolerance_s
        self.pending[has_music] = np.where(already_met[has_music], np.nan, music[has_music])
        # A pending beat whose window (plus the report delay) has closed is missed.
        expired = self.pending + self.tolerance_s + self.report_delay_s < t
        r[expired] = -1.0
        self.pending[expired] = np.nan
        return r


class KinematicBeatStream:
    """Causal, batched kinematic-beat detector: the time of the RF foot's peak G in each contact.

    Call `step(t, g_rf)` at the sampling rate; it returns per environment the time of the peak of
    the contact that just ended (G fell below `threshold`), NaN otherwise. docs/metrics.md
    defines the kinematic beat as the maximum of G_RF within each gait cycle; with one contact per
    cycle the two agree. The report comes at lift-off, i.e. up to one stance after the peak.
    """

    def __init__(self, n_envs, threshold=KINEMATIC_BEAT_THRESHOLD):
        """Creates the detector for `n_envs` environments."""
        self.threshold = threshold
        self.peak_value = np.full(n_envs, -np.inf)
        self.peak_time = np.full(n_envs, np.nan)

    def step(self, t, g_rf):
        """Returns the peak time (s) of the contact that ended at this sample, else NaN (n_envs,)."""
        g = np.asarray(g_rf, dtype=float)
        loaded = g > self.threshold
        higher = loaded & (g > self.peak_value)
        self.peak_value[higher] = g[higher]
        self.peak_time[higher] = t
        ended = ~loaded & ~np.isnan(self.peak_time)
        out = np.where(ended, self.peak_time, np.nan)
        self.peak_value[ended] = -np.inf
        self.peak_time[ended] = np.nan
        return out


# ---------------------------------------------------------------------------------------------
# Locomotion terms of the low-level policy.
# ---------------------------------------------------------------------------------------------

def tracking_lin_vel(lin_vel_xy, lin_vel_cmd_xy, sigma=0.25):
    """Returns exp(-|v_xy - v_cmd|^2 / sigma) (n_envs,), in [0, 1].

    Args:
      lin_vel_xy: base linear velocity in the base (yaw) frame, (n_envs, 2), m/s.
      lin_vel_cmd_xy: commanded (v_x, v_y), (n_envs, 2), m/s.
      sigma: width (m^2/s^2).
    """
    err = np.sum((np.asarray(lin_vel_xy, dtype=float) - lin_vel_cmd_xy) ** 2, axis=-1)
    return np.exp(-err / sigma)


def tracking_yaw_rate(yaw_rate, yaw_rate_cmd, sigma=0.25):
    """Returns exp(-(w_z - w_z,cmd)^2 / sigma) (n_envs,), in [0, 1]; rates in rad/s, sigma in rad^2/s^2."""
    return np.exp(-(np.asarray(yaw_rate, dtype=float) - yaw_rate_cmd) ** 2 / sigma)


def cost_orientation(gravity_base):
    """Returns g_x^2 + g_y^2 of the unit gravity vector in the base frame (n_envs,), in [0, 1]; 0 upright."""
    g = np.asarray(gravity_base, dtype=float)
    return np.sum(g[..., :2] ** 2, axis=-1)


def cost_lin_vel_z(lin_vel_z):
    """Returns v_z^2 of the base (n_envs,), m^2/s^2."""
    return np.asarray(lin_vel_z, dtype=float) ** 2


def cost_ang_vel_xy(ang_vel_xy):
    """Returns w_x^2 + w_y^2 of the base in the base frame (n_envs,), rad^2/s^2."""
    return np.sum(np.asarray(ang_vel_xy, dtype=float) ** 2, axis=-1)


def base_height_reward(base_height, target=0.27, band=0.02, margin=0.08):
    """Returns a tolerance-shaped base-height reward (n_envs,), in [0, 1].

    1 within `band` of `target`, falling (gaussian) to 0.1 at `margin` outside the band (metres).
    The default target is the nominal Go1 trunk height; the task should pass its model's standing height.
    """
    h = np.asarray(base_height, dtype=float)
    return dm_rewards.tolerance(h, bounds=(target - band, target + band), margin=margin,
                                sigmoid="gaussian", value_at_margin=0.1)


def cost_torques(torques):
    """Returns sum_j tau_j^2 (n_envs,), N^2 m^2."""
    return np.sum(np.asarray(torques, dtype=float) ** 2, axis=-1)


def cost_action_rate(action, last_action):
    """Returns sum_j (a_j - a_j,prev)^2 (n_envs,), in squared action units (policy outputs)."""
    return np.sum((np.asarray(action, dtype=float) - last_action) ** 2, axis=-1)


def cost_joint_limits(joint_pos, lower, upper, soft_fraction=0.9):
    """Returns the summed excursion (rad) of the joints beyond their soft limits (n_envs,), >= 0.

    The soft range is the middle `soft_fraction` of [lower, upper] (each (12,) or (n_envs, 12), rad).
    """
    q = np.asarray(joint_pos, dtype=float)
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    mid, half = 0.5 * (lower + upper), 0.5 * (upper - lower) * soft_fraction
    over = np.maximum(0.0, q - (mid + half)) + np.maximum(0.0, (mid - half) - q)
    return np.sum(over, axis=-1)


def cost_foot_slip(foot_vel_xy, foot_contact):
    """Returns sum over feet in contact of |v_foot,xy|^2 (n_envs,), m^2/s^2.

    Args:
      foot_vel_xy: horizontal foot velocities in the world frame, (n_envs, 4, 2), m/s.
      foot_contact: contact flags or weights in [0, 1], (n_envs, 4).
    """
    v2 = np.sum(np.asarray(foot_vel_xy, dtype=float) ** 2, axis=-1)
    return np.sum(np.asarray(foot_contact, dtype=float) * v2, axis=-1)


# ---------------------------------------------------------------------------------------------
# The combiner.
# ---------------------------------------------------------------------------------------------

# Each term: the function and the names of the quantities it takes (keyword arguments of
# `compute_terms`); parameters of the shapes come from the config (see `_term_kwargs`).
TERMS = {
    "tracking_lin_vel": (tracking_lin_vel, ("lin_vel_xy", "lin_vel_cmd_xy")),
    "tracking_yaw_rate": (tracking_yaw_rate, ("yaw_rate", "yaw_rate_cmd")),
    "phase": (phase_reward, ("phi", "grf")),
    "stance_grf": (stance_grf_reward, ("phi", "grf")),
    "swing_grf": (cost_swing_grf, ("phi", "grf")),
    "swing_contact": (cost_swing_contact, ("phi", "grf")),
    "orientation": (cost_orientation, ("gravity_base",)),
    "lin_vel_z": (cost_lin_vel_z, ("lin_vel_z",)),
    "ang_vel_xy": (cost_ang_vel_xy, ("ang_vel_xy",)),
    "base_height": (base_height_reward, ("base_height",)),
    "torques": (cost_torques, ("torques",)),
    "action_rate": (cost_action_rate, ("action", "last_action")),
    "joint_limits": (cost_joint_limits, ("joint_pos", "joint_lower", "joint_upper")),
    "foot_slip": (cost_foot_slip, ("foot_vel_xy", "foot_contact")),
    "rhythm": (rhythm_reward, ("phi_rf", "theta")),
    "reward1": (reward1, ("beat_smoothed", "phi_rf")),
}


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Scales of the named reward terms (0 switches a term off) and the shapes' parameters.

    Frozen: override with `dataclasses.replace(config, phase=1.0)`; a misspelt name raises.
    The defaults are a low-level phase-tracker set after Zhang, Heim et al. (go1_facts.md), with
    r_Phase split into its stance and swing halves.
    """

    tracking_lin_vel: float = 4.0
    """scale of the linear-velocity tracking reward"""
    tracking_yaw_rate: float = 2.0
    """scale of the yaw-rate tracking reward"""
    phase: float = 0.0
    """scale of r_Phase as one term (use either this or stance_grf / swing_grf)"""
    stance_grf: float = 5.0
    """scale of the stance half of r_Phase (rewards load in stance)"""
    swing_grf: float = -5.0
    """scale of the swing half of r_Phase (penalizes load in swing)"""
    swing_contact: float = 0.0
    """scale of the swing-contact cost (any foot on the ground in swing)"""
    orientation: float = -1.0
    """scale of the tilt cost (gravity xy in the base frame)"""
    lin_vel_z: float = 0.0
    """scale of the vertical-velocity cost"""
    ang_vel_xy: float = 0.0
    """scale of the roll/pitch-rate cost"""
    base_height: float = 1.5
    """scale of the base-height reward"""
    torques: float = -5e-7
    """scale of the torque cost"""
    action_rate: float = -0.01
    """scale of the action-rate cost"""
    joint_limits: float = 0.0
    """scale of the soft joint-limit cost"""
    foot_slip: float = 0.0
    """scale of the foot-slip cost"""
    rhythm: float = 0.0
    """scale of r_Rhythm (high level)"""
    reward1: float = 0.0
    """scale of Reward1 (high-level ablation)"""
    tracking_sigma: float = 0.25
    """width of both tracking exponentials (squared units of the velocity)"""
    base_height_target: float = 0.27
    """trunk height at which the base-height reward is 1 (m)"""
    base_height_band: float = 0.02
    """half-width of the band of full base-height reward (m)"""
    base_height_margin: float = 0.08
    """distance outside the band at which the base-height reward is 0.1 (m)"""
    joint_soft_fraction: float = 0.9
    """middle fraction of each joint range without cost"""
    rhythm_sigma: float = RHYTHM_SIGMA
    """sharpness of r_Rhythm"""

    def scales(self):
        """Returns {term name: scale} for every term in `TERMS`."""
        return {name: getattr(self, name) for name in TERMS}


def _term_kwargs(config, name):
    """Returns the config-given shape parameters of term `name`."""
    if name in ("tracking_lin_vel", "tracking_yaw_rate"):
        return {"sigma": config.tracking_sigma}
    if name == "base_height":
        return {"target": config.base_height_target, "band": config.base_height_band,
                "margin": config.base_height_margin}
    if name == "joint_limits":
        return {"soft_fraction": config.joint_soft_fraction}
    if name == "rhythm":
        return {"sigma": config.rhythm_sigma}
    return {}


def compute_terms(config, **quantities):
    """Returns {name: scale * term} (each (n_envs,)) for every term whose scale is non-zero.

    The keyword arguments are the quantities named in `TERMS` (only those the active terms need);
    a missing one raises KeyError naming the term, an unknown one raises TypeError.
    """
    known = {q for _, args in TERMS.values() for q in args}
    unknown = set(quantities) - known
    if unknown:
        raise TypeError(f"unknown reward quantities {sorted(unknown)}; known: {sorted(known)}")
    terms = {}
    for name, scale in config.scales().items():
        if scale == 0.0:
            continue
        fn, args = TERMS[name]
        missing = [a for a in args if a not in quantities]
        if missing:
            raise KeyError(f"reward term {name!r} needs quantities {missing}")
        value = fn(*(quantities[a] for a in args), **_term_kwargs(config, name))
        terms[name] = scale * np.asarray(value, dtype=float)
    return terms


def total(terms):
    """Returns the sum of the scaled terms (n_envs,) (0 when there are none)."""
    return sum(terms.values()) if terms else np.zeros(())
