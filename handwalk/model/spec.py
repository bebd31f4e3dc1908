"""The H7-class humanoid described as plain data.

This module is the single source of truth for the robot: the URDF in
``models/`` is generated from it (``python -m handwalk.model.urdf``), and the
controllers' pure-numpy kinematics read the same numbers. Every number is
explained in ``models/README.md``.

Conventions
-----------
* Lengths in metres, masses in kilograms, angles in radians.
* Every link frame sits at the origin of the joint that carries it; at the zero
  configuration every frame is parallel to the torso frame T (x forward,
  y left, z up).
* Mass properties are computed from the geometry: each link's mass is given,
  and its rotational inertia is that of its primitive shape at uniform density.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

# ---------------------------------------------------------------------------
# Data types
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Box:
    size: tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class Cylinder:
    """A cylinder along the z axis of its pose."""

    radius: float
    length: float


@dataclasses.dataclass(frozen=True)
class Sphere:
    radius: float


Shape = Box | Cylinder | Sphere


@dataclasses.dataclass(frozen=True)
class Link:
    """A rigid body: one primitive shape carrying all of the link's mass.

    ``p_LS`` is the shape centre in the link frame L; the shape is axis-aligned
    with L. The centre of mass coincides with the shape centre.
    """

    name: str
    mass: float
    shape: Shape
    p_LS: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.75, 0.75, 0.78, 1.0)


@dataclasses.dataclass(frozen=True)
class Actuator:
    """A joint's servo: effort limit, implicit PD gains and rotor.

    Units are N·m (or N), N·m/rad (N/m) and N·m·s/rad (N·s/m); the reflected
    inertia is ``rotor_inertia * gear_ratio**2``.
    """

    effort: float
    kp: float
    kd: float
    rotor_inertia: float
    gear_ratio: float


@dataclasses.dataclass(frozen=True)
class Joint:
    """A joint between ``parent`` and ``child``.

    ``p_PJ`` places the child link frame in the parent link frame (no rotation,
    see the module conventions). ``kind`` is ``revolute``, ``prismatic`` or
    ``fixed``; fixed joints carry no actuator.
    """

    name: str
    kind: str
    parent: str
    child: str
    p_PJ: tuple[float, float, float]
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 0.0
    actuator: Actuator | None = None


@dataclasses.dataclass(frozen=True)
class Frame:
    """A named frame fixed on a link (sensor sites, soles, hands, cameras).

    ``rpy_LF`` is the frame's roll, pitch, yaw in the link frame.
    """

    name: str
    link: str
    p_LF: tuple[float, float, float]
    rpy_LF: tuple[float, float, float] = (0.0, 0.0, 0.0)


# ---------------------------------------------------------------------------
# Dimensions (see models/README.md for their provenance)
# ---------------------------------------------------------------------------

HIP_Y = 0.09  # lateral offset of each hip centre from the torso frame
HIP_Z = -0.08  # height of the hip centres in the torso frame
THIGH = 0.30  # hip centre to knee axis
SHIN = 0.30  # knee axis to ankle centre
ANKLE_TO_FT = 0.06  # ankle centre to the foot F/T sensor site
FT_TO_SOLE = 0.03  # foot F/T sensor site to the sole plane
ANKLE_TO_SOLE = ANKLE_TO_FT + FT_TO_SOLE
FOOT_LENGTH = 0.22
FOOT_WIDTH = 0.12
FOOT_FORWARD = 0.02  # sole centre ahead of the ankle
CONTACT_RADIUS = 0.005  # the four sole contact spheres

CHEST_Z = 0.10  # chest weld above the torso frame
SHOULDER_Y = 0.21
SHOULDER_Z = 0.40  # shoulder centres above the torso frame
UPPER_ARM = 0.25  # shoulder centre to elbow axis
FOREARM = 0.22  # elbow axis to wrist centre
WRIST_TO_FT = 0.03  # wrist centre to the wrist F/T sensor site
FT_TO_HAND = 0.01  # wrist F/T site to the hand body frame
HAND_TCP = 0.08  # hand body frame to the tool centre point (palm centre)
WRIST_TO_TCP = WRIST_TO_FT + FT_TO_HAND + HAND_TCP

NECK_Z = 0.46  # neck pan axis above the torso frame
NECK_TILT_Z = 0.06  # tilt axis above the pan axis
CAMERA_BASELINE = 0.065  # distance between the two camera frames
CAMERA_FORWARD = 0.085
CAMERA_UP = 0.09

# Servo classes.
_LEG = Actuator(effort=220.0, kp=30000.0, kd=600.0, rotor_inertia=1.5e-5, gear_ratio=120.0)
_ANKLE = Actuator(effort=160.0, kp=30000.0, kd=600.0, rotor_inertia=1.5e-5, gear_ratio=120.0)
_SHOULDER = Actuator(effort=60.0, kp=4000.0, kd=40.0, rotor_inertia=5.0e-6, gear_ratio=100.0)
_ELBOW = Actuator(effort=40.0, kp=4000.0, kd=40.0, rotor_inertia=5.0e-6, gear_ratio=100.0)
_WRIST = Actuator(effort=15.0, kp=1500.0, kd=10.0, rotor_inertia=2.0e-6, gear_ratio=100.0)
_NECK = Actuator(effort=10.0, kp=300.0, kd=4.0, rotor_inertia=1.0e-6, gear_ratio=100.0)
_GRIPPER = Actuator(effort=40.0, kp=3000.0, kd=30.0, rotor_inertia=1.0e-6, gear_ratio=200.0)

_GREY = (0.72, 0.74, 0.78, 1.0)
_DARK = (0.25, 0.27, 0.30, 1.0)
_BLUE = (0.20, 0.40, 0.75, 1.0)
_SENSOR = (0.90, 0.55, 0.10, 1.0)


def _leg(side: str, sign: float) -> tuple[list[Link], list[Joint], list[Frame]]:
    """One 6-DOF leg. ``sign`` is +1 for the left side, -1 for the right."""
    s = side
    links = [
        Link(f"{s}_hip_yaw_link", 0.6, Cylinder(0.04, 0.06), (0.0, 0.0, 0.03), _DARK),
        Link(f"{s}_hip_roll_link", 0.8, Box((0.08, 0.08, 0.08)), (0.0, 0.0, 0.0), _DARK),
        Link(f"{s}_thigh", 4.2, Cylinder(0.055, THIGH), (0.0, 0.0, -THIGH / 2), _GREY),
        Link(f"{s}_shin", 3.0, Cylinder(0.045, SHIN), (0.0, 0.0, -SHIN / 2), _GREY),
        Link(f"{s}_ankle_pitch_link", 0.4, Box((0.06, 0.06, 0.05)), (0.0, 0.0, 0.0), _DARK),
        Link(f"{s}_ankle_roll_link", 0.3, Cylinder(0.035, 0.03), (0.0, 0.0, -0.03), _DARK),
        Link(f"{s}_foot_ft", 0.2, Cylinder(0.04, 0.02), (0.0, 0.0, 0.01), _SENSOR),
        Link(
            f"{s}_foot",
            1.0,
            Box((FOOT_LENGTH, FOOT_WIDTH, FT_TO_SOLE)),
            (FOOT_FORWARD, 0.0, -FT_TO_SOLE / 2),
            _BLUE,
        ),
    ]
    roll_lo, roll_hi = (-0.35, 0.55) if sign > 0 else (-0.55, 0.35)
    yaw_lo, yaw_hi = (-0.4, 0.8) if sign > 0 else (-0.8, 0.4)
    joints = [
        Joint(f"{s}_hip_yaw", "revolute", "torso", f"{s}_hip_yaw_link",
              (0.0, sign * HIP_Y, HIP_Z), (0, 0, 1), yaw_lo, yaw_hi, 6.0, _LEG),
        Joint(f"{s}_hip_roll", "revolute", f"{s}_hip_yaw_link", f"{s}_hip_roll_link",
              (0.0, 0.0, 0.0), (1, 0, 0), roll_lo, roll_hi, 6.0, _LEG),
        Joint(f"{s}_hip_pitch", "revolute", f"{s}_hip_roll_link", f"{s}_thigh",
              (0.0, 0.0, 0.0), (0, 1, 0), -1.9, 0.7, 6.0, _LEG),
        Joint(f"{s}_knee", "revolute", f"{s}_thigh", f"{s}_shin",
              (0.0, 0.0, -THIGH), (0, 1, 0), 0.0, 2.4, 6.0, _LEG),
        Joint(f"{s}_ankle_pitch", "revolute", f"{s}_shin", f"{s}_ankle_pitch_link",
              (0.0, 0.0, -SHIN), (0, 1, 0), -1.2, 0.9, 6.0, _ANKLE),
        Joint(f"{s}_ankle_roll", "revolute", f"{s}_ankle_pitch_link", f"{s}_ankle_roll_link",
              (0.0, 0.0, 0.0), (1, 0, 0), -0.6, 0.6, 6.0, _ANKLE),
        Joint(f"{s}_foot_ft_weld", "fixed", f"{s}_ankle_roll_link", f"{s}_foot_ft",
              (0.0, 0.0, -ANKLE_TO_FT)),
        Joint(f"{s}_sole_weld", "fixed", f"{s}_foot_ft", f"{s}_foot", (0.0, 0.0, 0.0)),
    ]
    frames = [
        Frame(f"{s}_sole", f"{s}_foot", (0.0, 0.0, -FT_TO_SOLE)),
        Frame(f"{s}_foot_ft_site", f"{s}_foot_ft", (0.0, 0.0, 0.0)),
    ]
    return links, joints, frames


def _arm(side: str, sign: float) -> tuple[list[Link], list[Joint], list[Frame]]:
    """One 7-DOF arm with its wrist F/T sensor, hand and 1-DOF gripper."""
    s = side
    links = [
        Link(f"{s}_shoulder_pitch_link", 0.5, Cylinder(0.04, 0.06), (0.0, 0.0, 0.0), _DARK),
        Link(f"{s}_shoulder_roll_link", 0.5, Box((0.07, 0.07, 0.07)), (0.0, 0.0, 0.0), _DARK),
        Link(f"{s}_upper_arm", 1.8, Cylinder(0.04, UPPER_ARM), (0.0, 0.0, -UPPER_ARM / 2), _GREY),
        Link(f"{s}_forearm", 1.2, Cylinder(0.035, FOREARM), (0.0, 0.0, -FOREARM / 2), _GREY),
        Link(f"{s}_wrist_yaw_link", 0.2, Cylinder(0.03, 0.03), (0.0, 0.0, 0.0), _DARK),
        Link(f"{s}_wrist_pitch_link", 0.2, Box((0.04, 0.04, 0.04)), (0.0, 0.0, 0.0), _DARK),
        Link(f"{s}_wrist_roll_link", 0.1, Cylinder(0.03, 0.02), (0.0, 0.0, -0.015), _DARK),
        Link(f"{s}_wrist_ft", 0.2, Cylinder(0.035, 0.02), (0.0, 0.0, -0.005), _SENSOR),
        Link(f"{s}_hand", 0.5, Box((0.05, 0.09, 0.10)), (0.0, 0.0, -0.06), _BLUE),
        Link(f"{s}_finger", 0.1, Box((0.02, 0.015, 0.06)), (0.0, 0.0, -0.03), _DARK),
    ]
    roll_lo, roll_hi = (-0.3, 1.7) if sign > 0 else (-1.7, 0.3)
    joints = [
        Joint(f"{s}_shoulder_pitch", "revolute", "chest", f"{s}_shoulder_pitch_link",
              (0.0, sign * SHOULDER_Y, SHOULDER_Z - CHEST_Z), (0, 1, 0), -3.0, 1.2, 4.0, _SHOULDER),
        Joint(f"{s}_shoulder_roll", "revolute", f"{s}_shoulder_pitch_link", f"{s}_shoulder_roll_link",
              (0.0, 0.0, 0.0), (1, 0, 0), roll_lo, roll_hi, 4.0, _SHOULDER),
        Joint(f"{s}_shoulder_yaw", "revolute", f"{s}_shoulder_roll_link", f"{s}_upper_arm",
              (0.0, 0.0, 0.0), (0, 0, 1), -1.8, 1.8, 4.0, _SHOULDER),
        Joint(f"{s}_elbow", "revolute", f"{s}_upper_arm", f"{s}_forearm",
              (0.0, 0.0, -UPPER_ARM), (0, 1, 0), -2.6, 0.0, 4.0, _ELBOW),
        Joint(f"{s}_wrist_yaw", "revolute", f"{s}_forearm", f"{s}_wrist_yaw_link",
              (0.0, 0.0, -FOREARM), (0, 0, 1), -1.8, 1.8, 5.0, _WRIST),
        Joint(f"{s}_wrist_pitch", "revolute", f"{s}_wrist_yaw_link", f"{s}_wrist_pitch_link",
              (0.0, 0.0, 0.0), (0, 1, 0), -1.3, 1.3, 5.0, _WRIST),
        Joint(f"{s}_wrist_roll", "revolute", f"{s}_wrist_pitch_link", f"{s}_wrist_roll_link",
              (0.0, 0.0, 0.0), (1, 0, 0), -1.8, 1.8, 5.0, _WRIST),
        Joint(f"{s}_wrist_ft_weld", "fixed", f"{s}_wrist_roll_link", f"{s}_wrist_ft",
              (0.0, 0.0, -WRIST_TO_FT)),
        Joint(f"{s}_hand_weld", "fixed", f"{s}_wrist_ft", f"{s}_hand", (0.0, 0.0, -FT_TO_HAND)),
        Joint(f"{s}_gripper", "prismatic", f"{s}_hand", f"{s}_finger",
              (0.0, 0.0, -0.10), (0, sign, 0), 0.0, 0.04, 0.2, _GRIPPER),
    ]
    frames = [
        Frame(f"{s}_hand_tcp", f"{s}_hand", (0.0, 0.0, -HAND_TCP)),
        Frame(f"{s}_wrist_ft_site", f"{s}_wrist_ft", (0.0, 0.0, 0.0)),
        Frame(f"{s}_hand_marker", f"{s}_hand", (0.0, 0.0, -0.06)),
    ]
    return links, joints, frames


def _build() -> tuple[tuple[Link, ...], tuple[Joint, ...], tuple[Frame, ...]]:
    links = [
        Link("torso", 8.0, Box((0.18, 0.26, 0.14)), (0.0, 0.0, 0.0), _GREY),
        Link("chest", 14.0, Box((0.20, 0.32, 0.34)), (0.0, 0.0, 0.17), _GREY),
        Link("neck_pan_link", 0.3, Cylinder(0.03, 0.06), (0.0, 0.0, 0.03), _DARK),
        Link("head", 2.2, Box((0.16, 0.15, 0.18)), (0.0, 0.0, 0.095), _GREY),
    ]
    joints = [
        Joint("chest_weld", "fixed", "torso", "chest", (0.0, 0.0, CHEST_Z)),
        Joint("neck_pan", "revolute", "chest", "neck_pan_link",
              (0.0, 0.0, NECK_Z - CHEST_Z), (0, 0, 1), -1.2, 1.2, 3.0, _NECK),
        Joint("neck_tilt", "revolute", "neck_pan_link", "head",
              (0.0, 0.0, NECK_TILT_Z), (0, 1, 0), -0.6, 1.0, 3.0, _NECK),
    ]
    # Camera frames follow Drake's RgbdSensor convention: z forward (optical
    # axis), x right, y down in the image.
    cam_rpy = (-math.pi / 2, 0.0, -math.pi / 2)
    frames = [
        Frame("imu", "torso", (0.0, 0.0, 0.0)),
        Frame("left_camera", "head", (CAMERA_FORWARD, CAMERA_BASELINE / 2, CAMERA_UP), cam_rpy),
        Frame("right_camera", "head", (CAMERA_FORWARD, -CAMERA_BASELINE / 2, CAMERA_UP), cam_rpy),
    ]
    for side, sign in (("l", 1.0), ("r", -1.0)):
        for make in (_leg, _arm):
            ls, js, fs = make(side, sign)
            links += ls
            joints += js
            frames += fs
    return tuple(links), tuple(joints), tuple(frames)


LINKS, JOINTS, FRAMES = _build()
LINK_BY_NAME = {link.name: link for link in LINKS}
JOINT_BY_NAME = {joint.name: joint for joint in JOINTS}
FRAME_BY_NAME = {frame.name: frame for frame in FRAMES}
ROOT_LINK = "torso"

SIDES = ("l", "r")
LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
ARM_JOINTS = (
    "shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow",
    "wrist_yaw", "wrist_pitch", "wrist_roll",
)
NECK_JOINTS = ("neck_pan", "neck_tilt")

# Actuated joints in actuator order (the order of the plant's desired-state
# port): left leg, right leg, left arm, right arm, neck, grippers.
ACTUATED_JOINTS: tuple[str, ...] = (
    tuple(f"l_{j}" for j in LEG_JOINTS)
    + tuple(f"r_{j}" for j in LEG_JOINTS)
    + tuple(f"l_{j}" for j in ARM_JOINTS)
    + tuple(f"r_{j}" for j in ARM_JOINTS)
    + NECK_JOINTS
    + ("l_gripper", "r_gripper")
)


def inertia_about_com(link: Link) -> np.ndarray:
    """Rotational inertia of the link's shape about its centre, in kg·m²,
    expressed in the link frame, for uniform density."""
    m = link.mass
    shape = link.shape
    if isinstance(shape, Box):
        a, b, c = shape.size
        d = np.array([b * b + c * c, a * a + c * c, a * a + b * b]) * m / 12.0
    elif isinstance(shape, Cylinder):
        r, h = shape.radius, shape.length
        side = m * (3 * r * r + h * h) / 12.0
        d = np.array([side, side, 0.5 * m * r * r])
    elif isinstance(shape, Sphere):
        d = np.full(3, 0.4 * m * shape.radius**2)
    else:  # pragma: no cover - the Shape union is closed
        raise TypeError(f"unknown shape {shape!r}")
    return np.diag(d)


def total_mass() -> float:
    """Total mass of the robot in kg."""
    return float(sum(link.mass for link in LINKS))


def sole_contact_points() -> tuple[tuple[float, float, float], ...]:
    """Centres of the four contact spheres, in the foot link frame (m).

    Each sphere touches the sole plane, so the sole rests flat on them.
    """
    hx, hy = FOOT_LENGTH / 2 - CONTACT_RADIUS, FOOT_WIDTH / 2 - CONTACT_RADIUS
    z = -FT_TO_SOLE + CONTACT_RADIUS
    return tuple(
        (FOOT_FORWARD + sx * hx, sy * hy, z) for sx in (1.0, -1.0) for sy in (1.0, -1.0)
    )


def sole_contact_box() -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) in the sole frame (m): the rectangle of
    the four contact spheres' touching points (:func:`sole_contact_points`;
    their x and y in the foot link frame, which the sole frame shares),
    which holds every CoP."""
    xs = [p[0] for p in sole_contact_points()]
    ys = [p[1] for p in sole_contact_points()]
    return (min(xs), max(xs), min(ys), max(ys))
