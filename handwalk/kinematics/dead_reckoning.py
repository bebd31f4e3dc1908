"""Dead reckoning of the torso pose from the support foot (paper Sec. 4).

The robot knows where its support foot stands (the footprint it landed on),
measures its legs with the encoders and its torso orientation with the IMU.
Chaining the two gives the torso pose in world:

    R_WT = R_imu,        p_WT = p_WS − R_WT · p_TS

where S is the support sole frame and p_TS the sole position in the torso
frame from leg forward kinematics. At touchdown the landing foot becomes the
support foot; its footprint is where the chain currently puts it, flattened
onto the level ground (the paper assumes a level plane).

Each function has a ``_scalar`` twin on plain floats (rotations as nine
floats, row-major) for the 1 kHz estimator, where numpy's per-call cost on
3-vectors exceeds the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np

from handwalk.kinematics.chain import leg_axis_chain


def torso_from_support(
    R_WT: np.ndarray, footprint: np.ndarray, p_TS: np.ndarray
) -> np.ndarray:
    """p_WT (m) from the IMU orientation R_WT, the support ``footprint``
    ``(x, y, yaw)`` in world (m, rad) and the sole position p_TS in the torso
    frame. The footprint's height is the ground, z = 0."""
    p_WS = np.array([footprint[0], footprint[1], 0.0])
    return p_WS - R_WT @ p_TS


def footprint_of(R_WT: np.ndarray, p_WT: np.ndarray, R_TS: np.ndarray, p_TS: np.ndarray) -> np.ndarray:
    """The footprint ``(x, y, yaw)`` of a sole at X_TS seen from a torso at
    X_WT, flattened onto the ground."""
    p_WS = p_WT + R_WT @ p_TS
    R_WS = R_WT @ R_TS
    yaw = math.atan2(R_WS[1, 0], R_WS[0, 0])
    return np.array([p_WS[0], p_WS[1], yaw])


def sole_in_torso(side: str, leg_angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R_TS, p_TS of the ``side`` sole from the six leg encoder angles."""
    return leg_axis_chain(side).forward_one(leg_angles)


def support_after(
    support: str,
    in_contact: tuple[bool, bool],
    f_left: float,
    f_right: float,
    on_n: float,
    off_n: float,
) -> tuple[str, tuple[bool, bool], bool]:
    """The support foot after reading the foot normal forces (N).

    Each foot is in contact from the moment it carries more than ``on_n``
    until it carries less than ``off_n`` (hysteresis, so that a foot sharing
    the load in double support does not flicker). The support switches at a
    touchdown: the other foot coming into contact. It also switches when the
    support foot itself leaves the ground while the other stands (the first
    lift-off from double support). A foot landing while the support foot is
    not down is not a touchdown.

    ``in_contact``: (left, right) flags before this reading. Returns the new
    support, the new flags, and whether this reading is a touchdown.
    """
    forces = (f_left, f_right)
    contact = tuple(
        (f > off_n) if was else (f > on_n) for f, was in zip(forces, in_contact)
    )
    k = 0 if support == "l" else 1
    other = 1 - k
    # A landing counts only while the support foot stands: a reading with
    # neither foot down (the force sensors before the first physics step, or
    # a jump) is no step.
    touchdown = contact[other] and not in_contact[other] and in_contact[k]
    if touchdown or (contact[other] and not contact[k]):
        support = "r" if support == "l" else "l"
    return support, contact, touchdown


def quaternion_rotation(wxyz) -> tuple[float, ...]:
    """R (nine floats, row-major) of the quaternion (w, x, y, z), normalized
    first (an IMU reading is unit only up to rounding and noise). A zero or
    non-finite quaternion gives NaNs."""
    w, x, y, z = wxyz
    n2 = w * w + x * x + y * y + z * z
    s = 2.0 / n2 if n2 > 0.0 else math.nan  # 2/|q|² normalizes all the products at once
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    return (
        1.0 - yy - zz, xy - wz, xz + wy,
        xy + wz, 1.0 - xx - zz, yz - wx,
        xz - wy, yz + wx, 1.0 - xx - yy,
    )


def sole_in_torso_scalar(side: str, leg_angles) -> tuple[tuple[float, ...], tuple[float, float, float]]:
    """:func:`sole_in_torso` on plain floats: R_TS (nine) and p_TS (three)."""
    return leg_axis_chain(side).forward_floats(leg_angles)


def torso_from_support_scalar(R_WT, footprint, p_TS) -> tuple[float, float, float]:
    """:func:`torso_from_support` on plain floats."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R_WT
    x, y, z = p_TS
    return (
        footprint[0] - (r00 * x + r01 * y + r02 * z),
        footprint[1] - (r10 * x + r11 * y + r12 * z),
        0.0 - (r20 * x + r21 * y + r22 * z),
    )


def footprint_of_scalar(R_WT, p_WT, R_TS, p_TS) -> tuple[float, float, float]:
    """:func:`footprint_of` on plain floats."""
    r00, r01, r02, r10, r11, r12, _, _, _ = R_WT
    x, y, z = p_TS
    # The yaw needs only the first column of R_WS = R_WT R_TS.
    c0, c1, c2 = R_TS[0], R_TS[3], R_TS[6]
    return (
        p_WT[0] + r00 * x + r01 * y + r02 * z,
        p_WT[1] + r10 * x + r11 * y + r12 * z,
        math.atan2(r10 * c0 + r11 * c1 + r12 * c2, r00 * c0 + r01 * c1 + r02 * c2),
    )
