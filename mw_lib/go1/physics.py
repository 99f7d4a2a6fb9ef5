"""Named accessors of the Go1 state, shared by the dm_control `Physics` and the batched stepper.

`Go1Layout` resolves every name once into array indices of a compiled `mujoco.MjModel`; its
methods read a raw `mujoco.MjData` (or arrays of sensor data), so the dm_control task and the
batched training stepper compute every quantity with the same code.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import mujoco
import numpy as np
from dm_control.mujoco import engine

from mw_lib.go1 import constants as c


@dataclasses.dataclass(frozen=True)
class Go1Layout:
    """Index arrays of the Go1's named elements in one compiled model (leg order RF, LF, RH, LH)."""

    qpos_joints: np.ndarray  # (12,) qpos addresses of the leg joints
    qvel_joints: np.ndarray  # (12,) qvel addresses of the leg joints
    touch: np.ndarray  # (4,) sensordata addresses of the foot touch sensors
    gyro: np.ndarray  # (3,) sensordata addresses of the IMU gyro
    accelerometer: np.ndarray  # (3,)
    orientation: np.ndarray  # (4,) framequat of the IMU site (w, x, y, z)
    velocimeter: np.ndarray  # (3,) base linear velocity in the base frame
    joint_pos: np.ndarray  # (12,) sensordata addresses of the joint angle sensors
    joint_vel: np.ndarray  # (12,) sensordata addresses of the joint velocity sensors
    joint_torque: np.ndarray  # (12,) sensordata addresses of the actuator torque sensors
    trunk_body: int
    foot_sites: np.ndarray  # (4,) site ids
    foot_geoms: np.ndarray  # (4,) geom ids
    floor_geom: int
    total_mass: float

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "Go1Layout":
        def obj(kind, name):
            index = mujoco.mj_name2id(model, kind, name)
            if index < 0:
                raise KeyError(f"model has no {kind.name} named {name!r}")
            return index

        def sensor(name):
            i = obj(mujoco.mjtObj.mjOBJ_SENSOR, name)
            adr = model.sensor_adr[i]
            return np.arange(adr, adr + model.sensor_dim[i])

        joints = [obj(mujoco.mjtObj.mjOBJ_JOINT, n) for n in c.JOINT_NAMES]
        return cls(
            qpos_joints=np.array([model.jnt_qposadr[j] for j in joints]),
            qvel_joints=np.array([model.jnt_dofadr[j] for j in joints]),
            touch=np.concatenate([sensor(n) for n in c.TOUCH_SENSORS]),
            gyro=sensor(c.GYRO_SENSOR),
            accelerometer=sensor(c.ACCELEROMETER_SENSOR),
            orientation=sensor(c.ORIENTATION_SENSOR),
            velocimeter=sensor(c.VELOCIMETER_SENSOR),
            joint_pos=np.concatenate([sensor(f"{n}_pos") for n in c.JOINT_NAMES]),
            joint_vel=np.concatenate([sensor(f"{n}_vel") for n in c.JOINT_NAMES]),
            joint_torque=np.concatenate([sensor(f"{n}_torque") for n in c.JOINT_NAMES]),
            trunk_body=obj(mujoco.mjtObj.mjOBJ_BODY, c.ROOT_BODY),
            foot_sites=np.array([obj(mujoco.mjtObj.mjOBJ_SITE, n) for n in c.FOOT_NAMES]),
            foot_geoms=np.array([obj(mujoco.mjtObj.mjOBJ_GEOM, n) for n in c.FOOT_NAMES]),
            floor_geom=obj(mujoco.mjtObj.mjOBJ_GEOM, c.FLOOR_GEOM),
            total_mass=float(np.sum(model.body_mass)),
        )

    # Accessors on sensor data (work on (..., nsensordata) arrays, e.g. rollout output).
    def foot_forces(self, sensordata: np.ndarray) -> np.ndarray:
        """Returns the feet's contact normal forces (..., 4) in N."""
        return sensordata[..., self.touch]

    def normalized_grf(self, sensordata: np.ndarray) -> np.ndarray:
        """Returns G_i = min(N_i / (g M), 1) (..., 4), dimensionless."""
        return np.minimum(self.foot_forces(sensordata) / (c.GRAVITY * self.total_mass), 1.0)

    def base_angular_velocity(self, sensordata: np.ndarray) -> np.ndarray:
        """Returns the trunk's angular velocity in the base frame (..., 3), rad/s (IMU gyro)."""
        return sensordata[..., self.gyro]

    def base_velocity(self, sensordata: np.ndarray) -> np.ndarray:
        """Returns the trunk's linear velocity in the base frame (..., 3), m/s."""
        return sensordata[..., self.velocimeter]

    def base_quaternion(self, sensordata: np.ndarray) -> np.ndarray:
        """Returns the trunk's orientation quaternion (w, x, y, z) in the world frame (..., 4)."""
        return sensordata[..., self.orientation]

    def joint_angles(self, sensordata: np.ndarray) -> np.ndarray:
        """Returns the 12 joint angles (..., 12), rad."""
        return sensordata[..., self.joint_pos]

    def joint_velocities(self, sensordata: np.ndarray) -> np.ndarray:
        """Returns the 12 joint velocities (..., 12), rad/s."""
        return sensordata[..., self.joint_vel]

    def joint_torques(self, sensordata: np.ndarray) -> np.ndarray:
        """Returns the 12 actuator torques (..., 12), N m, after the torque limit."""
        return sensordata[..., self.joint_torque]


def gravity_in_base(quat: np.ndarray) -> np.ndarray:
    """Returns the unit gravity direction in the base frame (..., 3) for base quaternions (w,x,y,z).

    This is R^T (0, 0, -1), R the base-to-world rotation: (0, 0, -1) when the trunk is level.
    """
    w, x, y, z = (quat[..., i] for i in range(4))
    # Third row of R (R[2, :]) negated = R^T (0, 0, -1).
    return -np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)


def roll_pitch_deg(quat: np.ndarray) -> tuple[float, float]:
    """Roll (about the base x axis, positive: the left side up) and pitch (about y, positive: the
    nose down) in degrees of one base quaternion (w, x, y, z), as ZYX Euler angles."""
    w, x, y, z = (float(v) for v in quat)
    roll = np.degrees(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))
    pitch = np.degrees(np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0)))
    return float(roll), float(pitch)


class Physics(engine.Physics):
    """The Go1's `Physics`, with named accessors in the paper's leg order (RF, LF, RH, LH).

    `add_substep_callback(fn)` registers fn(physics) to run after every physics step: this is how
    the oscillators are integrated inside the control step (at 1 kHz, sub-stepped).
    """

    _layout: Go1Layout | None = None
    _substep_callbacks: tuple = ()

    @property
    def layout(self) -> Go1Layout:
        if self._layout is None:
            self._layout = Go1Layout.from_model(self.model.ptr)
        return self._layout

    def reload_from_mjcf_model(self, *args, **kwargs):  # pragma: no cover - dm_control hook
        self._layout = None
        return super().reload_from_mjcf_model(*args, **kwargs)

    def add_substep_callback(self, fn: Callable[["Physics"], None]) -> None:
        self._substep_callbacks = self._substep_callbacks + (fn,)

    def clear_substep_callbacks(self) -> None:
        self._substep_callbacks = ()

    def step(self, nstep: int = 1) -> None:
        if not self._substep_callbacks:
            return super().step(nstep)
        for _ in range(nstep):
            super().step(1)
            for fn in self._substep_callbacks:
                fn(self)

    # --- accessors -------------------------------------------------------------------------
    def joint_angles(self) -> np.ndarray:
        """Returns the 12 leg joint angles (rad), leg-major in the paper's order."""
        return self.data.qpos[self.layout.qpos_joints].copy()

    def joint_velocities(self) -> np.ndarray:
        """Returns the 12 leg joint velocities (rad/s)."""
        return self.data.qvel[self.layout.qvel_joints].copy()

    def joint_torques(self) -> np.ndarray:
        """Returns the 12 actuator torques applied at the joints (N m), after the torque limit."""
        return self.data.actuator_force.copy()

    def foot_forces(self) -> np.ndarray:
        """Returns the feet's contact normal forces (4,) in N (touch sensors)."""
        return self.layout.foot_forces(self.data.sensordata).copy()

    def normalized_grf(self) -> np.ndarray:
        """Returns the normalized GRF G_i = min(N_i / (g M), 1) of each foot (4,)."""
        return self.layout.normalized_grf(self.data.sensordata).copy()

    def base_height(self) -> float:
        """Returns the trunk origin's height above the floor (m)."""
        return float(self.data.xpos[self.layout.trunk_body, 2])

    def base_position(self) -> np.ndarray:
        """Returns the trunk origin's position in the world frame (m)."""
        return self.data.xpos[self.layout.trunk_body].copy()

    def base_velocity(self) -> np.ndarray:
        """Returns the trunk's linear velocity in the base frame (m/s)."""
        return self.layout.base_velocity(self.data.sensordata).copy()

    def base_angular_velocity(self) -> np.ndarray:
        """Returns the trunk's angular velocity in the base frame (rad/s)."""
        return self.layout.base_angular_velocity(self.data.sensordata).copy()

    def base_quaternion(self) -> np.ndarray:
        """Returns the trunk's orientation (w, x, y, z) in the world frame."""
        return self.layout.base_quaternion(self.data.sensordata).copy()

    def gravity_in_base(self) -> np.ndarray:
        """Returns the unit gravity vector in the base frame (3,)."""
        return gravity_in_base(self.base_quaternion())

    def accelerometer(self) -> np.ndarray:
        """Returns the IMU's specific force in the base frame (m/s^2)."""
        return self.data.sensordata[self.layout.accelerometer].copy()

    def trunk_tilt(self) -> float:
        """Returns the angle between the trunk's z axis and the world's z axis (rad)."""
        return float(np.arccos(np.clip(-self.gravity_in_base()[2], -1.0, 1.0)))

    def foot_positions(self) -> np.ndarray:
        """Returns the foot centres in the world frame (4, 3), m."""
        return self.data.site_xpos[self.layout.foot_sites].copy()

    def foot_positions_egocentric(self) -> np.ndarray:
        """Returns the foot centres in the trunk frame (4, 3), m."""
        trunk = self.layout.trunk_body
        rot = self.data.xmat[trunk].reshape(3, 3)
        return (self.foot_positions() - self.data.xpos[trunk]) @ rot

    def total_mass(self) -> float:
        """Returns the robot's total mass (kg)."""
        return self.layout.total_mass
