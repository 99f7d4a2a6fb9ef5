"""The interface between the real-time controller and a real robot (no ROS, no Unitree SDK here).

The paper runs its controller on a host with a ROS2 C++ interface to the Go1 over Ethernet. This
module states what such a bridge must carry, at which rate, in which units, as plain dataclasses
and a `RobotBridge` protocol; any transport (Unitree legged_sdk UDP, ROS2, shared memory) can
implement it. The simulator is one implementation: `low_state_from_sim` reads a `LowState` from
the simulated sensors, and the functions below turn it into exactly what the trained networks saw
in training (tests check them against the task's own observation and servo targets).

Conventions (docs/conventions.md): legs in the paper's order RF, LF, RH, LH (Unitree FR, FL, RR,
RL), joints per leg abduction, hip, knee (`mw_lib.go1.constants.JOINT_NAMES`); base frame x
forward, y left, z up; seconds on the controller's monotonic clock; SI units (rad, rad/s, N, N m).

    rate     direction            message            contents
    -------  -------------------  -----------------  -----------------------------------------------
    stream   microphone -> ctrl   AudioBlock         mono float32 samples, sr, t_start_s (stamp of
             (10-50 ms blocks)    (realtime.audio)   the first sample on arrival; the capture
                                                     latency not in the stamp is the controller's
                                                     `latency_s`, added back by the compensation)
    100 Hz   robot -> ctrl        LowState           t_s; gyro (3, rad/s, base frame); quaternion
                                                     (4, w x y z, base to world); joint_pos (12,
                                                     rad, absolute); joint_vel (12, rad/s);
                                                     foot_force (4, N, contact normal force; a
                                                     Go1's are unreliable: feed the GRF estimator)
    100 Hz   ctrl -> robot        LowCommand         t_s; q_des (12, rad, absolute joint targets);
                                                     kp (12, N m/rad); kd (12, N m s/rad); dq_des
                                                     and tau_ff (12, zero: pure PD)
    1000 Hz  inside the ctrl      OscillatorState    t_s; phi (4, rad); G (4, normalized GRF fed to
                                                     eq. 6, held over the 10-ms tick); omega_tilde
                                                     (rad/s); stand (bool)
    20 Hz    inside the ctrl      ModulatorStep      t_s (the time the phase is for); tempo_bpm;
             (publish for lights                     fold; theta (rad); phi (4, rad); delta_omega
             and logs)                               and omega_tilde (rad/s)

The robot's servos run their own PD loop (the Go1's motor controllers at about 10 kHz) on
(q_des, kp, kd); the simulator's servos run at 500 Hz on the same targets.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np

from mw_lib import oscillator as osc
from mw_lib.errors import ObservationError
from mw_lib.go1 import constants as c
from mw_lib.go1 import gait_prior
from mw_lib.go1.physics import gravity_in_base


def _vector(name: str, value, size: int, dtype=float) -> np.ndarray:
    arr = np.asarray(value, dtype=dtype)
    if arr.shape != (size,):
        raise ObservationError(f"{name} must have shape ({size},), got {arr.shape}")
    if dtype is float and not np.all(np.isfinite(arr)):
        raise ObservationError(f"{name} holds non-finite values")
    return arr


@dataclasses.dataclass(frozen=True)
class LowState:
    """Robot -> controller at 100 Hz: the proprioception the networks need."""

    t_s: float
    """time of the reading (s, controller clock)"""
    gyro: np.ndarray
    """base angular velocity (3, rad/s, base frame)"""
    quaternion: np.ndarray
    """base orientation (4, w x y z, base to world)"""
    joint_pos: np.ndarray
    """joint angles (12, rad, absolute), JOINT_NAMES order"""
    joint_vel: np.ndarray
    """joint velocities (12, rad/s)"""
    foot_force: np.ndarray
    """foot contact normal forces (4, N), RF LF RH LH"""

    def __post_init__(self):
        for name, size in (("gyro", 3), ("quaternion", 4), ("joint_pos", c.N_JOINTS),
                           ("joint_vel", c.N_JOINTS), ("foot_force", c.N_LEGS)):
            object.__setattr__(self, name, _vector(name, getattr(self, name), size))

    def gravity_in_base(self) -> np.ndarray:
        """Returns the unit gravity direction in the base frame (3,)."""
        return gravity_in_base(self.quaternion)


@dataclasses.dataclass(frozen=True)
class LowCommand:
    """Controller -> robot at 100 Hz: PD targets for the 12 joint servos."""

    t_s: float
    """time the command was computed (s, controller clock)"""
    q_des: np.ndarray
    """joint position targets (12, rad, absolute), within the joint limits"""
    kp: np.ndarray
    """stiffness per joint (12, N m / rad)"""
    kd: np.ndarray
    """damping per joint (12, N m s / rad)"""
    dq_des: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(c.N_JOINTS))
    """joint velocity targets (12, rad/s): zero"""
    tau_ff: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(c.N_JOINTS))
    """feed-forward torques (12, N m): zero"""

    def __post_init__(self):
        for name in ("q_des", "kp", "kd", "dq_des", "tau_ff"):
            object.__setattr__(self, name, _vector(name, getattr(self, name), c.N_JOINTS))


@dataclasses.dataclass(frozen=True)
class OscillatorState:
    """The oscillators at one 1-kHz sub-step (inside the controller)."""

    t_s: float
    """time (s)"""
    phi: np.ndarray
    """phases (4, rad, [0, 2 pi))"""
    grf: np.ndarray
    """normalized GRF G fed to eq. 6 (4, in [0, 1])"""
    omega_tilde: float
    """angular frequency (rad/s): the modulated command, or 1 in stand mode"""
    stand: bool
    """stand mode (|v_x| <= 0.5 m/s: omega 1, sigma 4, xi 1)"""

    def __post_init__(self):
        object.__setattr__(self, "phi", _vector("phi", self.phi, c.N_LEGS))
        object.__setattr__(self, "grf", _vector("grf", self.grf, c.N_LEGS))


@dataclasses.dataclass(frozen=True)
class ModulatorStep:
    """One 20-Hz high-level step: what it observed and what it commanded."""

    t_s: float
    """the time the music phase is for (s): now, plus the latency when compensating"""
    tempo_bpm: float
    """median-filtered tempo (BPM)"""
    fold: float
    """tempo fold (power of two)"""
    theta: float
    """music (step) phase (rad), 3 pi / 2 on the beats"""
    phi: np.ndarray
    """oscillator phases (4, rad) at the inference"""
    delta_omega: float
    """the modulator's output (rad/s)"""
    omega_tilde: float
    """omega_m + delta_omega, clipped to the trained range (rad/s)"""

    def __post_init__(self):
        object.__setattr__(self, "phi", _vector("phi", self.phi, c.N_LEGS))


class RobotBridge(Protocol):
    """What the controller needs of a robot (a transport implements this; no ROS dependency)."""

    def now(self) -> float:
        """Returns the controller clock's time (s, monotonic)."""

    def read_state(self) -> LowState:
        """Returns the latest proprioception (non-blocking; at most one tick old)."""

    def send_command(self, command: LowCommand) -> None:
        """Sends servo targets (non-blocking); the robot holds them until the next command."""


# ---------------------------------------------------------------------------------------------
# The controller side: a LowState and the oscillators -> network inputs -> a LowCommand.
# ---------------------------------------------------------------------------------------------

def policy_observation(state: LowState, vx_cmd: float, phi, last_action) -> np.ndarray:
    """Returns the low-level policy's 53 inputs (docs/conventions.md, observations) from a LowState."""
    command = np.array([vx_cmd, 0.0, 0.0])
    return np.concatenate([state.gyro, state.gravity_in_base(), command,
                           state.joint_pos - c.HOME_JOINT_POSE, state.joint_vel,
                           osc.observation(_vector("phi", phi, c.N_LEGS)),
                           _vector("last_action", last_action, c.N_JOINTS)])


def grf_estimator_frame(state: LowState, contact_threshold_n: float = 1.0) -> np.ndarray:
    """Returns one GRF-estimator input frame (28,): q - home (rad), qd (rad/s), contact (0/1)."""
    contact = (state.foot_force > contact_threshold_n).astype(float)
    return np.concatenate([state.joint_pos - c.HOME_JOINT_POSE, state.joint_vel, contact])


def joint_command(t_s: float, action, phi, vx_cmd: float, freq_hz: float, task_config) -> LowCommand:
    """Returns the servo command for a policy action in [-1, 1] (12,), as the task computes it:
    the phase-driven trajectory prior (when the policy was trained with it) plus the scaled
    residual, clipped to the joint limits; gains from the task config."""
    action = np.clip(_vector("action", action, c.N_JOINTS), -1.0, 1.0)
    phi = _vector("phi", phi, c.N_LEGS)
    stand = bool(osc.is_stand(vx_cmd))
    if task_config.trajectory_prior:
        base = gait_prior.joint_targets(phi[None], np.array([vx_cmd]), np.array([freq_hz]),
                                        np.array([stand]), task_config.prior_max_stroke_m)[0]
    else:
        base = c.DEFAULT_JOINT_POSE
    scale = np.tile(np.asarray(task_config.action_scale, float), c.N_LEGS)
    q_des = np.clip(base + action * scale, c.JOINT_LOWER, c.JOINT_UPPER)
    return LowCommand(t_s, q_des, np.full(c.N_JOINTS, task_config.kp),
                      np.full(c.N_JOINTS, task_config.kd))


def low_state_from_sim(env, t_s: float, i: int = 0) -> LowState:
    """Returns robot i's LowState from a `BatchedPhaseTracking`'s latest sensor data."""
    L, s = env.layout, env.sensordata[i]
    return LowState(t_s, L.base_angular_velocity(s), L.base_quaternion(s), L.joint_angles(s),
                    L.joint_velocities(s), L.foot_forces(s))
