"""Static standing: the servo targets that hold the home pose under gravity with PD gains."""

from __future__ import annotations

import mujoco
import numpy as np

from mw_lib.go1 import constants as c
from mw_lib.go1.physics import Physics


def foot_load_shares(physics: Physics) -> np.ndarray:
    """Returns the fraction of m g each foot carries in the home pose (4,), from the CoM's x.

    Feet lie under the hips (x = +-HIP_OFFSET_X); the lever rule splits the weight between the
    front and hind pairs, each pair splitting its share equally.
    """
    data = physics.data.ptr
    trunk = physics.layout.trunk_body
    com_x = data.subtree_com[trunk][0] - data.xpos[trunk][0]
    front = (c.HIP_OFFSET_X + com_x) / (2 * c.HIP_OFFSET_X)
    return np.array([front, front, 1 - front, 1 - front]) / 2


def gravity_compensated_targets(physics: Physics, kp: float = c.DEFAULT_KP) -> np.ndarray:
    """Returns servo targets (12,) with which PD control at gain kp holds the home pose statically.

    tau = gravity bias - sum_i J_i^T F_i, F_i = (0, 0, share_i m g) the floor's push on foot i;
    target = q_home + tau / kp (the velocity term vanishes at rest).
    """
    from mw_lib.go1 import reset_to_home  # local import: the package imports this module

    reset_to_home(physics)
    model, data = physics.model.ptr, physics.data.ptr
    mujoco.mj_forward(model, data)
    layout = physics.layout
    weight = c.GRAVITY * layout.total_mass
    tau = data.qfrc_bias[layout.qvel_joints].copy()
    for site, share in zip(layout.foot_sites, foot_load_shares(physics)):
        jacp = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, None, site)
        tau -= (jacp.T @ np.array([0.0, 0.0, share * weight]))[layout.qvel_joints]
    return c.HOME_JOINT_POSE + tau / kp
