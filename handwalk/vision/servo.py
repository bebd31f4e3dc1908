"""Position-based visual servoing of the hand to a seen target (paper
Sec. 7.4).

The hand's velocity comes from the *relative* position of the target
marker and the hand marker, both measured by the head cameras in the
camera frame C. Only the camera's orientation in world, R_WC, is needed to
express that velocity in world, and it comes from the IMU-based torso
orientation and the neck encoders: the dead-reckoned position of the
world frame, which drifts when the feet slip, does not enter. A position
error of the world estimate moves where the robot thinks everything is,
but the hand and the target move together in that estimate.

The law is proportional with a saturated speed,

    v_W = R_WC · sat(k (p_CT + d_C − p_CH), v_max),

where d_C is where the hand marker must be relative to the target marker
for the grasp (the grasp offset, known from the hand's and the object's
geometry, given in world and rotated into C).
"""

from __future__ import annotations

import numpy as np


def servo_velocity(
    p_CH: np.ndarray,
    p_CT: np.ndarray,
    R_WC: np.ndarray,
    grasp_offset_W: np.ndarray,
    gain_per_s: float,
    max_speed_m_s: float,
) -> np.ndarray:
    """v_W ``(3,)`` (m/s, world): the hand marker's commanded velocity.

    p_CH, p_CT: the hand and target markers in the camera frame C (m).
    R_WC: the camera's orientation in world (believed).
    grasp_offset_W: where the hand marker must sit relative to the target
        marker for the grasp (m, world).
    gain_per_s: k (1/s); max_speed_m_s: v_max (m/s).
    """
    error_C = np.asarray(p_CT) + R_WC.T @ np.asarray(grasp_offset_W) - np.asarray(p_CH)
    v = gain_per_s * (R_WC @ error_C)
    speed = float(np.linalg.norm(v))
    if speed > max_speed_m_s:
        v *= max_speed_m_s / speed
    return v


def servo_error_m(p_CH: np.ndarray, p_CT: np.ndarray, R_WC: np.ndarray, grasp_offset_W: np.ndarray) -> float:
    """How far the hand marker is from its grasp position (m)."""
    return float(np.linalg.norm(np.asarray(p_CT) + R_WC.T @ np.asarray(grasp_offset_W) - np.asarray(p_CH)))


