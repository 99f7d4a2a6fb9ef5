"""A phase-driven foot-trajectory prior: oscillator phases -> joint targets (batched).

Policies that modulate trajectory generators (PMTG, Iscen et al. 2018; CPG-RL) learn a residual
on top of a periodic foot trajectory. Here the trajectory is driven by the same oscillator phase
the policy observes, so swing and stance follow the oscillator by construction and the policy
learns balance and the fine timing of the load. Per leg, in the sagittal plane of the thigh joint
(x forward, z up, metres):

- swing, phi in [0, pi), s = phi / pi: x = -L/2 cos(pi s), z = z0 + H sin(pi s)   (foot forward, lifted)
- stance, phi in [pi, 2 pi), s = phi / pi - 1: x = L/2 cos(pi s), z = z0          (foot backward, on ground)

with z0 the home pose's foot height, H the swing height, and L = v_x / (2 f) the stroke that a 50%
duty factor needs to carry the trunk at v_x when stepping at f (clipped to `MAX_STROKE`). In stand
mode L = 0 and H = 0. Joint angles come from closed-form 2-link inverse kinematics (equal thigh and
calf lengths); the gravity-compensation offsets of `DEFAULT_JOINT_POSE` are added so that stance
holds the robot's weight as the stand pose does (without them the legs fold under Kp = 20). A
trot carries the weight on two legs, not four, so in walk mode the offsets are scaled by
`STANCE_LOAD_GAIN` in stance and `SWING_LOAD_GAIN` in swing (a swing leg carries only itself).
"""

from __future__ import annotations

import numpy as np

from mw_lib.go1 import constants as c

# Swing apex height above the stance height (m).
SWING_HEIGHT = 0.07
# Longest fore-aft stroke of a foot relative to its hip (m).
MAX_STROKE = 0.24
# Foot height below the thigh joint at the home pose (m): 2 l cos(0.9 rad).
STANCE_DEPTH = c.THIGH_LENGTH * np.cos(c.HOME_LEG_POSE[1]) + c.CALF_LENGTH * np.cos(
    c.HOME_LEG_POSE[1] + c.HOME_LEG_POSE[2])
# Static servo offsets that hold the weight on four legs (DEFAULT - HOME), per joint.
GRAVITY_OFFSETS = c.DEFAULT_JOINT_POSE - c.HOME_JOINT_POSE
# Scale of those offsets for a stance leg of a trot (two legs carry the weight) and a swing leg.
STANCE_LOAD_GAIN = 2.0
SWING_LOAD_GAIN = 0.5


def stroke_length(vx_cmd, freq_hz, max_stroke=MAX_STROKE):
    """Returns the fore-aft stroke L = v_x / (2 f) (m), clipped to [0, max_stroke] (m)."""
    return np.clip(np.asarray(vx_cmd, float) / (2.0 * np.asarray(freq_hz, float)), 0.0, max_stroke)


def foot_targets(phi, stroke, swing_height, per_leg: bool = False):
    """Returns foot positions (x, z) relative to each thigh joint, each (..., 4), in metres.

    Args:
      phi: oscillator phases (..., 4), rad.
      stroke: stroke length per env (...,), m.
      swing_height: swing apex height per env (...,), m; with `per_leg`, per leg (..., 4).
    """
    phi = np.mod(phi, 2 * np.pi)
    stroke = np.asarray(stroke, float)[..., None]
    height = np.asarray(swing_height, float) if per_leg else np.asarray(swing_height, float)[..., None]
    swing = phi < np.pi
    s = np.where(swing, phi / np.pi, phi / np.pi - 1.0)
    x = np.where(swing, -0.5 * stroke * np.cos(np.pi * s), 0.5 * stroke * np.cos(np.pi * s))
    z = -STANCE_DEPTH + np.where(swing, height * np.sin(np.pi * s), 0.0)
    return x, z


def leg_inverse_kinematics(x, z):
    """Returns (hip, knee) angles (rad) that put the foot at (x, z) in the thigh-joint frame.

    Closed form for equal link lengths l: the foot lies at distance d = 2 l cos(q_knee / 2) along
    the direction gamma = q_hip + q_knee / 2 from straight down; knees bend backward (q_knee < 0).
    """
    length = c.THIGH_LENGTH
    d = np.clip(np.hypot(x, z), 0.05, 2 * length * 0.999)
    knee = -2.0 * np.arccos(d / (2 * length))
    gamma = np.arctan2(-x, -z)
    return gamma - 0.5 * knee, knee


def joint_targets(phi, vx_cmd, freq_hz, stand, max_stroke=MAX_STROKE,
                  swing_height=(SWING_HEIGHT, SWING_HEIGHT)):
    """Returns the prior's 12 joint targets (..., 12) in the paper's leg order.

    Args:
      phi: oscillator phases (..., 4), rad.
      vx_cmd: forward velocity command (...,), m/s.
      freq_hz: commanded stepping frequency (...,), Hz.
      stand: stand-mode flags (...,): the feet stay at the home pose.
      max_stroke: longest stroke (m); below v_x / (2 max_stroke) Hz the prior walks slower than v_x.
      swing_height: swing apex height (m) of the (front, hind) feet above the stance height.
    """
    stand = np.asarray(stand, bool)
    stroke = np.where(stand, 0.0, stroke_length(vx_cmd, freq_hz, max_stroke))
    front, hind = (float(h) for h in swing_height)
    height = np.where(stand[..., None], 0.0, np.array([front, front, hind, hind]))
    x, z = foot_targets(phi, stroke, height, per_leg=True)
    hip, knee = leg_inverse_kinematics(x, z)
    abduction = np.zeros_like(hip)
    q = np.stack([abduction, hip, knee], axis=-1).reshape(*hip.shape[:-1], c.N_JOINTS)
    in_stance = np.mod(phi, 2 * np.pi) >= np.pi
    gain = np.where(stand[..., None], 1.0, np.where(in_stance, STANCE_LOAD_GAIN, SWING_LOAD_GAIN))
    return q + GRAVITY_OFFSETS * np.repeat(gain, 3, axis=-1)
