"""Closed-form inverse kinematics of one 6-DOF leg.

The leg is hip yaw (z), hip roll (x), hip pitch (y), knee (y), ankle pitch (y)
and ankle roll (x), in :data:`spec.LEG_JOINTS` order. The three hip axes meet
at the hip centre H, at ``(0, ±HIP_Y, HIP_Z)`` in the torso frame T; the thigh
and the shin are straight, THIGH and SHIN long; the two ankle axes meet at the
ankle centre A, which sits ANKLE_TO_SOLE above the sole frame F along F's z.
So, with β = knee + ankle pitch,

    R_TF = Rz(yaw) Rx(roll) Ry(hip pitch) Ry(β) Rx(ankle roll).

The solution works from the ankle outwards (as in Kajita et al., *Introduction
to Humanoid Robotics*, Sec. 2.5): the hip centre seen from the ankle in the
foot frame, r = R_TFᵀ (p_TH − p_TA), gives the knee from |r| (law of cosines),
the ankle roll from r's y–z components and the ankle pitch from its x–z
components; the remaining rotation Rz Rx Ry is decomposed for the hip.

Branches: knee ≥ 0 (knee forward); ankle roll and hip roll in [−π/2, π/2],
which contain their joint ranges. Joint limits are not applied.

One compiled kernel (:func:`_leg_angles`) solves every sample: of a batch
(:func:`solve_leg_ik`, any leading batch shape, one sample included) or of
the 1 kHz compensator's compiled tick.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from handwalk.model import spec
from handwalk.util.jit import all_finite, c_array, kernel

__all__ = ["LegIkSolution", "solve_leg_ik", "hip_centre"]

_THIGH = spec.THIGH
_SHIN = spec.SHIN
_HIP_Z = spec.HIP_Z
_ANKLE_TO_SOLE = spec.ANKLE_TO_SOLE


@dataclasses.dataclass(frozen=True)
class LegIkSolution:
    """Joint angles of one leg.

    q: ``(..., 6)`` rad, :data:`spec.LEG_JOINTS` order. Always finite.
    reachable: ``(...,)`` bool. False when the hip–ankle distance exceeds the
        leg length (the knee is then returned straight, the leg pointing at
        the target), or when the target is not finite (q is then zero and must
        not be commanded).
    """

    q: np.ndarray
    reachable: np.ndarray


def hip_centre(side: str) -> np.ndarray:
    """p_TH: the hip centre of leg ``side`` in the torso frame (m)."""
    return np.array([0.0, _side_sign(side) * spec.HIP_Y, spec.HIP_Z])


def _side_sign(side: str) -> float:
    if side == "l":
        return 1.0
    if side == "r":
        return -1.0
    raise ValueError(f"side must be 'l' or 'r', got {side!r}")


@kernel
def _leg_angles(y_hip, R, p, q):
    """The closed form on X_TF given as nine rotation entries ``R``
    (row-major) and three position entries ``p`` (m): the six joint angles
    into ``q``; returns the cosine of the knee before clipping (above 1: out
    of reach). The one implementation, compiled."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8]
    # Ankle centre A, then d = p_TH − p_TA in T and r = R_TFᵀ d in F.
    ax = p[0] + _ANKLE_TO_SOLE * r02
    ay = p[1] + _ANKLE_TO_SOLE * r12
    az = p[2] + _ANKLE_TO_SOLE * r22
    dx, dy, dz = -ax, y_hip - ay, _HIP_Z - az
    rx = r00 * dx + r10 * dy + r20 * dz
    ry = r01 * dx + r11 * dy + r21 * dz
    rz = r02 * dx + r12 * dy + r22 * dz

    # Knee from the law of cosines, |r|² = A² + B² + 2AB cos(knee).
    cos_knee = (rx * rx + ry * ry + rz * rz - _THIGH**2 - _SHIN**2) / (2.0 * _THIGH * _SHIN)
    knee = math.acos(min(max(cos_knee, -1.0), 1.0))

    # r = Rx(−roll) v, with v in the foot's x–z plane: roll = atan(r_y / r_z).
    s = 1.0 if rz >= 0.0 else -1.0
    roll = math.atan2(s * ry, s * rz)
    sr, cr = math.sin(roll), math.cos(roll)
    vx, vz = rx, sr * ry + cr * rz

    # v = Ry(−pitch) w, w = (−A sin knee, 0, A cos knee + B): pitch is the angle
    # from v to w about y, measured as atan2(x, z).
    wx, wz = -_THIGH * math.sin(knee), _THIGH * math.cos(knee) + _SHIN
    pitch = math.atan2(wx * vz - wz * vx, wz * vz + wx * vx)

    # Hip: M = R_TF Rx(−roll) Ry(−β) = Rz(yaw) Rx(hip roll) Ry(hip pitch).
    n01, n11, n21 = cr * r01 - sr * r02, cr * r11 - sr * r12, cr * r21 - sr * r22
    n22 = sr * r21 + cr * r22
    beta = knee + pitch
    sb, cb = math.sin(beta), math.cos(beta)
    m20 = cb * r20 + sb * n22
    m22 = -sb * r20 + cb * n22
    q[0] = math.atan2(-n01, n11)
    q[1] = math.atan2(n21, math.hypot(n01, n11))
    q[2] = math.atan2(-m20, m22)
    q[3], q[4], q[5] = knee, pitch, roll
    return cos_knee


@kernel
def _legs_many(y_hip, R, p, q, reachable):
    """:func:`_leg_angles` on every row of R (n, 9) and p (n, 3) into q
    (n, 6) and ``reachable``; a row with a non-finite target gets q = 0,
    not reachable."""
    for s in range(R.shape[0]):
        if all_finite(R[s]) and all_finite(p[s]):
            reachable[s] = _leg_angles(y_hip, R[s], p[s], q[s]) <= 1.0
        else:
            q[s, :] = 0.0
            reachable[s] = False


def solve_leg_ik(side: str, R_TF: np.ndarray, p_TF: np.ndarray) -> LegIkSolution:
    """Joint angles that put the sole frame F of leg ``side`` at X_TF.

    side: ``"l"`` or ``"r"``.
    R_TF: ``(..., 3, 3)`` orientation of the sole frame ``{side}_sole`` in the
        torso frame T.
    p_TF: ``(..., 3)`` position of the sole frame origin in T (m).

    The batch shapes of R_TF and p_TF broadcast against each other.
    """
    y_hip = _side_sign(side) * spec.HIP_Y
    R_TF = np.asarray(R_TF, dtype=float)
    p_TF = np.asarray(p_TF, dtype=float)
    if R_TF.shape[-2:] != (3, 3) or p_TF.shape[-1:] != (3,):
        raise ValueError(f"expected R_TF (..., 3, 3) and p_TF (..., 3), got {R_TF.shape} and {p_TF.shape}")
    try:
        batch = np.broadcast_shapes(R_TF.shape[:-2], p_TF.shape[:-1])
    except ValueError:
        raise ValueError(f"batch shapes of R_TF {R_TF.shape} and p_TF {p_TF.shape} do not broadcast") from None
    R = c_array(np.broadcast_to(R_TF, batch + (3, 3)).reshape(-1, 9))
    p = c_array(np.broadcast_to(p_TF, batch + (3,)).reshape(-1, 3))
    q = np.empty((R.shape[0], 6))
    reachable = np.empty(R.shape[0], dtype=bool)
    _legs_many(y_hip, R, p, q, reachable)
    return LegIkSolution(q.reshape(batch + (6,)), reachable.reshape(batch))


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    solve_leg_ik("l", np.eye(3), [0.0, spec.HIP_Y, -0.6])
