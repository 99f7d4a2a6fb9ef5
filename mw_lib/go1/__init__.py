"""The Unitree Go1 model: constants, the MJCF builder, the `Physics` accessors and a stand env."""

from mw_lib.go1 import constants
from mw_lib.go1.model import build_model
from mw_lib.go1.physics import Go1Layout, Physics, gravity_in_base


def load_physics(feet_only: bool = False, **model_kwargs) -> Physics:
    """Returns a `Physics` of the Go1 on its floor, at the home keyframe."""
    root = build_model(feet_only=feet_only, **model_kwargs)
    physics = Physics.from_xml_string(root.to_xml_string())
    reset_to_home(physics)
    return physics


def reset_to_home(physics: Physics, joint_offsets=None, ctrl=None) -> None:
    """Resets the simulation to the home keyframe, at rest, feet on the floor.

    Args:
      joint_offsets: optional (12,) offsets (rad) added to the home joint angles.
      ctrl: optional (12,) servo targets; the keyframe's (the home pose) by default.
    """
    key = physics.model.name2id(constants.HOME_KEYFRAME, "key")
    # reset_context() resets all of mjData first (qpos to the model's qpos0, i.e. straight legs),
    # so everything must be set inside one context.
    with physics.reset_context():
        physics.data.qpos[:] = physics.model.key_qpos[key]
        physics.data.qvel[:] = 0
        if joint_offsets is not None:
            physics.data.qpos[physics.layout.qpos_joints] += joint_offsets
        place_on_floor(physics)
        physics.data.ctrl[:] = physics.model.key_ctrl[key] if ctrl is None else ctrl


def place_on_floor(physics: Physics, clearance: float = 0.0) -> None:
    """Shifts the trunk vertically so that the lowest foot sphere rests `clearance` m above the floor.

    Call after changing joint angles at reset: a foot started inside the floor is pushed out by
    the contact solver with hundreds of newtons and launches the robot.
    """
    import mujoco

    mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)
    lowest = physics.data.site_xpos[physics.layout.foot_sites, 2].min() - constants.FOOT_RADIUS
    physics.data.qpos[2] += clearance - lowest
    mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)


__all__ = ["constants", "build_model", "Go1Layout", "Physics", "gravity_in_base", "load_physics",
           "reset_to_home", "place_on_floor"]
