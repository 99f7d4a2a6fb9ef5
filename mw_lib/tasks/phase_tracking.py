"""The low-level phase-tracking task: the Go1 walks at a commanded velocity and stepping frequency.

The paper's stage 1 (section III-B). Four oscillators (mw_lib.oscillator) are integrated at 1 kHz
inside the physics loop from the feet's normalized GRF; the policy observes their phases and
outputs 12 joint-target offsets at 100 Hz, tracked by the PD servos at 500 Hz.

All of the task's logic lives in `PhaseTrackingCore`, which works on batches of environments
and on plain arrays of sensor data. Two front ends share it:

- `BatchedPhaseTracking` steps many environments at once with `mujoco.rollout` (C++ threads,
  no Python per physics step) and is what training uses (see `mw_lib.tasks.vec_env`);
- `PhaseTracking`, a dm_control `Task` (one environment, `phase_tracking()` returns the
  `control.Environment`), for inspection, rendering and dm_control-style tests.

Observation (53, docs/conventions.md, observations), in this order: base angular velocity (3, base frame,
rad/s), gravity in the base frame (3, unit), velocity command (3: v_x, v_y m/s, yaw rate rad/s),
joint angles relative to the home pose (12, rad; the
posture the robot stands in, so standing reads ~0 — the servo targets of the default pose differ
from it by the gravity compensation), joint velocities (12, rad/s), oscillator
phases as (cos, sin) per leg (8), previous action (12, in [-1, 1]). The readings are MuJoCo's
sensors of the last physics step, which MuJoCo evaluates before it integrates: they are at most
one physics step (2 ms) old, like a real robot's sensor pipeline.
"""

from __future__ import annotations

import collections
import dataclasses
import time

import mujoco
import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs
from mujoco import rollout

from mw_lib import oscillator as osc
from mw_lib.errors import ObservationError
from mw_lib.go1 import constants as c
from mw_lib.go1 import gait_prior, terrain
from mw_lib.go1.model import build_model
from mw_lib.go1.physics import Go1Layout, Physics, gravity_in_base
from mw_lib.tasks import rewards

OBSERVATION_LAYOUT = collections.OrderedDict([
    ("base_angular_velocity", 3),
    ("gravity_in_base", 3),
    ("velocity_command", 3),
    ("joint_angles", 12),
    ("joint_velocities", 12),
    ("oscillator_phases", 8),
    ("previous_action", 12),
])
OBSERVATION_SIZE = sum(OBSERVATION_LAYOUT.values())  # 53
ACTION_SIZE = c.N_JOINTS
# Physics steps per control step (500 Hz physics, 100 Hz policy).
N_SUBSTEPS = int(round(c.CONTROL_TIMESTEP / c.PHYSICS_TIMESTEP))
_STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
# Offsets of qpos and qvel in a full-physics state vector (time comes first).
_QPOS_OFFSET = 1
# Seconds of settling under the stand targets at each reset (the initial phases read the load).
_SETTLE_SECONDS = 0.2
# Largest random offset of the initial joint angles from the home pose (rad).
_INIT_JOINT_NOISE = 0.05


# How the IMU reads gravity on a slope (DomainRandomization.gravity_reading).
GRAVITY_READINGS = ("true", "level", "mixed")


@dataclasses.dataclass(frozen=True)
class DomainRandomization:
    """Per-episode randomization of the simulated robot and its sensing (moderate defaults)."""

    enabled: bool = True
    """switch all randomization on or off"""
    friction_range: tuple = (0.5, 1.25)
    """multiplier of the floor's sliding friction"""
    added_mass_range_kg: tuple = (-0.5, 1.5)
    """mass added to the trunk (kg)"""
    motor_strength_range: tuple = (0.9, 1.1)
    """multiplier of the servo gains Kp and Kd"""
    latency_range_s: tuple = (0.0, 0.02)
    """action latency: the new targets reach the servos this late (s, whole physics steps)"""
    gyro_noise: float = 0.1
    """std of the gyro's noise (rad/s)"""
    gravity_noise: float = 0.03
    """std of the noise of the gravity direction (unit vector)"""
    joint_angle_noise: float = 0.01
    """std of the joint-angle noise (rad)"""
    joint_velocity_noise: float = 0.5
    """std of the joint-velocity noise (rad/s)"""
    push_interval_s: float = 5.0
    """mean time between pushes (s); pushes add a random horizontal base velocity"""
    push_velocity_mps: float = 0.3
    """largest horizontal velocity a push adds (m/s)"""
    slope_range_deg: tuple = (0.0, 0.0)
    """uniform slope of the ground (deg), in a uniformly drawn direction: gravity is tilted by the
    angle (on an infinite plane the same as tilting the floor); (0, 0): level ground, no draw"""
    gravity_reading: str = "true"
    """the IMU's gravity direction on a slope: 'true' (the tilted gravity, as an estimator that
    fuses the accelerometer reads it) or 'level' (as if the ground were level: the trunk's
    orientation against the ground's normal, off by the slope angle); 'mixed': one of the two per
    episode, with equal probability (training for both)"""
    rough_height_range_m: tuple = (0.0, 0.0)
    """rough ground: peak-to-peak height (m) of random bumps 0.2 m apart on the robot's path
    (`mw_lib.go1.terrain`), drawn uniformly per episode; (0, 0): flat floor, no heightfield, no draw"""

    def __post_init__(self):
        if self.gravity_reading not in GRAVITY_READINGS:
            raise ValueError(f"gravity_reading must be one of {GRAVITY_READINGS}, got {self.gravity_reading!r}")
        lo, hi = self.slope_range_deg
        if not 0 <= lo <= hi < 90:
            raise ValueError(f"slope_range_deg must satisfy 0 <= low <= high < 90, got {self.slope_range_deg}")
        lo, hi = self.rough_height_range_m
        if not 0 <= lo <= hi <= c.TERRAIN_MAX_HEIGHT_M:
            raise ValueError(f"rough_height_range_m must satisfy 0 <= low <= high <= "
                             f"{c.TERRAIN_MAX_HEIGHT_M} m, got {self.rough_height_range_m}")

    @property
    def rough(self) -> bool:
        """Whether the episodes walk on rough ground (a heightfield is built and drawn)."""
        return self.enabled and max(self.rough_height_range_m) > 0


NO_RANDOMIZATION = DomainRandomization(enabled=False)


def world_to_base(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Returns R^T v (..., 3): world-frame vectors v in the base frame, R the base-to-world rotation
    of the base quaternions (w, x, y, z). For v = (0, 0, -1) this is `gravity_in_base`."""
    w, x, y, z = (quat[..., i] for i in range(4))
    r = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                  np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                  np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)],
                 axis=-2)  # (..., 3, 3), rows of R
    return np.einsum("...ji,...j->...i", r, vec)


# How `TaskConfig.freq_sampling` draws the frequency command.
FREQ_SAMPLINGS = ("uniform", "log")


# Highest swing apex the prior may be given (m): well inside the leg's reach below the hip.
PRIOR_SWING_HEIGHT_MAX_M = 0.15


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """Configuration of the phase-tracking task (commands, action, reward, termination, DR)."""

    feet_only: bool = True
    """only the feet collide with the floor (faster); False for falls that look right"""
    kp: float = c.DEFAULT_KP
    """servo stiffness (N m / rad)"""
    kd: float = c.DEFAULT_KD
    """servo damping (N m s / rad)"""
    episode_seconds: float = 10.0
    """episode length (s)"""
    vx_range_mps: tuple = (0.6, 1.0)
    """range of the walking forward-velocity command (m/s)"""
    freq_range_hz: tuple = (osc.FREQ_MIN_HZ, osc.FREQ_MAX_HZ)
    """range of the stepping-frequency command (Hz), drawn independently of the velocity"""
    freq_sampling: str = "uniform"
    """how f is drawn in that range: 'uniform' in Hz, or 'log' (uniform in log f: more slow gaits)"""
    stand_probability: float = 0.1
    """probability that a command is 'stand' (v_x = 0: the oscillators' stand mode)"""
    command_resample_s: float = 5.0
    """commands are redrawn this often within an episode (s)"""
    trajectory_prior: bool = True
    """add the phase-driven foot-trajectory prior (mw_lib.go1.gait_prior) under the policy's residual"""
    prior_max_stroke_m: float = gait_prior.MAX_STROKE
    """longest fore-aft stroke of the prior (m): it walks at v_x down to v_x / (2 this) Hz"""
    prior_swing_height_m: tuple = (gait_prior.SWING_HEIGHT, gait_prior.SWING_HEIGHT)
    """swing apex of the prior's (front, hind) feet above their stance height (m)"""
    action_scale: tuple = (0.15, 0.4, 0.4)
    """rad per unit action for (abduction, hip, knee); the action is clipped to [-1, 1]"""
    grf_source: str = "sim"
    """what feeds the oscillators: 'sim' (foot force sensors), 'constant' (G = 0.25) or 'predicted'
    (the GRF estimator mixed with sim: min((1 - rho) G_sim + rho G_pred, 1); see set_grf_estimator)"""
    fall_height_m: float = 0.15
    """the episode ends when the trunk is lower than this (m)"""
    fall_gravity_z: float = -0.5
    """... or when the trunk tilts so that gravity's base-frame z exceeds this (60 degrees)"""
    fall_penalty: float = 0.0
    """reward added once, at the control step where an episode ends in a fall (<= 0; a lump sum, not
    per second): a fall already costs the rewards it cuts off, and this makes a rare fall cost more"""
    reward: rewards.RewardConfig = rewards.RewardConfig(
        tracking_lin_vel=4.0, tracking_yaw_rate=1.0, stance_grf=5.0, swing_grf=-5.0,
        orientation=-2.0, lin_vel_z=-1.0, ang_vel_xy=-0.05, base_height=1.0, torques=-2e-4,
        action_rate=-0.1, joint_limits=-1.0, base_height_target=0.27, base_height_band=0.03)
    """reward scales; the sum is multiplied by the control step (rewards per second)"""
    randomization: DomainRandomization = DomainRandomization()
    """domain randomization"""

    def __post_init__(self):
        if self.freq_sampling not in FREQ_SAMPLINGS:
            raise ValueError(f"freq_sampling must be one of {FREQ_SAMPLINGS}, got {self.freq_sampling!r}")
        if self.grf_source not in osc.GRF_SOURCES:
            raise ValueError(f"grf_source must be one of {osc.GRF_SOURCES}, got {self.grf_source!r}")
        if not self.fall_penalty <= 0.0:
            raise ValueError(f"fall_penalty is a penalty (<= 0), got {self.fall_penalty!r}")
        heights = tuple(self.prior_swing_height_m)
        if len(heights) != 2 or not all(0.0 <= h <= PRIOR_SWING_HEIGHT_MAX_M for h in heights):
            raise ValueError("prior_swing_height_m must be (front, hind) apex heights in "
                             f"[0, {PRIOR_SWING_HEIGHT_MAX_M}] m, got {self.prior_swing_height_m!r}")
        object.__setattr__(self, "prior_swing_height_m", tuple(float(h) for h in heights))


def observation_index(name: str, layout=OBSERVATION_LAYOUT) -> slice:
    """Returns the slice of the flat observation holding `name` (see OBSERVATION_LAYOUT)."""
    start = 0
    for key, size in layout.items():
        if key == name:
            return slice(start, start + size)
        start += size
    raise KeyError(f"no observation element {name!r}; elements: {list(layout)}")


def check_observation(obs: np.ndarray, layout=OBSERVATION_LAYOUT,
                      what: str = "a phase-tracker observation") -> np.ndarray:
    """Returns `obs` as a float array (n, size of `layout`) or raises ObservationError naming what
    is wrong (the expected elements, or non-finite values)."""
    size = sum(layout.values())
    obs = np.asarray(obs, dtype=float)
    if obs.ndim == 1:
        obs = obs[None]
    if obs.ndim != 2 or obs.shape[1] != size:
        raise ObservationError(
            f"{what} has {size} elements "
            f"({', '.join(f'{k} {v}' for k, v in layout.items())}); got shape {obs.shape}")
    if not np.all(np.isfinite(obs)):
        raise ObservationError("observation holds non-finite values")
    return obs


class PhaseTrackingCore:
    """The task's state and logic for `n` environments, on arrays of sensor data.

    Holds per environment: the commands, the oscillator phases and their parameters, the previous
    action and servo targets, the domain-randomization draw, and the episode clock.
    """

    def __init__(self, n_envs: int, config: TaskConfig, layout: Go1Layout, random: np.random.Generator):
        self.n = n_envs
        self.config = config
        self.layout = layout
        self.random = random
        self.action_scale = np.tile(np.asarray(config.action_scale, float), c.N_LEGS)
        self.vx_cmd = np.zeros(n_envs)
        self.freq_hz = np.ones(n_envs) * 2.0
        self.phi = np.full((n_envs, c.N_LEGS), osc.STAND_PHI0)
        self.last_action = np.zeros((n_envs, ACTION_SIZE))
        self.last_targets = np.tile(c.DEFAULT_JOINT_POSE, (n_envs, 1))
        self.grf = np.zeros((n_envs, c.N_LEGS))
        self.steps = np.zeros(n_envs, dtype=int)
        self.latency_substeps = np.zeros(n_envs, dtype=int)
        # Unit direction of gravity in the world frame (tilted on a slope, DomainRandomization).
        self.gravity_world = np.tile([0.0, 0.0, -1.0], (n_envs, 1))
        # Whether each environment's IMU reads that true gravity (else the ground's normal).
        self.reads_true_gravity = np.full(n_envs, config.randomization.gravity_reading != "level")
        self.next_resample = np.zeros(n_envs, dtype=int)
        self.next_push = np.zeros(n_envs, dtype=int)
        self.episode_steps = int(round(config.episode_seconds / c.CONTROL_TIMESTEP))
        self._resample_steps = max(1, int(round(config.command_resample_s / c.CONTROL_TIMESTEP)))
        # The 'predicted' G source (mw_lib.policies.grf_estimator): the estimator (a numpy callable), its
        # weight rho in the mixture with G_sim (1 at deployment), its input history, and the latest
        # inputs, G_sim target and prediction (held over the control step's physics sub-steps).
        self.grf_estimator = None
        self.rho = 1.0
        self._grf_history = None
        self.grf_inputs = None
        self.grf_target = np.zeros((n_envs, c.N_LEGS))
        self.g_pred = np.zeros((n_envs, c.N_LEGS))
        # Optional hook called after each physics step's oscillator integration with (seconds
        # the integration took, 1-kHz sub-steps): the real-time controller times them with it.
        self.oscillator_timer = None

    # --- commands and oscillator modes ------------------------------------------------------
    @property
    def stand(self) -> np.ndarray:
        """Returns the stand-mode flags (n,)."""
        return osc.is_stand(self.vx_cmd)

    def oscillator_parameters(self):
        """Returns (omega_tilde, sigma, xi), each (n,), for the current commands."""
        return osc.mode_parameters(self.vx_cmd, 2 * np.pi * self.freq_hz)

    def sample_commands(self, idx: np.ndarray) -> None:
        """Draws new velocity and frequency commands for environments `idx`."""
        cfg = self.config
        k = len(idx)
        stand = self.random.random(k) < cfg.stand_probability
        self.vx_cmd[idx] = np.where(stand, 0.0, self.random.uniform(*cfg.vx_range_mps, k))
        if cfg.freq_sampling == "log":
            self.freq_hz[idx] = np.exp(self.random.uniform(*np.log(cfg.freq_range_hz), k))
        else:
            self.freq_hz[idx] = self.random.uniform(*cfg.freq_range_hz, k)
        self.next_resample[idx] = self.steps[idx] + self._resample_steps

    def set_commands(self, idx, vx_mps, freq_hz) -> None:
        """Fixes the commands of environments `idx` (no resampling until the episode ends)."""
        self.vx_cmd[idx] = vx_mps
        self.set_frequency(freq_hz, idx)
        self.next_resample[idx] = np.iinfo(np.int64).max

    def set_frequency(self, freq_hz, idx=slice(None)) -> None:
        """Sets the oscillators' intrinsic frequency (Hz) of environments `idx`, clipped to the
        trained range (`osc.clip_frequency_hz`); the modulator writes omega_tilde through here."""
        self.freq_hz[idx] = osc.clip_frequency_hz(freq_hz)

    def begin_episode(self, idx: np.ndarray, foot_forces: np.ndarray) -> None:
        """Starts episodes of `idx`: commands, initial phases from the load (N), DR draws."""
        self.steps[idx] = 0
        self.sample_commands(idx)
        self.phi[idx] = osc.initial_phases(self.vx_cmd[idx], foot_forces)
        self.last_action[idx] = 0.0
        self.last_targets[idx] = c.DEFAULT_JOINT_POSE
        self.grf[idx] = self.normalized_grf_from_forces(foot_forces)
        dr = self.config.randomization
        k = len(idx)
        if dr.enabled:
            max_latency = int(round(dr.latency_range_s[1] / c.PHYSICS_TIMESTEP))
            min_latency = int(round(dr.latency_range_s[0] / c.PHYSICS_TIMESTEP))
            self.latency_substeps[idx] = self.random.integers(min_latency, max_latency + 1, k)
            self.next_push[idx] = self._draw_push_delay(k)
        else:
            self.latency_substeps[idx] = 0
            self.next_push[idx] = np.iinfo(np.int64).max

    def _draw_push_delay(self, k: int) -> np.ndarray:
        """Returns k random delays (control steps) to the next push, uniform in [0.5, 1.5] x the mean."""
        mean_steps = self.config.randomization.push_interval_s / c.CONTROL_TIMESTEP
        return self.random.integers(int(0.5 * mean_steps), int(1.5 * mean_steps) + 1, k)

    # --- control ----------------------------------------------------------------------------
    def targets(self, action: np.ndarray) -> np.ndarray:
        """Returns servo targets (n, 12) for actions in [-1, 1] (n, 12), and records the action."""
        action = np.asarray(action, dtype=float)
        if action.shape != (self.n, ACTION_SIZE):
            raise ObservationError(f"expected actions of shape {(self.n, ACTION_SIZE)}, got {action.shape}")
        action = np.clip(action, -1.0, 1.0)
        if self.config.trajectory_prior:
            base_targets = gait_prior.joint_targets(self.phi, self.vx_cmd, self.freq_hz, self.stand,
                                                    self.config.prior_max_stroke_m,
                                                    self.config.prior_swing_height_m)
        else:
            base_targets = np.broadcast_to(c.DEFAULT_JOINT_POSE, (self.n, c.N_JOINTS))
        self.last_action = action
        return np.clip(base_targets + action * self.action_scale, c.JOINT_LOWER, c.JOINT_UPPER)

    def control_sequence(self, targets: np.ndarray) -> np.ndarray:
        """Returns per-substep servo targets (n, N_SUBSTEPS, 12) with the action latency applied."""
        k = np.arange(N_SUBSTEPS)[None, :, None]
        late = k < self.latency_substeps[:, None, None]
        seq = np.where(late, self.last_targets[:, None, :], targets[:, None, :])
        self.last_targets = targets
        return seq

    # --- oscillators ------------------------------------------------------------------------
    def normalized_grf_from_forces(self, foot_forces: np.ndarray) -> np.ndarray:
        """Returns the G fed to the oscillators for foot forces (n, 4) in N."""
        if self.config.grf_source == "constant":
            return np.full(np.shape(foot_forces), osc.CONSTANT_G)
        return osc.normalized_grf(foot_forces, self.layout.total_mass)

    def set_grf_estimator(self, estimator, rho: float | None = None) -> None:
        """Sets the GRF estimator of the 'predicted' source (a `GrfEstimator`) and optionally rho."""
        self.grf_estimator = estimator
        self._grf_history = estimator.new_history(self.n)
        if rho is not None:
            self.rho = float(rho)

    def predict_grf(self, sensordata: np.ndarray) -> None:
        """Once per control step, 'predicted' source only: G_pred from the latest proprioception."""
        if self.config.grf_source != "predicted":
            return
        if self.grf_estimator is None:
            raise ObservationError("grf_source 'predicted' needs an estimator: core.set_grf_estimator(...)")
        self.grf_inputs = self._grf_history.push(self.layout, sensordata, fresh=self.steps == 0)
        self.grf_target = self.layout.normalized_grf(sensordata)
        self.g_pred = self.grf_estimator(self.grf_inputs)

    def advance_oscillators(self, sensordata: np.ndarray, duration: float) -> np.ndarray:
        """Integrates the oscillators over one physics step (1 kHz sub-steps); returns sim G (n, 4)."""
        g_sim = self.layout.normalized_grf(sensordata)
        if self.config.grf_source == "predicted":
            self.grf = osc.mixed_grf(g_sim, self.g_pred, self.rho)
        else:
            self.grf = g_sim if self.config.grf_source == "sim" else np.full_like(g_sim, osc.CONSTANT_G)
        omega_tilde, sigma, xi = self.oscillator_parameters()
        if self.oscillator_timer is None:
            self.phi = osc.integrate(self.phi, self.grf, omega_tilde, sigma, xi, duration)
        else:
            tic = time.perf_counter()
            self.phi = osc.integrate(self.phi, self.grf, omega_tilde, sigma, xi, duration)
            self.oscillator_timer(time.perf_counter() - tic, max(1, int(round(duration / osc.OSC_DT))))
        return g_sim

    # --- observation, reward, termination ---------------------------------------------------
    def observe(self, sensordata: np.ndarray, noise: bool = True) -> np.ndarray:
        """Returns the 53-element observations (n, 53) from the latest sensor data (n, nsensor)."""
        L = self.layout
        gyro = L.base_angular_velocity(sensordata)
        dr = self.config.randomization
        quat = L.base_quaternion(sensordata)
        gravity = gravity_in_base(quat)
        if dr.enabled and max(dr.slope_range_deg) > 0:
            gravity = np.where(self.reads_true_gravity[:, None],
                               world_to_base(quat, self.gravity_world), gravity)
        q = L.joint_angles(sensordata) - c.HOME_JOINT_POSE
        qd = L.joint_velocities(sensordata)
        if noise and dr.enabled:
            r = self.random
            gyro = gyro + r.normal(0, dr.gyro_noise, gyro.shape)
            gravity = gravity + r.normal(0, dr.gravity_noise, gravity.shape)
            q = q + r.normal(0, dr.joint_angle_noise, q.shape)
            qd = qd + r.normal(0, dr.joint_velocity_noise, qd.shape)
        command = np.stack([self.vx_cmd, np.zeros(self.n), np.zeros(self.n)], axis=-1)
        return np.concatenate([gyro, gravity, command, q, qd, osc.observation(self.phi),
                               self.last_action], axis=-1)

    def reward_terms(self, sensordata: np.ndarray, phase_terms: dict, prev_action: np.ndarray,
                     base_height: np.ndarray) -> dict:
        """Returns the named reward terms (each (n,), already scaled and times the control step).

        `phase_terms` holds the stance/swing GRF terms averaged over the physics sub-steps.
        """
        L = self.layout
        cfg = self.config.reward
        vel = L.base_velocity(sensordata)
        gyro = L.base_angular_velocity(sensordata)
        terms = rewards.compute_terms(
            dataclasses.replace(cfg, stance_grf=0.0, swing_grf=0.0, phase=0.0, swing_contact=0.0),
            lin_vel_xy=vel[:, :2],
            lin_vel_cmd_xy=np.stack([self.vx_cmd, np.zeros(self.n)], axis=-1),
            yaw_rate=gyro[:, 2], yaw_rate_cmd=np.zeros(self.n),
            gravity_base=gravity_in_base(L.base_quaternion(sensordata)),
            lin_vel_z=vel[:, 2], ang_vel_xy=gyro[:, :2], base_height=base_height,
            torques=L.joint_torques(sensordata), action=self.last_action, last_action=prev_action,
            joint_pos=L.joint_angles(sensordata), joint_lower=c.JOINT_LOWER, joint_upper=c.JOINT_UPPER,
        )
        terms.update(phase_terms)
        return {k: v * c.CONTROL_TIMESTEP for k, v in terms.items()}

    def phase_terms(self, phi: np.ndarray, grf: np.ndarray) -> dict:
        """Returns the r_Phase terms (stance and swing halves, scaled) for phases and G (n, 4)."""
        cfg = self.config.reward
        scales = {"stance_grf": cfg.stance_grf, "swing_grf": cfg.swing_grf, "phase": cfg.phase,
                  "swing_contact": cfg.swing_contact}
        out = {}
        for name, scale in scales.items():
            if scale:
                fn, _ = rewards.TERMS[name]
                out[name] = scale * fn(phi, grf)
        return out

    def terminated(self, base_height: np.ndarray, sensordata: np.ndarray) -> np.ndarray:
        """Returns fall flags (n,): trunk too low or tilted too far."""
        gz = gravity_in_base(self.layout.base_quaternion(sensordata))[:, 2]
        return (base_height < self.config.fall_height_m) | (gz > self.config.fall_gravity_z)

    def add_fall_term(self, terms: dict, fell: np.ndarray) -> dict:
        """Adds the 'fall' term (`TaskConfig.fall_penalty` where `fell`, else 0; (n,)) to the reward
        terms when the penalty is on, and returns them (a lump sum: not times the control step)."""
        if self.config.fall_penalty:
            terms["fall"] = self.config.fall_penalty * np.asarray(fell, dtype=float)
        return terms


class BatchedPhaseTracking:
    """`n_envs` phase-tracking environments stepped together through `mujoco.rollout`.

    No auto-reset: `step` returns terminated/truncated flags and the caller resets with
    `reset(idx)` (the SB3 adapter in mw_lib.tasks.vec_env does so).
    """

    def __init__(self, n_envs: int, config: TaskConfig = TaskConfig(), seed: int = 0,
                 n_threads: int = 1):
        self.config = config
        self.n = n_envs
        xml = build_model(feet_only=config.feet_only, kp=config.kp, kd=config.kd,
                          terrain=config.randomization.rough).to_xml_string()
        self.models = [mujoco.MjModel.from_xml_string(xml) for _ in range(n_envs)]
        model = self.models[0]
        self.layout = Go1Layout.from_model(model)
        self._terrain = terrain.terrain_ids(model)
        self._datas = [mujoco.MjData(model) for _ in range(max(1, n_threads))]
        self._scratch = mujoco.MjData(model)
        self.random = np.random.default_rng(seed)
        self.core = PhaseTrackingCore(n_envs, config, self.layout, self.random)
        self.nstate = mujoco.mj_stateSize(model, _STATE_SPEC)
        self.state = np.zeros((n_envs, self.nstate))
        self.sensordata = np.zeros((n_envs, model.nsensordata))
        self._nominal_friction = model.geom_friction[self.layout.floor_geom, 0]
        self._nominal_trunk_mass = model.body_mass[self.layout.trunk_body]
        self._nominal_gain = model.actuator_gainprm[:, 0].copy()
        self._nominal_bias = model.actuator_biasprm[:, :3].copy()
        self._gravity_norm = float(np.linalg.norm(model.opt.gravity))
        self._key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, c.HOME_KEYFRAME)
        # Preallocated rollout outputs (skip_checks requires them).
        self._rollout_out = (np.zeros((n_envs, N_SUBSTEPS, self.nstate)),
                             np.zeros((n_envs, N_SUBSTEPS, model.nsensordata)))
        self.last_terms: dict = {}
        self.last_grf_sim = np.zeros((n_envs, c.N_LEGS))
        self.substep_grf_sim = np.zeros((n_envs, N_SUBSTEPS, c.N_LEGS))

    @property
    def qpos(self) -> np.ndarray:
        """Returns the generalized positions (n, nq) of the current states."""
        nq = self.models[0].nq
        return self.state[:, _QPOS_OFFSET:_QPOS_OFFSET + nq]

    @property
    def qvel(self) -> np.ndarray:
        """Returns the generalized velocities (n, nv)."""
        nq, nv = self.models[0].nq, self.models[0].nv
        return self.state[:, _QPOS_OFFSET + nq:_QPOS_OFFSET + nq + nv]

    def base_height(self) -> np.ndarray:
        """Returns the trunk heights (n,), m (the free joint's z)."""
        return self.qpos[:, 2].copy()

    def _randomize_model(self, i: int) -> None:
        dr = self.config.randomization
        m = self.models[i]
        r = self.random
        if dr.enabled:
            friction = self._nominal_friction * r.uniform(*dr.friction_range)
            mass = self._nominal_trunk_mass + r.uniform(*dr.added_mass_range_kg)
            strength = r.uniform(*dr.motor_strength_range)
        else:
            friction, mass, strength = self._nominal_friction, self._nominal_trunk_mass, 1.0
        m.geom_friction[self.layout.floor_geom, 0] = friction
        if self._terrain is not None:
            m.geom_friction[self._terrain[0], 0] = friction
        m.body_mass[self.layout.trunk_body] = mass
        m.actuator_gainprm[:, 0] = self._nominal_gain * strength
        m.actuator_biasprm[:, :3] = self._nominal_bias * strength
        # A slope is drawn only when its range is open, so that runs without one keep their draws.
        down = np.array([0.0, 0.0, -1.0])
        if dr.enabled and max(dr.slope_range_deg) > 0:
            angle = np.deg2rad(r.uniform(*dr.slope_range_deg))
            azimuth = r.uniform(0.0, 2 * np.pi)
            down = np.array([np.sin(angle) * np.cos(azimuth), np.sin(angle) * np.sin(azimuth),
                             -np.cos(angle)])
            if dr.gravity_reading == "mixed":
                self.core.reads_true_gravity[i] = r.random() < 0.5
        m.opt.gravity[:] = self._gravity_norm * down
        self.core.gravity_world[i] = down
        # Rough ground is drawn last, and only when asked for, so that other runs keep their draws.
        if dr.rough:
            terrain.set_heights(m, terrain.draw_heights(r, r.uniform(*dr.rough_height_range_m)))

    def _settled_state(self, i: int):
        """Returns (state, sensordata, foot forces) of env i after a settle on the stand targets."""
        m, d = self.models[i], self._scratch
        mujoco.mj_resetDataKeyframe(m, d, self._key)
        d.qpos[self.layout.qpos_joints] += self.random.uniform(-_INIT_JOINT_NOISE, _INIT_JOINT_NOISE,
                                                               c.N_JOINTS)
        mujoco.mj_kinematics(m, d)
        lowest = d.site_xpos[self.layout.foot_sites, 2].min() - c.FOOT_RADIUS
        d.qpos[2] -= lowest
        d.ctrl[:] = c.DEFAULT_JOINT_POSE
        mujoco.mj_step(m, d, int(round(_SETTLE_SECONDS / m.opt.timestep)))
        d.time = 0.0
        mujoco.mj_forward(m, d)
        state = np.zeros(self.nstate)
        mujoco.mj_getState(m, d, state, _STATE_SPEC)
        return state, d.sensordata.copy()

    def reset(self, idx=None) -> np.ndarray:
        """Resets environments `idx` (all by default); returns the observations of all (n, 53)."""
        idx = np.arange(self.n) if idx is None else np.asarray(idx, dtype=int)
        for i in idx:
            self._randomize_model(i)
            self.state[i], self.sensordata[i] = self._settled_state(i)
        forces = self.layout.foot_forces(self.sensordata[idx])
        self.core.begin_episode(idx, forces)
        return self.core.observe(self.sensordata)

    def set_commands(self, vx_mps, freq_hz, idx=None) -> None:
        """Fixes the commands and re-derives the initial phases (call right after `reset`)."""
        idx = np.arange(self.n) if idx is None else np.asarray(idx, dtype=int)
        self.core.set_commands(idx, vx_mps, freq_hz)
        forces = self.layout.foot_forces(self.sensordata[idx])
        self.core.phi[idx] = osc.initial_phases(self.core.vx_cmd[idx], forces)

    def observe(self, noise: bool = True) -> np.ndarray:
        return self.core.observe(self.sensordata, noise=noise)

    def step(self, action: np.ndarray, record: bool = False, compute_reward: bool = True):
        """Advances every environment by one control step (10 ms).

        Returns (obs (n, 53), reward (n,), terminated (n,), truncated (n,)); with `record`, also a
        dict of per-physics-step arrays: 'grf' (n, 5, 4), 'phi' (n, 5, 4), 'base_height' (n, 5),
        'base_velocity' (n, 5, 3). With `compute_reward` False the reward terms are not computed
        (reward is NaN, `last_terms` empty): the dynamics, observations and terminations are the
        same, and a deployed controller (the real-time loop) saves their cost, about a quarter of
        the step for one robot.
        """
        core = self.core
        prev_action = core.last_action.copy()
        core.predict_grf(self.sensordata)
        targets = core.targets(action)
        controls = core.control_sequence(targets)
        states, sensordata = self._rollout_out
        rollout.rollout(self.models, self._datas, self.state, controls, nstep=N_SUBSTEPS,
                        persistent_pool=len(self._datas) > 1, skip_checks=True, state=states,
                        sensordata=sensordata)
        dt = self.models[0].opt.timestep
        phase_sum: dict = {}
        trace = collections.defaultdict(list) if record else None
        substep_grf = []
        for k in range(N_SUBSTEPS):
            g_sim = core.advance_oscillators(sensordata[:, k], dt)
            substep_grf.append(g_sim)
            if compute_reward:
                for name, value in core.phase_terms(core.phi, core.grf).items():
                    phase_sum[name] = phase_sum.get(name, 0.0) + value / N_SUBSTEPS
            if record:
                trace["grf"].append(g_sim)
                trace["phi"].append(core.phi.copy())
                trace["base_height"].append(states[:, k, _QPOS_OFFSET + 2])
                trace["base_velocity"].append(self.layout.base_velocity(sensordata[:, k]))
        self.last_grf_sim = g_sim
        # G_sim after each physics step of this control step (n, N_SUBSTEPS, 4): what the
        # oscillators integrated, and the GRF estimator's lead target (grf_estimator.lead_target).
        self.substep_grf_sim = np.stack(substep_grf, axis=1)
        self.state = states[:, -1].copy()
        self.sensordata = sensordata[:, -1].copy()
        core.steps += 1
        height = self.base_height()
        terminated = core.terminated(height, self.sensordata)
        if compute_reward:
            terms = core.add_fall_term(core.reward_terms(self.sensordata, phase_sum, prev_action, height),
                                       terminated)
            self.last_terms = terms
            reward = rewards.total(terms) * np.ones(self.n)
        else:
            self.last_terms = {}
            reward = np.full(self.n, np.nan)
        truncated = (core.steps >= core.episode_steps) & ~terminated
        self._resample_and_push()
        obs = core.observe(self.sensordata)
        if record:
            return obs, reward, terminated, truncated, {k: np.stack(v, axis=1) for k, v in trace.items()}
        return obs, reward, terminated, truncated

    def _resample_and_push(self) -> None:
        core = self.core
        due = np.flatnonzero(core.steps >= core.next_resample)
        if len(due):
            core.sample_commands(due)
            # A leg switch between stand and walk restarts the phases from the load (eq. 7).
            forces = self.layout.foot_forces(self.sensordata[due])
            core.phi[due] = np.where(osc.is_stand(core.vx_cmd[due])[:, None],
                                     osc.initial_phases(core.vx_cmd[due], forces), core.phi[due])
        push = np.flatnonzero(core.steps >= core.next_push)
        if len(push):
            dr = self.config.randomization
            kick = self.random.uniform(-dr.push_velocity_mps, dr.push_velocity_mps, (len(push), 2))
            nq = self.models[0].nq
            self.state[push, _QPOS_OFFSET + nq:_QPOS_OFFSET + nq + 2] += kick
            core.next_push[push] = core.steps[push] + core._draw_push_delay(len(push))


# ---------------------------------------------------------------------------------------------
# dm_control front end.
# ---------------------------------------------------------------------------------------------

def phase_tracking(time_limit=None, random=None, environment_kwargs=None, config: TaskConfig = TaskConfig()):
    """Returns the PhaseTracking task as a dm_control `control.Environment` (one robot)."""
    root = build_model(feet_only=config.feet_only, kp=config.kp, kd=config.kd)
    physics = Physics.from_xml_string(root.to_xml_string())
    task = PhaseTracking(config=config, random=random)
    time_limit = config.episode_seconds if time_limit is None else time_limit
    return control.Environment(physics, task, time_limit=time_limit,
                               control_timestep=c.CONTROL_TIMESTEP, **(environment_kwargs or {}))


class PhaseTracking(base.Task):
    """Walk at the commanded velocity and stepping frequency (the same logic as the batched task)."""

    def __init__(self, config: TaskConfig = TaskConfig(), random=None):
        super().__init__(random=random)
        self.config = config
        self.core: PhaseTrackingCore | None = None
        self._substep = 0
        self._controls = None
        self._phase_sum: dict = {}
        self._prev_action = np.zeros(ACTION_SIZE)

    def _ensure_core(self, physics):
        if self.core is None:
            seed = self.random.randint(2**31)
            self.core = PhaseTrackingCore(1, self.config, physics.layout, np.random.default_rng(seed))
            physics.clear_substep_callbacks()
            physics.add_substep_callback(self._after_substep)

    def initialize_episode(self, physics):
        from mw_lib.go1 import reset_to_home

        self._ensure_core(physics)
        noise = self.core.random.uniform(-_INIT_JOINT_NOISE, _INIT_JOINT_NOISE, c.N_JOINTS)
        reset_to_home(physics, joint_offsets=noise, ctrl=c.DEFAULT_JOINT_POSE)
        callbacks = physics._substep_callbacks
        physics.clear_substep_callbacks()
        physics.step(int(round(_SETTLE_SECONDS / physics.timestep())))
        physics._substep_callbacks = callbacks
        physics.data.time = 0.0
        self.core.begin_episode(np.array([0]), physics.foot_forces()[None])
        self._phase_sum = {}

    def action_spec(self, physics):
        return specs.BoundedArray((ACTION_SIZE,), float, minimum=-1.0, maximum=1.0, name="action")

    def before_step(self, action, physics):
        self._prev_action = self.core.last_action[0].copy()
        self.core.predict_grf(physics.data.sensordata[None])
        targets = self.core.targets(np.asarray(action, float)[None])
        self._controls = self.core.control_sequence(targets)[0]
        self._substep = 0
        self._phase_sum = {}
        physics.set_control(self._controls[0])

    def _after_substep(self, physics):
        core = self.core
        core.advance_oscillators(physics.data.sensordata[None], physics.timestep())
        for name, value in core.phase_terms(core.phi, core.grf).items():
            self._phase_sum[name] = self._phase_sum.get(name, 0.0) + value / N_SUBSTEPS
        self._substep += 1
        if self._controls is not None and self._substep < N_SUBSTEPS:
            physics.set_control(self._controls[self._substep])

    def after_step(self, physics):
        self.core.steps += 1

    def get_observation(self, physics):
        self._ensure_core(physics)  # observation_spec() asks before the first episode
        flat = self.core.observe(physics.data.sensordata[None])[0]
        obs = collections.OrderedDict()
        start = 0
        for name, size in OBSERVATION_LAYOUT.items():
            obs[name] = flat[start:start + size].copy()
            start += size
        return obs

    def get_reward(self, physics):
        height = np.array([physics.base_height()])
        terms = self.core.reward_terms(physics.data.sensordata[None], self._phase_sum,
                                       self._prev_action[None], height)
        terms = self.core.add_fall_term(terms, self.core.terminated(height, physics.data.sensordata[None]))
        return float(rewards.total(terms)[0]) if terms else 0.0

    def get_termination(self, physics):
        fell = self.core.terminated(np.array([physics.base_height()]), physics.data.sensordata[None])
        return 0.0 if fell[0] else None
