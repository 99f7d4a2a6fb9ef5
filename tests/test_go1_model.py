"""Behaviour of the Go1 model: mass, kinematics, standing under PD, limits, determinism, rendering."""

import mujoco
import numpy as np
import pytest

from mw_lib.go1 import constants as c
from mw_lib.go1 import load_physics, reset_to_home
from mw_lib.go1.model import build_model
from mw_lib.go1.standing import gravity_compensated_targets
from mw_lib.tasks.stand import stand

STAND_SECONDS = 5.0
# The band the trunk stays in while standing on the gravity-compensated default pose (m): the
# home pose's forward-kinematic height 0.2878 m less the soft foot contacts' ~1 cm penetration.
STAND_HEIGHT_BAND = (0.275, 0.292)


@pytest.fixture(scope="module", params=[False, True], ids=["full_contacts", "feet_only"])
def physics(request):
    return load_physics(feet_only=request.param)


def test_total_mass_is_the_menagerie_figure(physics):
    assert physics.total_mass() == pytest.approx(12.74, rel=0.01)


def test_home_foot_positions_match_hand_forward_kinematics(physics):
    reset_to_home(physics)
    # Hip 0.9 and knee -1.8 rad: the calf points 0.9 rad forward of vertical, the thigh 0.9 rad
    # back, so the foot lies straight below the thigh joint at 2 * 0.213 * cos(0.9) = 0.26481 m.
    depth = 2 * 0.213 * np.cos(0.9)
    expected = np.array([[0.1881, -(0.04675 + 0.08), -depth],
                         [0.1881, +(0.04675 + 0.08), -depth],
                         [-0.1881, -(0.04675 + 0.08), -depth],
                         [-0.1881, +(0.04675 + 0.08), -depth]])
    np.testing.assert_allclose(physics.foot_positions_egocentric(), expected, atol=1e-3)


def test_default_pose_constants_are_the_gravity_compensated_targets(physics):
    np.testing.assert_allclose(gravity_compensated_targets(physics), c.DEFAULT_JOINT_POSE, atol=2e-4)


@pytest.mark.parametrize("feet_only", [False, True])
def test_stands_under_pd_at_default_pose(feet_only):
    env = stand(time_limit=STAND_SECONDS, random=3, feet_only=feet_only)
    ts = env.reset()
    heights, tilts = [], []
    while not ts.last():
        ts = env.step(np.zeros(12))
        heights.append(env.physics.base_height())
        tilts.append(env.physics.trunk_tilt())
    settled = slice(len(heights) // 5, None)  # after the first second
    assert STAND_HEIGHT_BAND[0] < min(heights[settled]) and max(heights[settled]) < STAND_HEIGHT_BAND[1]
    assert np.degrees(max(tilts[settled])) < 5.0
    weight = c.GRAVITY * env.physics.total_mass()
    assert env.physics.foot_forces().sum() == pytest.approx(weight, rel=0.05)


def test_home_targets_without_compensation_kneel():
    """Why the default pose is compensated: targeting the home pose itself, Kp 20 kneels."""
    p = load_physics(feet_only=True)
    p.data.ctrl[:] = c.HOME_JOINT_POSE
    p.step(1500)
    assert p.base_height() < 0.23


def test_torque_limits_are_enforced():
    p = load_physics(feet_only=True)
    far = np.where(np.arange(12) % 3 == 2, c.JOINT_UPPER, c.JOINT_LOWER)  # large errors everywhere
    p.data.ctrl[:] = far
    p.step(1)
    np.testing.assert_array_less(np.abs(p.joint_torques()), c.TORQUE_LIMITS + 1e-9)
    assert np.any(np.isclose(np.abs(p.joint_torques()), c.TORQUE_LIMITS))


def test_pd_torque_is_kp_error_minus_kd_velocity():
    kp, kd = 20.0, 0.5
    p = load_physics(feet_only=True, kp=kp, kd=kd)
    p.data.qvel[6:] = 0.3
    p.data.ctrl[:] = p.joint_angles() + 0.05
    mujoco.mj_forward(p.model.ptr, p.data.ptr)
    expected = np.clip(kp * 0.05 - kd * 0.3, -c.TORQUE_LIMITS, c.TORQUE_LIMITS)
    np.testing.assert_allclose(p.joint_torques(), expected, atol=1e-9)


def test_joint_ranges_are_radians_and_enforced():
    model = mujoco.MjModel.from_xml_string(build_model().to_xml_string())
    knee = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "RF_knee")
    np.testing.assert_allclose(model.jnt_range[knee], c.JOINT_RANGE["knee"])
    # Servo targets are limited to the joint ranges too.
    np.testing.assert_allclose(model.actuator_ctrlrange[:, 0], c.JOINT_LOWER)
    p = load_physics(feet_only=True)
    p.data.ctrl[:] = c.JOINT_UPPER
    p.step(500)
    assert np.all(p.joint_angles() <= c.JOINT_UPPER + 0.05)


def test_same_seed_and_actions_give_identical_trajectories():
    def run(seed):
        env = stand(random=seed, time_limit=1.0)
        env.reset()
        rng = np.random.default_rng(0)
        out = []
        for _ in range(50):
            ts = env.step(rng.uniform(-0.2, 0.2, 12))
            out.append(np.concatenate(list(ts.observation.values())))
        return np.array(out)

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_observations_conform_to_spec_and_are_finite():
    env = stand(random=0, time_limit=0.5)
    spec = env.observation_spec()
    ts = env.reset()
    for _ in range(20):
        for name, value in ts.observation.items():
            assert value.shape == spec[name].shape, name
            assert np.all(np.isfinite(value)), name
        ts = env.step(np.zeros(12))


def test_sensor_accessors_agree_with_mujoco_state():
    p = load_physics()
    p.data.ctrl[:] = c.DEFAULT_JOINT_POSE
    p.step(100)
    np.testing.assert_allclose(p.joint_angles(), p.data.qpos[7:])
    np.testing.assert_allclose(p.joint_velocities(), p.data.qvel[6:])
    np.testing.assert_allclose(p.gravity_in_base(), [0, 0, -1], atol=0.05)
    assert p.normalized_grf().max() <= 1.0


def test_offscreen_render_is_not_blank():
    p = load_physics()
    image = p.render(120, 160, camera_id=c.TRACKING_CAMERA)
    assert image.shape == (120, 160, 3)
    assert image.std() > 10
    # The lit RF leg's orange appears in the picture.
    orange = (image[..., 0] > 180) & (image[..., 1] > 60) & (image[..., 1] < 170) & (image[..., 2] < 80)
    assert orange.sum() > 5
