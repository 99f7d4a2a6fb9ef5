"""The high-level phase-modulation task: a frozen phase tracker walks while a modulator nudges its
oscillators' frequency so that the RF footfall lands on the music's beats.

The paper's stage 2 (section III-D). Every 50 ms (20 Hz) the modulator observes the music and the
oscillators and outputs delta_omega; the oscillators then run at omega_tilde = omega_m + delta_omega
for the next five low-level steps (100 Hz policy, 500 Hz physics, 1 kHz oscillators), during which
the frozen low-level policy (`mw_lib.policies.low_level.LowLevelPolicy`) walks at 0.8 m/s.

Observation (11, docs/conventions.md, observations), in this order:
  step_frequency (1): the music tempo as the folded stepping frequency f_m = fold * tempo / 60 Hz
      (one RF footfall per folded beat), scaled to (f_m - 2.5) / 1.5 so that the trained range
      [1, 4] Hz maps onto [-1, 1];
  music_phase (2): (cos theta, sin theta), theta = 3 pi / 2 on every (folded) beat;
  oscillator_phases (8): (cos phi_i, sin phi_i) per leg, RF, LF, RH, LH (as the low level sees them).
Action (1): a in [-1, 1]; delta_omega = DELTA_OMEGA_MAX * a (rad/s).

Footfall-phase calibration: docs/conventions.md puts the RF kinematic beat (peak G_RF) at phi = 3 pi / 2,
but a trained low level puts it where its gait does (ours: soon after touchdown, phi ~ 3.3-3.6
rad). With a calibration table (`ModulationConfig.kinematic_phase_*`, measured on the frozen low
level by `mw_lib.evaluation.rhythm.calibrate_kinematic_phase`), the observed music phase and the phase-based
rewards use theta + shift(f_m), shift = phi_kinematic(f_m) - 3 pi / 2, so that aligning the phase
rings puts the footfall, not phi_RF = 3 pi / 2, on the beat. Without a table the shift is 0.

Rewards (one selected by `ModulationConfig.reward`, averaged over the five 10-ms steps of a
high-level step): 'rhythm' r_Rhythm on the RF phase against theta; 'reward1' (paper eq. 9) on the
RF phase at the smoothed beats; 'reward2' (eq. 10), -1 per music beat with no kinematic beat
within 70 ms, from the simulated G_RF at 500 Hz (`rewards.KinematicBeatStream`, `Reward2Stream`).
Every reward has the same smoothness cost subtracted, `delta_omega_rate_cost` x the squared change
of the command between high-level steps (and, off by default, `delta_omega_cost` x delta_omega^2);
the oscillators run at the command averaged over one step period of the music
(`DeltaOmegaFilter`, DELTA_OMEGA_FILTER_CYCLES).
An optional potential-based shaping of the rhythm reward (PHASE_POTENTIAL_SCALE) is off.
Neither is in the paper; see the constants for why.

`BatchedPhaseModulation` steps n robots together on a `BatchedPhaseTracking`;
`PhaseModulationVecEnv` puts it behind SB3's VecEnv (auto-reset on random music segments);
`phase_modulation()` returns one robot as a `dm_env.Environment` (OrderedDict observations).
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np

from mw_lib import oscillator as osc
from mw_lib.errors import ObservationError
from mw_lib.conventions import MUSIC_LEG, REWARDS  # noqa: F401 (REWARDS re-exported)
from mw_lib.go1 import constants as c
from mw_lib.music.bank import MUSIC_FPS, MusicBank, fold_beats  # noqa: F401 (re-exported)
from mw_lib.tasks import phase_tracking
from mw_lib.tasks import rewards
from mw_lib.tasks.phase_tracking import NO_RANDOMIZATION, N_SUBSTEPS, BatchedPhaseTracking
from mw_lib.tasks.vec_env import BatchedTaskVecEnv
from mw_lib.paper import TEST_VX_MPS

OBSERVATION_LAYOUT = collections.OrderedDict([
    ("step_frequency", 1),
    ("music_phase", 2),
    ("oscillator_phases", 8),
])
OBSERVATION_SIZE = sum(OBSERVATION_LAYOUT.values())  # 11
ACTION_SIZE = 1
# Frames per second of the music features (one frame per 10-ms low-level step).
# Period of the modulator (s): 20 Hz.
HIGH_LEVEL_DT = 0.05
# Low-level (10 ms) steps per high-level step.
LOW_STEPS_PER_HIGH = int(round(HIGH_LEVEL_DT / c.CONTROL_TIMESTEP))  # 5
# Largest |delta_omega| (rad/s). +-3 rad/s is +-0.48 Hz: it pulls a half-cycle phase error (pi rad)
# in 1.05 s, a tenth of a 10-s segment, while keeping omega_tilde within about 30 % of omega_m over
# the 1.5-3.7 Hz that most music folds into (omega_tilde is clipped to the trained 1-4 Hz). It was
# 2 rad/s (1.6 s per half cycle): with the cycle-mean filter below, a validation probe at 2 rad/s
# still dithered for seconds when it started in antiphase (omega_std 0.15 rad/s on one track),
# one at 3 rad/s pulled in on every track (results/tables/modulator_probes.md, cyc1_b2 / cyc1_b3).
DELTA_OMEGA_MAX = 3.0
# Scale of the delta_omega rate cost (per (rad/s)^2 of change of the command per 50-ms step).
# Without it r_Rhythm teaches the modulator to cancel the oscillators' own speed ripple within each
# cycle (the GRF feedback speeds phi up after touchdown and slows it before lift-off): in a probe the
# RF phase followed theta closely but omega_tilde rippled at the step frequency with a std of
# 0.3-0.5 rad/s. It was 1.0 until the cycle-mean filter below took over the ripple; the cost also
# flattens the command wherever the phase error ripples, which is worst at the unstable zero of the
# correction (a steep crossing there means a large command ripple): with 1.0, modulators that start
# near it lingered for seconds (0-5 of 40 validation starts per seed over 0.05 s). At 0.25, with the
# relative-phase network (`mw_lib.policies.modulator_network`), seeds 1-3 pulled in from every validation
# start (worst dt_max 0.013-0.028 s, results/tables/modulator_probes.md rel_rate025_s*, and
# modulator_selection.md), for a mean omega_std of 0.013-0.014 rad/s instead of 0.010-0.051; either
# change alone was not consistent over seeds (the ablation is in `mw_lib.policies.modulator_network`).
DELTA_OMEGA_RATE_COST = 0.25
# Time constant (s) of a first-order low-pass between the modulator's command and the oscillators
# (0: none). A proportional correction of the phase error ripples with it (the error itself ripples
# within each cycle); the rate cost weighs a ripple at f_m by (2 pi f_m 50 ms)^2, only 0.22 at
# 1.5 Hz, so slow gaits rippled most (omega_std 0.25 rad/s at 1.5 Hz with the rate cost alone). A
# 0.25-s low-pass (the previous default) attenuated the ripple at 1.5-3 Hz 2.6-4.8 times (validation
# omega_std <= 0.053 rad/s); the cycle-mean filter below removes it instead, so this stage is off.
DELTA_OMEGA_FILTER_S = 0.0
# Length of a moving average of the command, in step periods of the music (0: none). One period
# (1 / f_m) has zeros at f_m and its harmonics: the within-cycle ripple of the correction averages
# out at every tempo, where a fixed low-pass is 0.4 cycles long at 1.5 Hz and 0.75 at 3 Hz. Delay:
# half a cycle (0.14-0.33 s). Validation probes (results/tables/modulator_probes.md): omega_std
# <= 0.013 rad/s and dt_max <= 0.013 s on all five tracks (cyc1_b3), against <= 0.053 rad/s and
# 0.016 s with the 0.25-s low-pass. Neither filter is in the paper (section III-D names no
# regularizer); action filters of this kind are common in sim-to-real locomotion.
DELTA_OMEGA_FILTER_CYCLES = 1.0
# Scale of an effort cost delta_omega^2 (off). Tried against the ripple: it also slows the pull-in
# from antiphase (dt_max 0.24-0.29 s on a validation track), so the filter does the job instead.
DELTA_OMEGA_COST = 0.0
# Music phase jumps while training (a robustness augmentation, not in the paper): with this
# probability per episode the music skips ahead, once, by a random fraction PHASE_JUMP_FRACTION of a
# beat period at a random time in PHASE_JUMP_WINDOW_S (s after the episode's start). A phase error
# near antiphase otherwise occurs only in the first second of an episode that happens to start
# there, so the modulator rarely learned to leave it: one probe sat near the unstable point for 3 s
# on a held-out track before pulling in. A jump also rehearses what a tracker's irregular beats do
# to real music. Off: two probes with jumps in half / all episodes (cyc1_b3_jump05, cyc1_b3_jump10 in
# results/tables/modulator_probes.md) lingered near antiphase from more validation starts, not
# fewer, and locked 5-10 ms further from the beat.
PHASE_JUMP_PROB = 0.0
PHASE_JUMP_FRACTION = (0.25, 0.75)
PHASE_JUMP_WINDOW_S = (3.0, 7.0)
# Scale of a potential-based shaping of r_Rhythm (0: none, the default): gamma Phi(s') - Phi(s)
# with Phi = -scale |phase error| / pi (`rewards.phase_error_potential`), gamma the PPO discount.
# r_Rhythm is nearly flat far from the beat (0.018 in antiphase, 0.024 half a radian from it, sigma
# 1), and every unshaped seed had start phases from which it lingered near the unstable antiphase
# point for seconds; the potential gives the same pull per radian everywhere and, being
# potential-based, leaves r_Rhythm's optimal policy as it is. Tried at scale 1 on seeds 1 and 2
# (results/tables/modulator_probes.md, pot1_s1 / pot1_s2): worst validation dt_max 0.186 / 0.065 s
# against 0.028 / 0.096 s unshaped (same seeds), no consistent gain, so it is off. It would shape
# the rhythm reward only: the potential reads the phase error, which Reward1 and Reward2 must not
# be given.
PHASE_POTENTIAL_SCALE = 0.0
PHASE_POTENTIAL_GAMMA = 0.995
# Forward-velocity command of every rhythm experiment (m/s).
VX_MPS = TEST_VX_MPS
# Centre and half-width (Hz) of the step-frequency observation's scaling.
FREQ_OBS_CENTER_HZ = 0.5 * (osc.FREQ_MIN_HZ + osc.FREQ_MAX_HZ)
FREQ_OBS_HALF_RANGE_HZ = 0.5 * (osc.FREQ_MAX_HZ - osc.FREQ_MIN_HZ)
# Index of the oscillator bound to the music (RF).
RF = MUSIC_LEG


@dataclasses.dataclass(frozen=True)
class ModulationConfig:
    """Configuration of the phase-modulation task (reward, action bound, episode, low-level DR)."""

    reward: str = "rhythm"
    """which reward trains the modulator: 'rhythm', 'reward1' or 'reward2'"""
    rhythm_sigma: float = rewards.RHYTHM_SIGMA
    """sharpness sigma of r_Rhythm = exp(-sigma |obs(phi_RF) - obs(theta)|^2)"""
    delta_omega_max: float = DELTA_OMEGA_MAX
    """bound of |delta_omega| (rad/s)"""
    vx_mps: float = VX_MPS
    """forward-velocity command of the low level (m/s)"""
    segment_seconds: float = 10.0
    """episode length: one music segment (s)"""
    low_level_randomization: bool = True
    """keep the low level's domain randomization (friction, mass, motor strength, latency,
    sensor noise, pushes) while the modulator trains; evaluation always switches it off"""
    reward2_tolerance_s: float = rewards.REWARD2_TOLERANCE_S
    """Reward2: a kinematic beat within this many seconds meets a music beat"""
    delta_omega_rate_cost: float = DELTA_OMEGA_RATE_COST
    """scale of the cost (delta_omega_t - delta_omega_{t-1})^2 (rad^2/s^2) subtracted from every
    reward: a smoothness term like legged_gym's action rate, against corrections within a cycle"""
    delta_omega_cost: float = DELTA_OMEGA_COST
    """scale of the cost delta_omega_t^2 (rad^2/s^2) subtracted from every reward: an effort term
    that keeps the modulator's correction to what the phase error needs, at every frequency"""
    delta_omega_filter_s: float = DELTA_OMEGA_FILTER_S
    """time constant (s) of a first-order low-pass between the modulator's command and the
    oscillators (0: none); the rate cost applies to the command, omega_tilde to the filtered value"""
    delta_omega_filter_cycles: float = DELTA_OMEGA_FILTER_CYCLES
    """length of a moving average of the command, in step periods of the music (0: none); runs
    before the low-pass (`DeltaOmegaFilter`)"""
    phase_potential_scale: float = PHASE_POTENTIAL_SCALE
    """scale of the potential-based shaping of r_Rhythm (rhythm reward only; 0: none)"""
    phase_potential_gamma: float = PHASE_POTENTIAL_GAMMA
    """discount of the shaping term gamma Phi(s') - Phi(s) (the PPO discount)"""
    phase_jump_prob: float = PHASE_JUMP_PROB
    """probability per episode of one music phase jump (a skip ahead by PHASE_JUMP_FRACTION of a
    beat period at a time in PHASE_JUMP_WINDOW_S); evaluation switches it off"""
    kinematic_phase_hz: tuple = ()
    """footfall-phase calibration: step frequencies (Hz) of the table below (empty: none)"""
    kinematic_phase_rad: tuple = ()
    """... the RF oscillator phase at which the low level's kinematic beat (peak G_RF) falls at each
    frequency; the phase-based rewards and the observed music phase are shifted by its difference
    to 3 pi / 2, so that the kinematic beat, not phi_RF = 3 pi / 2, lands on the beat"""

    def __post_init__(self):
        if len(self.kinematic_phase_hz) != len(self.kinematic_phase_rad):
            raise ValueError("kinematic_phase_hz and kinematic_phase_rad must have the same length")
        if self.reward not in REWARDS:
            raise ValueError(f"reward must be one of {REWARDS}, got {self.reward!r}")
        if not 0.0 <= self.phase_jump_prob <= 1.0:
            raise ValueError(f"phase_jump_prob must be in [0, 1], got {self.phase_jump_prob}")
        if self.delta_omega_max <= 0:
            raise ValueError(f"delta_omega_max must be positive, got {self.delta_omega_max}")


class DeltaOmegaFilter:
    """The filter between the modulator's command and the oscillators, one state per robot (the
    training task and the real-time controller both run it).

    Two stages, each optional: a moving average of the command over `delta_omega_filter_cycles`
    step periods of the music (window 1 / f_m: a boxcar exactly one gait cycle long has zeros at
    f_m and its harmonics, so a correction that ripples within each cycle averages out at every
    tempo, with a delay of half a cycle), then a first-order low-pass with time constant
    `delta_omega_filter_s`. With both 0 the oscillators run at the command.
    """

    def __init__(self, n: int, config: ModulationConfig):
        self.cycles = float(config.delta_omega_filter_cycles)
        tau = float(config.delta_omega_filter_s)
        self.alpha = 1.0 if tau <= 0 else 1.0 - np.exp(-HIGH_LEVEL_DT / tau)
        # The longest window: `cycles` periods at the lowest step frequency, in 50-ms samples.
        n_hist = int(np.ceil(self.cycles / (osc.FREQ_MIN_HZ * HIGH_LEVEL_DT))) + 1 if self.cycles > 0 else 1
        self.history = np.zeros((n, n_hist))  # past commands (rad/s), newest first
        self.applied = np.zeros(n)  # the filter's output (rad/s)

    def reset(self, idx=None) -> None:
        """Forgets the commands of robots `idx` (all by default): they start from delta_omega = 0."""
        idx = slice(None) if idx is None else idx
        self.history[idx] = 0.0
        self.applied[idx] = 0.0

    def window_samples(self, step_freq_hz) -> np.ndarray:
        """Returns the moving-average window (50-ms samples, fractional) at step frequencies f_m."""
        f = np.maximum(np.asarray(step_freq_hz, dtype=float), osc.FREQ_MIN_HZ)
        return np.clip(self.cycles / (f * HIGH_LEVEL_DT), 1.0, self.history.shape[1])

    def __call__(self, command, step_freq_hz) -> np.ndarray:
        """Takes one 50-ms step with the modulator's `command` (n,) rad/s at the music's step
        frequencies `step_freq_hz` (n,) Hz; returns the delta_omega (n,) the oscillators run at."""
        command = np.broadcast_to(np.asarray(command, dtype=float), self.applied.shape)
        if self.cycles > 0:
            self.history = np.roll(self.history, 1, axis=1)
            self.history[:, 0] = command
            length = np.broadcast_to(self.window_samples(step_freq_hz), self.applied.shape)
            # Weight 1 for the newest floor(L) samples and the fraction left for the next one: the
            # weights sum to L, so a constant command passes unchanged.
            weights = np.clip(length[:, None] - np.arange(self.history.shape[1])[None, :], 0.0, 1.0)
            command = np.sum(self.history * weights, axis=1) / length
        self.applied = self.applied + self.alpha * (command - self.applied)
        return self.applied.copy()


def phase_shift(config: ModulationConfig, step_freq_hz) -> np.ndarray:
    """Returns the footfall-phase calibration (rad) at step frequencies f (Hz): the RF phase of the
    kinematic beat minus 3 pi / 2 (0 without a calibration table). The task compares phi_RF with
    theta + shift, so that a phase-aligned gait puts its GRF peak on the beat."""
    f = np.asarray(step_freq_hz, dtype=float)
    if not config.kinematic_phase_hz:
        return np.zeros_like(f)
    hz = np.asarray(config.kinematic_phase_hz, dtype=float)
    rad = np.unwrap(np.asarray(config.kinematic_phase_rad, dtype=float))
    return np.interp(f, hz, rad) - rewards.BEAT_PHASE


def observation_index(name: str) -> slice:
    """Returns the slice of the flat 11-element observation holding `name`."""
    return phase_tracking.observation_index(name, OBSERVATION_LAYOUT)


def scale_step_frequency(freq_hz):
    """Returns the observed step frequency (f - 2.5) / 1.5 for f in Hz ([1, 4] Hz -> [-1, 1])."""
    return (np.asarray(freq_hz, dtype=float) - FREQ_OBS_CENTER_HZ) / FREQ_OBS_HALF_RANGE_HZ


def modulator_observation(step_freq_hz, theta, phi) -> np.ndarray:
    """Returns the 11-element observations (n, 11) from f_m (n,) Hz, theta (n,) and phi (n, 4) rad."""
    f = np.atleast_1d(np.asarray(step_freq_hz, dtype=float))
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    phi = np.atleast_2d(np.asarray(phi, dtype=float))
    return np.concatenate([scale_step_frequency(f)[:, None], np.cos(theta)[:, None],
                           np.sin(theta)[:, None], osc.observation(phi)], axis=-1)


def check_observation(obs: np.ndarray) -> np.ndarray:
    """Returns `obs` as a float array (n, 11) or raises ObservationError naming what is wrong."""
    return phase_tracking.check_observation(obs, OBSERVATION_LAYOUT, "a modulator observation")


# ---------------------------------------------------------------------------------------------
# Music the task plays: concatenated tracks at 100 fps.
# ---------------------------------------------------------------------------------------------

# ---------------------------------------------------------------------------------------------
# The batched task.
# ---------------------------------------------------------------------------------------------

class BatchedPhaseModulation:
    """`n_envs` robots with frozen low-level policies and a 20-Hz modulator each, stepped together.

    No auto-reset: `step` returns terminated (a fall) / truncated (end of the segment) flags and the
    caller resets with `reset(idx)`.
    """

    def __init__(self, low_policy, bank: MusicBank, n_envs: int,
                 config: ModulationConfig = ModulationConfig(), seed: int = 0, n_threads: int = 1):
        self.low_policy = low_policy
        self.bank = bank
        self.config = config
        self.n = n_envs
        task_cfg = dataclasses.replace(low_policy.task_config,
                                       episode_seconds=config.segment_seconds + 1.0)
        if not config.low_level_randomization:
            task_cfg = dataclasses.replace(task_cfg, randomization=NO_RANDOMIZATION)
        self.low = BatchedPhaseTracking(n_envs, task_cfg, seed=seed, n_threads=n_threads)
        self.random = self.low.random
        self.segment_frames = int(round(config.segment_seconds * MUSIC_FPS))
        # Frames a phase jump may skip (at most PHASE_JUMP_FRACTION[1] of the longest beat period):
        # a segment is drawn that much shorter than its track so that a jump stays inside it.
        self.max_jump_frames = (int(np.ceil(PHASE_JUMP_FRACTION[1] * MUSIC_FPS / osc.FREQ_MIN_HZ))
                                if config.phase_jump_prob > 0 else 0)
        self.jump_step = np.full(n_envs, -1)  # high-level step of each episode's jump (-1: none)
        self._potential = np.zeros(n_envs)  # shaping potential Phi at the last observation
        self.episode_steps = int(round(config.segment_seconds / HIGH_LEVEL_DT))
        self.start = np.zeros(n_envs, dtype=int)
        self.steps = np.zeros(n_envs, dtype=int)
        self.delta_omega = np.zeros(n_envs)
        self.delta_omega_command = np.zeros(n_envs)
        self._filter = DeltaOmegaFilter(n_envs, config)
        self.omega_tilde = np.zeros(n_envs)
        self._low_obs = np.zeros((n_envs, 53))
        self._kinematic = rewards.KinematicBeatStream(n_envs)
        # The kinematic-beat detector runs on one clock for all environments (s since construction);
        # `_episode_t0` is that clock at each environment's reset.
        self._clock = 0.0
        self._episode_t0 = np.zeros(n_envs)
        self._reward2 = rewards.Reward2Stream(n_envs, tolerance_s=config.reward2_tolerance_s)
        self.last_terms: dict = {}

    # --- time and music ---------------------------------------------------------------------
    def frame(self) -> np.ndarray:
        """Returns the current music frame of each environment (n,): segment start + 10-ms steps."""
        return self.start + self.low.core.steps

    def time_s(self) -> np.ndarray:
        """Returns the episode time of each environment (n,), s."""
        return self.low.core.steps * c.CONTROL_TIMESTEP

    def _music(self, frame):
        f = np.minimum(frame, len(self.bank) - 1)
        return self.bank.step_freq_hz[f], self.bank.theta[f], self.bank.beat_smoothed[f]

    # --- episode ----------------------------------------------------------------------------
    def reset(self, idx=None, starts=None) -> np.ndarray:
        """Resets environments `idx` (all by default) onto music segments starting at frames
        `starts` (random by default); returns the observations of all (n, 11)."""
        idx = np.arange(self.n) if idx is None else np.asarray(idx, dtype=int)
        if starts is None:
            starts = self.bank.sample_starts(len(idx), self.segment_frames + self.max_jump_frames,
                                             self.random)
        self.start[idx] = starts
        self.jump_step[idx] = -1
        if self.config.phase_jump_prob > 0:
            lo, hi = (int(round(w / HIGH_LEVEL_DT)) for w in PHASE_JUMP_WINDOW_S)
            jumps = self.random.random(len(idx)) < self.config.phase_jump_prob
            self.jump_step[idx] = np.where(jumps, self.random.integers(lo, hi, len(idx)), -1)
        self._low_obs = self.low.reset(idx)
        freq, _, _ = self._music(self.start[idx])
        self.low.set_commands(self.config.vx_mps, freq, idx)
        self._low_obs[idx] = self.low.observe()[idx]
        self.steps[idx] = 0
        self.delta_omega[idx] = 0.0
        self.delta_omega_command[idx] = 0.0
        self._filter.reset(idx)
        self.omega_tilde[idx] = 2 * np.pi * self.low.core.freq_hz[idx]
        self._episode_t0[idx] = self._clock
        self._kinematic.peak_value[idx] = -np.inf
        self._kinematic.peak_time[idx] = np.nan
        mask = np.zeros(self.n, dtype=bool)
        mask[idx] = True
        self._reward2.reset(mask)
        if self.config.phase_potential_scale:
            self._potential[idx] = self._phase_potential()[idx]
        return self.observe()

    def observe(self) -> np.ndarray:
        """Returns the 11-element observations (n, 11) at the current time."""
        freq, theta, _ = self._music(self.frame())
        return modulator_observation(freq, theta + phase_shift(self.config, freq), self.low.core.phi)

    def step(self, action: np.ndarray, record: bool = False):
        """Advances every environment by one high-level step (50 ms: 5 low-level steps).

        Returns (obs (n, 11), reward (n,), terminated (n,), truncated (n,)); with `record`, also a
        dict: 'grf' (n, 25, 4) and 'phi' (n, 25, 4) at 500 Hz, 'base_height' (n, 25),
        'qpos' (n, 5, nq) after each low-level step, 'omega_tilde' (n,) rad/s applied.
        """
        action = np.asarray(action, dtype=float).reshape(-1)
        if action.shape != (self.n,):
            raise ObservationError(f"expected {self.n} modulator actions, got shape {np.shape(action)}")
        cfg = self.config
        freq, _, _ = self._music(self.frame())
        previous = self.delta_omega_command
        self.delta_omega_command = cfg.delta_omega_max * np.clip(action, -1.0, 1.0)
        self.delta_omega = self._filter(self.delta_omega_command, freq)
        f_tilde = osc.modulated_frequency_hz(freq, self.delta_omega)
        self.omega_tilde = 2 * np.pi * f_tilde
        self.low.core.set_frequency(f_tilde)
        t_before = self.time_s()
        terminated = np.zeros(self.n, dtype=bool)
        rhythm = np.zeros(self.n)
        r1 = np.zeros(self.n)
        kin_report = np.full(self.n, np.nan)
        trace = collections.defaultdict(list) if record else None
        need_kin = cfg.reward == "reward2"
        physics_dt = c.PHYSICS_TIMESTEP
        for _ in range(LOW_STEPS_PER_HIGH):
            out = self.low.step(self.low_policy(self._low_obs), record=record or need_kin)
            self._low_obs = out[0]
            terminated |= out[2]
            f_now, theta, smooth = self._music(self.frame())
            shift = phase_shift(cfg, f_now)
            phi_rf = self.low.core.phi[:, RF]
            rhythm += rewards.rhythm_reward(phi_rf, theta + shift, cfg.rhythm_sigma) / LOW_STEPS_PER_HIGH
            r1 += rewards.reward1(smooth, phi_rf - shift) / LOW_STEPS_PER_HIGH
            if need_kin or record:
                rec = out[4]
                if need_kin:
                    for k in range(N_SUBSTEPS):
                        report = self._kinematic.step(self._clock + (k + 1) * physics_dt,
                                                      rec["grf"][:, k, RF])
                        kin_report = np.where(np.isnan(report), kin_report,
                                              report - self._episode_t0)
                if record:
                    for key in ("grf", "phi", "base_height"):
                        trace[key].append(rec[key])
                    trace["qpos"].append(self.low.qpos.copy())
            self._clock += c.CONTROL_TIMESTEP
        terms = {"rhythm": rhythm, "reward1": r1}
        if need_kin:
            terms["reward2"] = self._reward2.step(self.time_s(), self._music_beat(t_before), kin_report)
        reward = terms[cfg.reward].copy()
        if cfg.phase_potential_scale and cfg.reward == "rhythm":
            potential = np.where(terminated, 0.0, self._phase_potential())
            terms["phase_potential"] = cfg.phase_potential_gamma * potential - self._potential
            self._potential = potential
            reward += terms["phase_potential"]
        if cfg.delta_omega_rate_cost:
            terms["delta_omega_rate"] = -cfg.delta_omega_rate_cost * (self.delta_omega_command - previous) ** 2
            reward += terms["delta_omega_rate"]
        if cfg.delta_omega_cost:
            terms["delta_omega"] = -cfg.delta_omega_cost * self.delta_omega ** 2
            reward += terms["delta_omega"]
        self.last_terms = terms
        self.steps += 1
        if cfg.phase_jump_prob > 0:
            self._phase_jumps()
        truncated = (self.steps >= self.episode_steps) & ~terminated
        obs = self.observe()
        if record:
            rec = {k: np.concatenate(v, axis=1) if k != "qpos" else np.stack(v, axis=1)
                   for k, v in trace.items()}
            rec["omega_tilde"] = self.omega_tilde.copy()
            return obs, reward, terminated, truncated, rec
        return obs, reward, terminated, truncated

    def _phase_potential(self) -> np.ndarray:
        """Returns the shaping potential of every environment now (n,)."""
        freq, theta, _ = self._music(self.frame())
        return rewards.phase_error_potential(self.low.core.phi[:, RF], theta + phase_shift(self.config, freq),
                                             self.config.phase_potential_scale)

    def _phase_jumps(self) -> None:
        """Skips the music of the environments whose jump is due ahead by a random fraction of a
        beat period (their music phase jumps; tempo, robot and oscillators carry on)."""
        due = np.flatnonzero(self.steps == self.jump_step)
        if due.size == 0:
            return
        freq, _, _ = self._music(self.frame()[due])
        fraction = self.random.uniform(*PHASE_JUMP_FRACTION, due.size)
        self.start[due] += np.round(fraction * MUSIC_FPS / freq).astype(int)

    def _music_beat(self, t_before) -> np.ndarray:
        """Returns the episode time of a step beat in (t_before, now] per environment, else NaN."""
        beats = self.bank.beat_times
        seg0 = self.start / MUSIC_FPS
        lo = np.searchsorted(beats, seg0 + t_before, side="right")
        hi = np.searchsorted(beats, seg0 + self.time_s(), side="right")
        has = hi > lo
        return np.where(has, beats[np.maximum(hi - 1, 0)] - seg0, np.nan)


# ---------------------------------------------------------------------------------------------
# SB3 adapter.
# ---------------------------------------------------------------------------------------------

def make_vec_env(low_policy, bank: MusicBank, n_envs: int, config: ModulationConfig = ModulationConfig(),
                 seed: int = 0, n_threads: int = 2):
    """Returns a `PhaseModulationVecEnv` (SB3 VecEnv, auto-reset on random segments)."""
    return PhaseModulationVecEnv(low_policy, bank, n_envs, config, seed, n_threads)


class PhaseModulationVecEnv(BatchedTaskVecEnv):
    """`n_envs` modulated robots behind SB3's VecEnv interface, with auto-reset.

    `infos[i]` carries 'terminal_observation', 'TimeLimit.truncated' and 'episode' at episode ends
    (mw_lib.tasks.vec_env.BatchedTaskVecEnv); the task takes delta_omega / bound as a (n,) array.
    """

    def __init__(self, low_policy, bank: MusicBank, n_envs: int,
                 config: ModulationConfig = ModulationConfig(), seed: int = 0, n_threads: int = 2):
        import gymnasium as gym

        task = BatchedPhaseModulation(low_policy, bank, n_envs, config, seed=seed, n_threads=n_threads)
        super().__init__(task, gym.spaces.Box(-np.inf, np.inf, (OBSERVATION_SIZE,), np.float32),
                         gym.spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32), seed)
        self._action_shape = (n_envs,)


# ---------------------------------------------------------------------------------------------
# dm_env front end (one robot).
# ---------------------------------------------------------------------------------------------

def phase_modulation(low_policy, bank: MusicBank, config: ModulationConfig = ModulationConfig(),
                     seed: int = 0):
    """Returns the phase-modulation task for one robot as a `dm_env.Environment`."""
    return PhaseModulationEnvironment(low_policy, bank, config, seed)


def _dm_env_base():
    import dm_env

    return dm_env.Environment


class PhaseModulationEnvironment(_dm_env_base()):
    """One modulated robot behind the dm_env interface: observations are an OrderedDict in
    OBSERVATION_LAYOUT order, the action is delta_omega / bound in [-1, 1], one step is 50 ms.
    A fall ends the episode with discount 0; the end of the segment with discount 1."""

    def __init__(self, low_policy, bank: MusicBank, config: ModulationConfig = ModulationConfig(),
                 seed: int = 0):
        self.task = BatchedPhaseModulation(low_policy, bank, 1, config, seed=seed)
        self._needs_reset = True

    def _observation(self, flat):
        out = collections.OrderedDict()
        for name, size in OBSERVATION_LAYOUT.items():
            out[name] = flat[0, observation_index(name)].copy()
        return out

    def reset(self, start=None):
        import dm_env

        self._needs_reset = False
        starts = None if start is None else np.array([int(start)])
        return dm_env.restart(self._observation(self.task.reset(starts=starts)))

    def step(self, action):
        import dm_env

        if self._needs_reset:
            return self.reset()
        obs, reward, terminated, truncated = self.task.step(np.asarray(action, float).reshape(1))
        observation = self._observation(obs)
        if terminated[0]:
            self._needs_reset = True
            return dm_env.termination(float(reward[0]), observation)
        if truncated[0]:
            self._needs_reset = True
            return dm_env.truncation(float(reward[0]), observation)
        return dm_env.transition(float(reward[0]), observation)

    def observation_spec(self):
        from dm_env import specs

        return collections.OrderedDict(
            (name, specs.Array((size,), float, name=name)) for name, size in OBSERVATION_LAYOUT.items())

    def action_spec(self):
        from dm_env import specs

        return specs.BoundedArray((ACTION_SIZE,), float, minimum=-1.0, maximum=1.0,
                                  name="delta_omega_over_bound")


# ---------------------------------------------------------------------------------------------
# Defaults for `mw_lib.tasks.load("phase_modulation")` and gymnasium.
# ---------------------------------------------------------------------------------------------

def _default_low_and_bank(low_policy=None, bank=None):
    """The shipped sim-G low level and the modulator's validation bank, unless given."""
    if low_policy is None:
        from mw_lib.policies.registry import load_low_level

        low_policy = load_low_level("sim")
    if bank is None:
        from mw_lib.music.training_music import validation_bank

        bank = validation_bank()
    return low_policy, bank


def phase_modulation_default(low_policy=None, bank=None, config: ModulationConfig = ModulationConfig(),
                             seed: int = 0):
    """`phase_modulation` with the shipped low level and the validation bank by default."""
    low_policy, bank = _default_low_and_bank(low_policy, bank)
    return phase_modulation(low_policy, bank, config, seed)


def _gym_env_base():
    import gymnasium as gym

    return gym.Env


class PhaseModulationGymEnv(_gym_env_base()):
    """One modulated robot as a gymnasium environment: the flat 11-element observation, the
    action delta_omega / bound in [-1, 1], 50 ms a step (defaults: the shipped low level and the
    modulator's validation bank)."""

    metadata = {"render_modes": []}

    def __init__(self, low_policy=None, bank=None, config: ModulationConfig = ModulationConfig(),
                 seed: int = 0):
        import gymnasium as gym

        self.low_policy, self.bank = _default_low_and_bank(low_policy, bank)
        self.config = config
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBSERVATION_SIZE,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32)
        self.task = BatchedPhaseModulation(self.low_policy, self.bank, 1, config, seed=seed)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self.task = BatchedPhaseModulation(self.low_policy, self.bank, 1, self.config, seed=seed)
        return self.task.reset()[0].astype(np.float32), {}

    def step(self, action):
        obs, reward, terminated, truncated = self.task.step(np.asarray(action, float).reshape(1))
        return obs[0].astype(np.float32), float(reward[0]), bool(terminated[0]), bool(truncated[0]), {}
