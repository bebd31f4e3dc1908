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
    support: str, f_left: float, f_right: float, threshold: float
) -> str:
    """The support foot after reading the foot normal forces (N).

    The support switches to the other foot when that foot carries more than
    ``threshold`` newtons and more than the current support foot: that is its
    touchdown and the weight transfer onto it.
    """
    other = "r" if support == "l" else "l"
    f_support = f_left if support == "l" else f_right
    f_other = f_right if support == "l" else f_left
    if f_other > threshold and f_other > f_support:
        return other
    return support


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
