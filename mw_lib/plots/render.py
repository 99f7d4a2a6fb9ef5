"""Offscreen rendering of batched-task states with MuJoCo (EGL on a headless machine)."""

from __future__ import annotations

import mujoco
import numpy as np

from mw_lib.go1 import constants as c
from mw_lib.go1.model import build_model

_STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


class StateRenderer:
    """Renders full-physics state vectors of the Go1 model (same layout as `BatchedPhaseTracking`).

    The rendered model has full contacts and the RF leg lit; its state layout equals the training
    model's (contacts don't change the state), so states of either can be shown.
    """

    def __init__(self, height: int = 240, width: int = 320, camera: str = c.TRACKING_CAMERA):
        self.model = mujoco.MjModel.from_xml_string(build_model(feet_only=False).to_xml_string())
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        self.camera = camera

    def render(self, state: np.ndarray) -> np.ndarray:
        """Returns an (H, W, 3) uint8 image of the robot in `state`."""
        mujoco.mj_setState(self.model, self.data, np.asarray(state, dtype=float), _STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, camera=self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()
