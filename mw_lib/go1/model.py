"""Builds the Go1 MJCF in code with `dm_control.mjcf`, from the numbers in `constants`.

`build_model(...)` returns an `mjcf.RootElement` holding the robot on a floor, with PD position
servos, sensors (foot touch, IMU, joint state, base velocity), cameras and a home keyframe.
"""

from __future__ import annotations

import numpy as np
from dm_control import mjcf

from mw_lib.go1 import constants as c

# Collision bitmasks: robot geoms collide with the floor only, never with each other.
_ROBOT_CONTYPE, _ROBOT_CONAFFINITY = 1, 0
_FLOOR_CONTYPE, _FLOOR_CONAFFINITY = 1, 1
# Geom groups: 0 collision+visual (floor, feet), 1 visual-only decorations.
_VISUAL_GROUP = 1


def _collides(enabled: bool) -> dict:
    """Returns contype/conaffinity attributes for a robot geom that does / doesn't touch the floor."""
    if enabled:
        return dict(contype=_ROBOT_CONTYPE, conaffinity=_ROBOT_CONAFFINITY)
    return dict(contype=0, conaffinity=0)


def _look_at(pos, target=(0.0, 0.0, 0.0)) -> tuple:
    """Returns MJCF `xyaxes` of a camera at `pos` looking at `target` with the world's z up."""
    forward = np.asarray(target, float) - np.asarray(pos, float)
    forward /= np.linalg.norm(forward)
    x_axis = np.cross(forward, (0.0, 0.0, 1.0))
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(x_axis, forward)
    return tuple(np.round(np.concatenate([x_axis, y_axis]), 6))


def _add_scene(root: mjcf.RootElement) -> None:
    """Adds the floor, lights, sky and textures."""
    root.asset.add("texture", name="skybox", type="skybox", builtin="gradient",
                   rgb1=(0.4, 0.6, 0.8), rgb2=(0.0, 0.0, 0.0), width=256, height=256)
    root.asset.add("texture", name="grid", type="2d", builtin="checker", rgb1=(0.15, 0.2, 0.25),
                   rgb2=(0.25, 0.3, 0.35), width=300, height=300, mark="edge",
                   markrgb=(0.4, 0.45, 0.5))
    root.asset.add("material", name="grid", texture="grid", texrepeat=(1, 1), texuniform=True,
                   reflectance=0.1)
    root.worldbody.add("light", name="sun", pos=(0, 0, 4), dir=(0, 0, -1), directional=True,
                       diffuse=(0.7, 0.7, 0.7))
    root.worldbody.add("geom", name=c.FLOOR_GEOM, type="plane", size=(0, 0, 0.05),
                       material="grid", friction=c.FLOOR_FRICTION,
                       contype=_FLOOR_CONTYPE, conaffinity=_FLOOR_CONAFFINITY)


def _add_leg(trunk, leg_index: int, feet_only: bool, mark_rf: bool):
    """Adds one leg (hip, thigh, calf, foot) to the trunk body and returns its foot site."""
    leg = c.LEG_NAMES[leg_index]
    front = c.LEG_FRONT_SIGN[leg_index]
    left = c.LEG_LEFT_SIGN[leg_index]
    lit = mark_rf and leg_index == c.MUSIC_LEG
    leg_material = "rf_lit" if lit else "leg"
    limb_collides = not feet_only

    hip = trunk.add("body", name=f"{leg}_hip", pos=(front * c.HIP_OFFSET_X, left * c.HIP_OFFSET_Y, 0))
    hx, hy, hz = c.HIP_COM_ABS
    hip.add("inertial", mass=c.HIP_MASS, pos=(-front * hx, left * hy, hz),
            diaginertia=c.HIP_INERTIA)
    hip.add("joint", name=c.joint_name(leg, "abduction"), axis=(1, 0, 0),
            range=c.JOINT_RANGE["abduction"], damping=c.JOINT_DAMPING["abduction"])
    hip.add("geom", name=f"{leg}_hip_geom", type="cylinder",
            size=(c.HIP_CYL_RADIUS, c.HIP_CYL_HALF_HEIGHT), quat=(1, 1, 0, 0),
            pos=(0, left * 0.5 * c.THIGH_OFFSET_Y, 0), material="hip", **_collides(limb_collides))

    thigh = hip.add("body", name=f"{leg}_thigh", pos=(0, left * c.THIGH_OFFSET_Y, 0))
    tx, ty, tz = c.THIGH_COM_ABS
    thigh.add("inertial", mass=c.THIGH_MASS, pos=(tx, -left * ty, tz), diaginertia=c.THIGH_INERTIA)
    thigh.add("joint", name=c.joint_name(leg, "hip"), axis=(0, 1, 0), range=c.JOINT_RANGE["hip"],
              damping=c.JOINT_DAMPING["hip"])
    thigh.add("geom", name=f"{leg}_thigh_geom", type="capsule", size=(c.THIGH_CAPSULE_RADIUS,),
              fromto=(0, 0, 0, 0, 0, -c.THIGH_CAPSULE_LENGTH), material=leg_material,
              **_collides(limb_collides))
    # A wider visual shell so the thigh reads as the Go1's flat thigh plate.
    thigh.add("geom", name=f"{leg}_thigh_shell", type="box", size=(0.022, 0.012, 0.08),
              pos=(0, 0, -0.09), material=leg_material, group=_VISUAL_GROUP, contype=0,
              conaffinity=0, mass=0)

    calf = thigh.add("body", name=f"{leg}_calf", pos=(0, 0, -c.THIGH_LENGTH))
    calf.add("inertial", mass=c.CALF_MASS, pos=c.CALF_COM, diaginertia=c.CALF_INERTIA)
    calf.add("joint", name=c.joint_name(leg, "knee"), axis=(0, 1, 0), range=c.JOINT_RANGE["knee"],
             damping=c.JOINT_DAMPING["knee"])
    calf.add("geom", name=f"{leg}_calf_geom", type="capsule", size=(c.CALF_CAPSULE_RADIUS,),
             fromto=(0, 0, 0, 0, 0, -c.CALF_CAPSULE_LENGTH), material=leg_material,
             **_collides(limb_collides))
    foot_pos = (0, 0, -c.CALF_LENGTH)
    calf.add("geom", name=c.foot_name(leg), type="sphere", size=(c.FOOT_RADIUS,), pos=foot_pos,
             friction=c.FOOT_FRICTION, condim=c.FOOT_CONDIM, solimp=c.FOOT_SOLIMP,
             material="rf_lit" if lit else "foot", **_collides(True))
    return calf.add("site", name=c.foot_name(leg), pos=foot_pos, size=(c.TOUCH_SITE_RADIUS,),
                    group=4, rgba=(0, 0, 0, 0))


def build_model(feet_only: bool = False, kp: float = c.DEFAULT_KP, kd: float = c.DEFAULT_KD,
                mark_rf: bool = True, timestep: float = c.PHYSICS_TIMESTEP,
                terrain: bool = False) -> mjcf.RootElement:
    """Returns the Go1-on-a-floor MJCF model.

    Args:
      feet_only: if True only the feet collide with the floor (faster; for training); otherwise the
        trunk, hips and legs collide with the floor as well (falls look right).
      kp: position gain of the joint servos (N m / rad).
      kd: velocity gain of the joint servos (N m s / rad).
      mark_rf: colour the RF leg (the leg bound to the music) and make it glow.
      timestep: physics step (s).
      terrain: add the rough-ground heightfield on the floor (`mw_lib.go1.terrain`; flat until
        its heights are drawn).
    """
    root = mjcf.RootElement(model="go1")
    root.compiler.angle = "radian"  # joint ranges are in radians (degrees is MJCF's default)
    root.option.timestep = timestep
    root.option.cone = "elliptic"
    root.option.impratio = c.IMPRATIO
    root.visual.headlight.ambient = (0.4, 0.4, 0.4)
    getattr(root.visual, "global").offwidth = 1280
    getattr(root.visual, "global").offheight = 720
    root.default.joint.armature = c.JOINT_ARMATURE
    root.default.joint.frictionloss = c.JOINT_FRICTIONLOSS
    root.default.joint.limited = True
    for name, rgba in (("trunk", c.RGBA_TRUNK), ("hip", c.RGBA_HIP), ("leg", c.RGBA_LEG),
                       ("foot", c.RGBA_FOOT), ("face", c.RGBA_FACE), ("eye", c.RGBA_EYE)):
        root.asset.add("material", name=name, rgba=rgba, specular=0.3, shininess=0.3)
    root.asset.add("material", name="rf_lit", rgba=c.RGBA_RF_LIT, emission=c.RF_EMISSION)
    _add_scene(root)
    if terrain:
        from mw_lib.go1.terrain import add_terrain

        add_terrain(root)

    trunk = root.worldbody.add("body", name=c.ROOT_BODY, pos=(0, 0, c.HOME_TRUNK_HEIGHT))
    trunk.add("freejoint", name="root")
    trunk.add("inertial", mass=c.TRUNK_MASS, pos=c.TRUNK_COM, diaginertia=c.TRUNK_INERTIA,
              quat=c.TRUNK_INERTIA_QUAT)
    trunk.add("geom", name="trunk_box", type="box", size=c.TRUNK_BOX_HALF, material="trunk",
              **_collides(not feet_only))
    for side in (1, -1):
        trunk.add("geom", name=f"trunk_cyl_{'left' if side > 0 else 'right'}", type="cylinder",
                  size=(c.TRUNK_CYL_RADIUS, c.TRUNK_CYL_HALF_LENGTH), quat=(1, 0, 1, 0),
                  pos=(0, side * c.TRUNK_CYL_Y, 0), material="trunk", group=_VISUAL_GROUP,
                  contype=0, conaffinity=0, mass=0)
    # The face: a dark plate at the front with two camera "eyes", so the heading reads at a glance.
    front_x = c.TRUNK_BOX_HALF[0]
    trunk.add("geom", name="face", type="box", size=(0.012, 0.075, 0.04), pos=(front_x + 0.01, 0, 0),
              material="face", group=_VISUAL_GROUP, contype=0, conaffinity=0, mass=0)
    for side in (1, -1):
        trunk.add("geom", name=f"eye_{side:+d}", type="sphere", size=(0.012,),
                  pos=(front_x + 0.022, side * 0.035, 0.005), material="eye",
                  group=_VISUAL_GROUP, contype=0, conaffinity=0, mass=0)
    trunk.add("site", name=c.IMU_SITE, pos=(0, 0, 0), size=(0.01,), group=4)
    # Cameras that follow the robot: a three-quarter view from the front right (the lit RF leg's
    # side) and a side view; both look at a point just below the trunk.
    look = (0.0, 0.0, -0.08)
    trunk.add("camera", name=c.TRACKING_CAMERA, mode="trackcom", pos=c.TRACKING_CAMERA_POS,
              xyaxes=_look_at(c.TRACKING_CAMERA_POS, look))
    trunk.add("camera", name=c.SIDE_CAMERA, mode="trackcom", pos=c.SIDE_CAMERA_POS,
              xyaxes=_look_at(c.SIDE_CAMERA_POS, look))

    foot_sites = [_add_leg(trunk, i, feet_only, mark_rf) for i in range(c.N_LEGS)]

    for leg in c.LEG_NAMES:
        for j in c.LEG_JOINTS:
            name = c.joint_name(leg, j)
            limit = c.TORQUE_LIMIT[j]
            # PD servo: torque = kp (target - q) - kd qdot, clipped to +-limit inside the step.
            root.actuator.add("position", name=name, joint=name, kp=kp, kv=kd,
                              ctrlrange=c.JOINT_RANGE[j], ctrllimited=True,
                              forcerange=(-limit, limit), forcelimited=True)

    for leg, site in zip(c.LEG_NAMES, foot_sites):
        root.sensor.add("touch", name=c.touch_sensor_name(leg), site=site)
    root.sensor.add("gyro", name=c.GYRO_SENSOR, site=c.IMU_SITE)
    root.sensor.add("accelerometer", name=c.ACCELEROMETER_SENSOR, site=c.IMU_SITE)
    root.sensor.add("framequat", name=c.ORIENTATION_SENSOR, objtype="site", objname=c.IMU_SITE)
    root.sensor.add("velocimeter", name=c.VELOCIMETER_SENSOR, site=c.IMU_SITE)
    for name in c.JOINT_NAMES:
        root.sensor.add("jointpos", name=f"{name}_pos", joint=name)
    for name in c.JOINT_NAMES:
        root.sensor.add("jointvel", name=f"{name}_vel", joint=name)
    for name in c.JOINT_NAMES:
        root.sensor.add("actuatorfrc", name=f"{name}_torque", actuator=name)

    qpos_home = np.concatenate([[0, 0, c.HOME_TRUNK_HEIGHT, 1, 0, 0, 0], c.HOME_JOINT_POSE])
    root.keyframe.add("key", name=c.HOME_KEYFRAME, qpos=qpos_home, ctrl=c.HOME_JOINT_POSE)
    return root


def to_xml_string(root: mjcf.RootElement) -> str:
    """Returns the model as one standalone MJCF string (no external assets)."""
    return root.to_xml_string()
