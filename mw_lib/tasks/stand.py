"""Stand: the Go1 holds its default pose under PD control (the minimal environment of the model)."""

from __future__ import annotations

import collections

import numpy as np
from dm_control import mujoco as dm_mujoco  # noqa: F401  (keeps dm_control's GL setup first)
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import rewards

from mw_lib.go1 import constants as c
from mw_lib.go1 import reset_to_home
from mw_lib.go1.model import build_model
from mw_lib.go1.physics import Physics

# Episode length (s).
_DEFAULT_TIME_LIMIT = 5.0
# Trunk heights (m) at which the stand reward is 1; it decays to 0.1 over `_HEIGHT_MARGIN`.
_STAND_HEIGHT_BOUNDS = (0.25, 0.31)
_HEIGHT_MARGIN = 0.1
# Largest random offset of the initial joint angles from the home pose (rad).
_INIT_JOINT_NOISE = 0.05


def stand(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, feet_only=False,
          kp=c.DEFAULT_KP, kd=c.DEFAULT_KD):
    """Returns the Stand task: actions are joint-target offsets (rad) from the default pose."""
    root = build_model(feet_only=feet_only, kp=kp, kd=kd)
    physics = Physics.from_xml_string(root.to_xml_string())
    task = Stand(random=random)
    environment_kwargs = environment_kwargs or {}
    return control.Environment(physics, task, time_limit=time_limit,
                               control_timestep=c.CONTROL_TIMESTEP, **environment_kwargs)


class Stand(base.Task):
    """Hold the default pose; the reward is uprightness times a height band."""

    def __init__(self, random=None, default_pose=c.DEFAULT_JOINT_POSE):
        super().__init__(random=random)
        self._default_pose = np.asarray(default_pose, dtype=float)

    def initialize_episode(self, physics):
        noise = self.random.uniform(-_INIT_JOINT_NOISE, _INIT_JOINT_NOISE, c.N_JOINTS)
        reset_to_home(physics, joint_offsets=noise, ctrl=self._default_pose)
        super().initialize_episode(physics)

    def action_spec(self, physics):
        from dm_env import specs
        return specs.BoundedArray((c.N_JOINTS,), float, minimum=c.JOINT_LOWER - self._default_pose,
                                  maximum=c.JOINT_UPPER - self._default_pose, name="joint_offsets")

    def before_step(self, action, physics):
        target = np.clip(self._default_pose + np.asarray(action), c.JOINT_LOWER, c.JOINT_UPPER)
        physics.set_control(target)

    def get_observation(self, physics):
        obs = collections.OrderedDict()
        obs["joint_angles"] = physics.joint_angles()
        obs["joint_velocities"] = physics.joint_velocities()
        obs["gravity_in_base"] = physics.gravity_in_base()
        obs["base_angular_velocity"] = physics.base_angular_velocity()
        obs["base_velocity"] = physics.base_velocity()
        obs["foot_forces"] = physics.foot_forces()
        obs["base_height"] = np.array([physics.base_height()])
        return obs

    def get_reward(self, physics):
        upright = (1.0 - physics.gravity_in_base()[2] * -1.0)  # 0 when level
        upright_reward = rewards.tolerance(upright, bounds=(0.0, 0.005), margin=0.1)
        height_reward = rewards.tolerance(physics.base_height(), bounds=_STAND_HEIGHT_BOUNDS,
                                          margin=_HEIGHT_MARGIN)
        return float(upright_reward * height_reward)
