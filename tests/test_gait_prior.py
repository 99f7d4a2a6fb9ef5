"""The phase-driven foot-trajectory prior: trajectories, inverse kinematics, load compensation."""

import numpy as np
import pytest

from mw_lib.go1 import constants as c
from mw_lib.go1 import gait_prior as gp


def forward_kinematics(hip, knee):
    """Foot (x, z) in the thigh-joint frame, worked out by hand for the Go1's sagittal chain."""
    l1, l2 = c.THIGH_LENGTH, c.CALF_LENGTH
    return (-l1 * np.sin(hip) - l2 * np.sin(hip + knee), -l1 * np.cos(hip) - l2 * np.cos(hip + knee))


@pytest.mark.parametrize("x, z", [(0.0, -0.2648), (0.1, -0.25), (-0.12, -0.22), (0.05, -0.3)])
def test_inverse_kinematics_inverts_forward_kinematics(x, z):
    hip, knee = gp.leg_inverse_kinematics(np.array(x), np.array(z))
    assert knee < 0  # the Go1's knees bend backward
    np.testing.assert_allclose(forward_kinematics(hip, knee), (x, z), atol=1e-9)


def test_home_pose_is_the_mid_stance_target():
    hip, knee = gp.leg_inverse_kinematics(np.array(0.0), np.array(-gp.STANCE_DEPTH))
    np.testing.assert_allclose([hip, knee], [0.9, -1.8], atol=1e-9)


def test_trajectory_lifts_in_swing_and_sweeps_back_in_stance():
    phi = np.linspace(0, 2 * np.pi, 9)[:-1][None, :].repeat(1, 0)
    x, z = gp.foot_targets(phi.reshape(2, 4), np.array([0.2, 0.2]), np.array([0.07, 0.07]))
    x, z = x.ravel(), z.ravel()
    # Swing (phi < pi): from the back (-L/2) through the apex (+H at pi/2) to the front.
    np.testing.assert_allclose([x[0], x[2]], [-0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(z[2], -gp.STANCE_DEPTH + 0.07)
    # Stance: on the ground, front to back, mid-stance (3 pi / 2) under the hip.
    np.testing.assert_allclose(z[4:], -gp.STANCE_DEPTH)
    np.testing.assert_allclose([x[4], x[6]], [0.1, 0.0], atol=1e-12)
    assert x[5] > x[6] > x[7]


def test_stroke_carries_the_trunk_at_the_commanded_speed():
    np.testing.assert_allclose(gp.stroke_length(0.8, 4.0), 0.1)  # v / (2 f) with 50% duty
    assert gp.stroke_length(0.8, 1.0) == gp.MAX_STROKE


def test_a_longer_stroke_limit_lets_the_prior_carry_the_command_at_lower_frequencies():
    # 0.8 m/s at 1.5 Hz needs L = 0.8 / 3 = 0.267 m: the default limit (0.24 m) clips it.
    assert gp.stroke_length(0.8, 1.5) == gp.MAX_STROKE < 0.8 / 3
    np.testing.assert_allclose(gp.stroke_length(0.8, 1.5, max_stroke=0.32), 0.8 / 3)
    assert gp.stroke_length(0.8, 1.0, max_stroke=0.32) == 0.32
    phi = np.array([[0.0, np.pi, 0.0, np.pi]])  # swing start (foot back) for legs 0 and 2
    short = gp.joint_targets(phi, np.array([0.8]), np.array([1.5]), np.array([False]))
    long = gp.joint_targets(phi, np.array([0.8]), np.array([1.5]), np.array([False]), max_stroke=0.32)
    same = gp.joint_targets(phi, np.array([0.8]), np.array([3.0]), np.array([False]), max_stroke=0.32)
    assert not np.allclose(short, long)
    # At 3 Hz (L = 0.133 m) neither limit binds: the targets are those of the default prior.
    np.testing.assert_allclose(same, gp.joint_targets(phi, np.array([0.8]), np.array([3.0]), np.array([False])))


def test_stand_mode_holds_the_default_pose_and_walk_stance_doubles_the_load_offsets():
    phi = np.full((1, 4), 1.5 * np.pi)
    stand = gp.joint_targets(phi, np.array([0.0]), np.array([2.0]), np.array([True]))
    np.testing.assert_allclose(stand[0], c.DEFAULT_JOINT_POSE, atol=1e-9)
    walk = gp.joint_targets(phi, np.array([0.0001]), np.array([2.0]), np.array([False]))
    np.testing.assert_allclose(walk[0], c.HOME_JOINT_POSE + gp.STANCE_LOAD_GAIN * gp.GRAVITY_OFFSETS,
                               atol=1e-3)


def test_front_and_hind_swing_apexes_are_set_apart_and_the_default_is_unchanged():
    """`swing_height` = (front, hind): the apex of the front legs (RF, LF) and of the hind legs
    (RH, LH) above the stance height at mid-swing; the default (0.07, 0.07) is the prior every
    policy before the field was trained with, to the last bit."""
    phi = np.full((1, 4), np.pi / 2)  # mid-swing on every leg: the apex
    stroke = np.zeros(1)
    x, z = gp.foot_targets(phi, stroke, np.array([[0.10, 0.10, 0.07, 0.07]]), per_leg=True)
    np.testing.assert_allclose(z[0] + gp.STANCE_DEPTH, [0.10, 0.10, 0.07, 0.07])
    rng = np.random.default_rng(0)
    phi = rng.uniform(0, 2 * np.pi, (20, 4))
    vx, f, stand = rng.uniform(0, 1, 20), rng.uniform(1.5, 4, 20), rng.uniform(size=20) < 0.2
    base = gp.joint_targets(phi, vx, f, stand)
    np.testing.assert_array_equal(gp.joint_targets(phi, vx, f, stand, swing_height=(0.07, 0.07)), base)
    high = gp.joint_targets(phi, vx, f, stand, swing_height=(0.10, 0.07))
    np.testing.assert_array_equal(high[:, 6:], base[:, 6:])  # hind legs untouched
    swinging = (np.mod(phi[:, :2], 2 * np.pi) < np.pi) & ~stand[:, None]
    moved = np.abs(high[:, :6] - base[:, :6]).reshape(20, 2, 3).max(axis=-1) > 1e-9
    np.testing.assert_array_equal(moved, swinging & (np.sin(phi[:, :2]) > 1e-9))  # front legs in swing only
    # The apex is reached: forward kinematics of the front targets at mid-swing, stroke 0.
    q = gp.joint_targets(np.full((1, 4), np.pi / 2), np.zeros(1), np.full(1, 2.0), np.zeros(1, bool),
                         swing_height=(0.10, 0.07)) - gp.GRAVITY_OFFSETS * gp.SWING_LOAD_GAIN
    _, z_rf = forward_kinematics(q[0, 1], q[0, 2])
    np.testing.assert_allclose(z_rf, -gp.STANCE_DEPTH + 0.10, atol=1e-9)
