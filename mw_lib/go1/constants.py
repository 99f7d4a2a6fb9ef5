"""Every name and number of the Go1 model, from ../shared/go1_facts.md (MuJoCo Menagerie figures).

Frames: x forward, y left, z up. Legs in the paper's order RF, LF, RH, LH (Unitree FR, FL, RR, RL).
Lengths in metres, masses in kg, inertias in kg m^2, angles in radians, torques in N m.
"""

import numpy as np

# ---------------------------------------------------------------------------------------------
# Names.
# ---------------------------------------------------------------------------------------------
# Paper leg names, in the paper's order (index 0 = RF, the leg bound to the music).
LEG_NAMES = ("RF", "LF", "RH", "LH")
# Unitree names of the same legs, same order.
UNITREE_LEG_NAMES = ("FR", "FL", "RR", "RL")
# Joints of one leg, proximal to distal.
LEG_JOINTS = ("abduction", "hip", "knee")
# Leg index of the leg bound to the music (RF).
MUSIC_LEG = 0
ROOT_BODY = "trunk"
IMU_SITE = "imu"
FLOOR_GEOM = "floor"
# Rough ground (mw_lib.go1.terrain): a heightfield geom on the floor, built only when asked for.
TERRAIN_GEOM = "terrain"
TERRAIN_HFIELD = "terrain"
HOME_KEYFRAME = "home"
TRACKING_CAMERA = "track"
SIDE_CAMERA = "side"
# Camera positions relative to the trunk (m).
TRACKING_CAMERA_POS = (0.55, -0.75, 0.25)
SIDE_CAMERA_POS = (0.0, -0.95, 0.05)


def joint_name(leg: str, joint: str) -> str:
    """Returns the MJCF joint name, e.g. 'RF_knee'."""
    return f"{leg}_{joint}"


def foot_name(leg: str) -> str:
    """Returns the MJCF foot geom / site name, e.g. 'RF_foot'."""
    return f"{leg}_foot"


def touch_sensor_name(leg: str) -> str:
    """Returns the name of the foot's contact normal-force (touch) sensor."""
    return f"{leg}_touch"


JOINT_NAMES = tuple(joint_name(leg, j) for leg in LEG_NAMES for j in LEG_JOINTS)
FOOT_NAMES = tuple(foot_name(leg) for leg in LEG_NAMES)
TOUCH_SENSORS = tuple(touch_sensor_name(leg) for leg in LEG_NAMES)
GYRO_SENSOR = "imu_gyro"
ACCELEROMETER_SENSOR = "imu_accelerometer"
ORIENTATION_SENSOR = "imu_orientation"
VELOCIMETER_SENSOR = "base_velocimeter"
N_LEGS = 4
N_JOINTS = 12

# Per leg: +1 for front legs, -1 for hind legs (x sign); +1 for left legs, -1 for right (y sign).
LEG_FRONT_SIGN = np.array([1.0, 1.0, -1.0, -1.0])
LEG_LEFT_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])

# ---------------------------------------------------------------------------------------------
# Kinematics.
# ---------------------------------------------------------------------------------------------
# Abduction joint position on the trunk: (+-x, +-y, 0).
HIP_OFFSET_X = 0.1881
HIP_OFFSET_Y = 0.04675
# Thigh (hip pitch) joint offset from the abduction joint along y (left +, right -).
THIGH_OFFSET_Y = 0.08
THIGH_LENGTH = 0.213
CALF_LENGTH = 0.213
FOOT_RADIUS = 0.023

# ---------------------------------------------------------------------------------------------
# Masses and inertias (Menagerie; total 12.74 kg). CoM in body frame.
# ---------------------------------------------------------------------------------------------
TRUNK_MASS = 5.204
TRUNK_COM = (0.0223, 0.002, -0.0005)
TRUNK_INERTIA = (0.0716565, 0.0630105, 0.0168101)
TRUNK_INERTIA_QUAT = (-0.00342088, 0.705204, 0.000106698, 0.708996)
HIP_MASS = 0.68
# Hip CoM: x sign opposite to the leg's front sign, y sign with the leg's side (outward).
HIP_COM_ABS = (0.0049166, 0.00762615, -8.865e-05)
HIP_INERTIA = (0.000734064, 0.000468438, 0.000398719)
THIGH_MASS = 1.009
# Thigh CoM: y sign opposite to the leg's side (the thigh's mass lies inward of its joint).
THIGH_COM_ABS = (-0.00304722, 0.019315, -0.0305004)
THIGH_INERTIA = (0.00478717, 0.00460903, 0.000709268)
CALF_MASS = 0.195862
CALF_COM = (0.00429862, 0.000976676, -0.146197)
CALF_INERTIA = (0.00149767, 0.00148468, 3.58427e-05)
TOTAL_MASS = TRUNK_MASS + N_LEGS * (HIP_MASS + THIGH_MASS + CALF_MASS)  # 12.74 kg
GRAVITY = 9.81

# ---------------------------------------------------------------------------------------------
# Collision geometry (primitives, Menagerie approximations).
# ---------------------------------------------------------------------------------------------
TRUNK_BOX_HALF = (0.125, 0.04, 0.057)
TRUNK_CYL_RADIUS = 0.058
TRUNK_CYL_HALF_LENGTH = 0.125
TRUNK_CYL_Y = 0.04
HIP_CYL_RADIUS = 0.046
HIP_CYL_HALF_HEIGHT = 0.02
THIGH_CAPSULE_RADIUS = 0.015
THIGH_CAPSULE_LENGTH = 0.2
CALF_CAPSULE_RADIUS = 0.01
CALF_CAPSULE_LENGTH = 0.2
FOOT_FRICTION = (0.8, 0.02, 0.01)
# Menagerie uses condim 6 (torsional and rolling friction); we use 3 (sliding friction only, the
# usual point-foot contact of legged-robot training): 1.7x faster physics while walking.
FOOT_CONDIM = 3
FOOT_SOLIMP = (0.015, 1.0, 0.031)
FLOOR_FRICTION = (1.0, 0.005, 0.0001)
# Touch-sensor zone: a sphere slightly larger than the foot, so every foot-floor contact point
# (which MuJoCo places midway through the penetration) lies inside it.
TOUCH_SITE_RADIUS = FOOT_RADIUS + 0.007

# ---------------------------------------------------------------------------------------------
# Joint ranges, actuation and passive joint properties.
# ---------------------------------------------------------------------------------------------
JOINT_RANGE = {
    "abduction": (-0.863, 0.863),
    "hip": (-0.686, 4.501),
    "knee": (-2.818, -0.888),
}
TORQUE_LIMIT = {"abduction": 23.7, "hip": 23.7, "knee": 35.55}
VELOCITY_LIMIT = {"abduction": 50.0, "hip": 28.0, "knee": 28.0}
# Passive joint damping (N m s / rad). Menagerie has 2 (abduction 1), four times the servo's
# Kd = 0.5: with Kp = 20 that makes each joint a 1.3-Hz low-pass (time constant (2 + 0.5) / 20 s),
# too slow for 4-Hz stepping; the paper's Isaac Gym Go1 (walk-these-ways URDF) has none. We keep
# a small 0.1 for numerical damping, so Kd dominates as on the paper's robot model.
JOINT_DAMPING = {"abduction": 0.1, "hip": 0.1, "knee": 0.1}
JOINT_ARMATURE = 0.01
JOINT_FRICTIONLOSS = 0.2
# PD gains of the joint position servos (walk-these-ways / the oscillator paper).
DEFAULT_KP = 20.0
DEFAULT_KD = 0.5

# Per-joint vectors in JOINT_NAMES order.
JOINT_LOWER = np.array([JOINT_RANGE[j][0] for _ in LEG_NAMES for j in LEG_JOINTS])
JOINT_UPPER = np.array([JOINT_RANGE[j][1] for _ in LEG_NAMES for j in LEG_JOINTS])
TORQUE_LIMITS = np.array([TORQUE_LIMIT[j] for _ in LEG_NAMES for j in LEG_JOINTS])

# ---------------------------------------------------------------------------------------------
# Poses.
# ---------------------------------------------------------------------------------------------
# The "home" pose (Menagerie keyframe): abduction 0, hip 0.9, knee -1.8.
HOME_LEG_POSE = (0.0, 0.9, -1.8)
HOME_JOINT_POSE = np.tile(HOME_LEG_POSE, N_LEGS)
# Trunk height at which the feet of the home pose just touch the floor (forward kinematics:
# thigh and calf of equal length at +-0.9 rad from the vertical), 0.2878 m. Menagerie's 0.27 m
# would start the feet 1.8 cm inside the floor and launch the robot.
HOME_TRUNK_HEIGHT = (THIGH_LENGTH * np.cos(HOME_LEG_POSE[1])
                     + CALF_LENGTH * np.cos(HOME_LEG_POSE[1] + HOME_LEG_POSE[2]) + FOOT_RADIUS)
# Default servo targets, which the policies' actions are offsets from and the stand task holds.
# Targeting the home pose itself, Kp 20 lets the 12.74 kg robot kneel to 0.20 m with the trunk
# pitched 8-9 degrees. These are the home pose plus the static joint torques that hold it (each
# foot carrying its share of m g) divided by Kp = 20: the robot then settles at the home pose,
# trunk at 0.279 m and level. `mw_lib.go1.standing.gravity_compensated_targets` recomputes them
# (and does so for other gains); tests/test_go1_model.py checks the two agree.
DEFAULT_JOINT_POSE = np.array([
    0.0834, 0.9175, -1.5535,   # RF
    -0.0833, 0.9175, -1.5535,  # LF
    0.0862, 0.9175, -1.5476,   # RH
    -0.0861, 0.9175, -1.5476,  # LH
])

# ---------------------------------------------------------------------------------------------
# Simulation options: 500 Hz physics and an elliptic friction cone as Menagerie; impratio 1
# (MuJoCo's default) instead of Menagerie's 100, which costs 1.8x physics time while walking and
# matters little with sliding-only foot contacts.
# ---------------------------------------------------------------------------------------------
PHYSICS_TIMESTEP = 0.002
CONTROL_TIMESTEP = 0.01
IMPRATIO = 1.0

# ---------------------------------------------------------------------------------------------
# Visuals: a Go1 reads as a dark grey trunk with black legs; the RF leg is lit (the paper lights it).
# ---------------------------------------------------------------------------------------------
RGBA_TRUNK = (0.22, 0.22, 0.24, 1.0)
RGBA_HIP = (0.12, 0.12, 0.13, 1.0)
RGBA_LEG = (0.08, 0.08, 0.09, 1.0)
RGBA_FOOT = (0.05, 0.05, 0.05, 1.0)
RGBA_RF_LIT = (1.0, 0.45, 0.05, 1.0)
RF_EMISSION = 0.6
RGBA_FACE = (0.05, 0.05, 0.06, 1.0)
RGBA_EYE = (0.6, 0.8, 1.0, 1.0)


# Rough ground (mw_lib.go1.terrain). The heightfield covers the robot's path: x from -2 to 22 m
# (20 s at 0.8 m/s is 16 m), y within +-3 m; the start is flat and level with the floor.
TERRAIN_CENTER_X_M = 10.0
TERRAIN_HALF_EXTENT_M = (12.0, 3.0)
# Grid spacing of the heightfield (m): the feet (2-cm spheres) meet several cells per stride.
TERRAIN_CELL_M = 0.05
# Spacing of the random bump heights (m), bilinearly interpolated between (legged_gym's random
# uniform terrain is downsampled the same way).
TERRAIN_BUMP_SPACING_M = 0.2
# Largest peak-to-peak height the heightfield holds (its elevation scale, m).
TERRAIN_MAX_HEIGHT_M = 0.1
# Within this distance of the start (m) the ground is flat, then the bumps grow over as much again.
TERRAIN_FLAT_RADIUS_M = 0.5
