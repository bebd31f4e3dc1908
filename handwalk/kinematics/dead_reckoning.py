"""Dead reckoning of the torso pose from the support foot (paper Sec. 4).

The robot knows where its support foot stands (the footprint it landed on),
measures its legs with the encoders and its torso orientation with the IMU.
Chaining the two gives the torso pose in world:

    R_WT = R_imu,        p_WT = p_WS − R_WT · p_TS

where S is the support sole frame and p_TS the sole position in the torso
frame from leg forward kinematics. At touchdown the landing foot becomes the
support foot; its footprint is where the chain currently puts it, flattened
onto the level ground (the paper assumes a level plane).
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
