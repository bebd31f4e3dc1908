"""The arm's comfortable reach: an ellipsoid in the torso frame T inside
which the Eq. 7 arm IK follows a hand target smoothly, at the hand's
nominal orientation.

The arm IK reaches from the nominal hand point, at the hand's start
orientation, 0.18 m forward, 0.26-0.29 m sideways, 0.25 m up and 0.14 m
down (measured by IK continuation along each axis). The ellipsoid is
centred 5 cm above the nominal point and spans 0.14 m forward and back (a
margin for the compensator's torso shifts), 0.18 m sideways (the walking
sway of about 7 cm kept free), 0.22 m up and 0.12 m down.

Two users:

- the visual servo slows the hand command at the ellipsoid's edge
  (:func:`reach_bounded_velocity`), so the body walks
  after the hand instead of the arm stretching;
- the pattern generator predicts the hands over a window of several steps
  (Sec. 6). A predicted hand that falls outside the ellipsoid about the
  planned torso (the torso walks on while a still hand is held in world)
  is placed on the ellipsoid's surface instead (:func:`clamp_to_reach`):
  the arm cannot put its mass anywhere else, and an arm IK asked for an
  unreachable point folds through its singularities between samples, which
  puts a spurious kick into the multibody ZMP.

The ellipsoid is a comfortable reach, not the arm's length. The arm's length
bounds the wrist centre W, where the three wrist axes meet: an arm with a
spherical wrist puts the hand at any orientation for which |p_TW − p_TS| ≤
upper arm + forearm (S the shoulder centre). :func:`wrist_centre_T` and
:func:`lowering_into_reach` let the pattern generator bend the legs when a
low, far hand would straighten the elbow (the fixed-hand experiment at the
forward-outward-low corner of the hand box, with the sway away from it).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from handwalk.kinematics.rotations import exp_so3, log_so3
from handwalk.model import spec

#: The ellipsoid's centre from the nominal hand point (m, torso frame).
REACH_CENTRE_OFFSET_M = (0.0, 0.0, 0.05)
#: Its semi-axes along the torso's x, y, z (m).
REACH_SEMI_AXES_M = (0.14, 0.18, 0.17)
#: The largest turn of the hand from its nominal orientation in the torso
#: frame that the prediction keeps (rad): beyond the ±20° of the hand-grid
#: experiment and the walking sway, inside the wrist's range.
REACH_ANGLE_RAD = math.radians(30.0)
#: The elbow bend the walking plan keeps at the least (rad): the compensator
#: moves the torso by centimetres about the plan, and the arm IK's damping
#: slows it within a few degrees of the straight elbow.
ELBOW_MARGIN_RAD = 0.6
#: The wrist centre's distance from the shoulder centre at that bend (m), by
#: the law of cosines over the upper arm and the forearm.
WRIST_REACH_M = math.sqrt(spec.UPPER_ARM ** 2 + spec.FOREARM ** 2
                          + 2.0 * spec.UPPER_ARM * spec.FOREARM * math.cos(ELBOW_MARGIN_RAD))


@functools.cache
def _nominal_hand_T(side: str) -> tuple[np.ndarray, np.ndarray]:
    from handwalk.kinematics.chain import arm_chain
    from handwalk.model import robot

    if side not in ("l", "r"):
        raise ValueError(f"side must be 'l' or 'r', got {side!r}")
    R_TH, p_TH = (np.array(a, dtype=float) for a in arm_chain(side).forward(robot.nominal_joint_angles()[robot.ARM[side]]))
    R_TH.setflags(write=False)
    p_TH.setflags(write=False)
    return R_TH, p_TH


def nominal_reach_centre_T(side: str) -> np.ndarray:
    """The reach ellipsoid's centre p_TC ``(3,)`` (m, torso frame) of the
    ``side`` ("l" or "r") arm: its nominal hand point plus
    :data:`REACH_CENTRE_OFFSET_M`."""
    return _nominal_hand_T(side)[1] + np.asarray(REACH_CENTRE_OFFSET_M)


def nominal_hand_rotation_T(side: str) -> np.ndarray:
    """R_TH ``(3, 3)`` of the ``side`` hand in the nominal posture."""
    return _nominal_hand_T(side)[0]


def clamp_rotation(R_TH: np.ndarray, R_TN: np.ndarray, max_angle: float = REACH_ANGLE_RAD) -> tuple[np.ndarray, np.ndarray]:
    """Hand orientations ``R_TH (..., 3, 3)`` turned back to within
    ``max_angle`` (rad) of the nominal R_TN ``(3, 3)``, about the axis of
    their difference: with R_TN⁻¹ R_TH = exp(θ n̂), θ > max_angle becomes
    max_angle. Returns the rotations and a mask ``(...,)`` of the ones turned."""
    if not (math.isfinite(max_angle) and 0.0 < max_angle < math.pi):
        raise ValueError(f"max_angle must be in (0, pi), got {max_angle!r}")
    R = np.asarray(R_TH, dtype=float)
    R_TN = np.asarray(R_TN, dtype=float)
    w = log_so3(np.einsum("ji,...jk->...ik", R_TN, R))
    theta = np.linalg.norm(w, axis=-1)
    outside = theta > max_angle
    if not outside.any():
        return R, outside
    w_clamped = w * (max_angle / np.maximum(theta, max_angle))[..., None]
    turned = np.einsum("ij,...jk->...ik", R_TN, exp_so3(w_clamped))
    return np.where(outside[..., None, None], turned, R), outside


@functools.cache
def shoulder_centre_T(side: str) -> np.ndarray:
    """p_TS ``(3,)``: the ``side`` arm's shoulder centre, where its first three
    axes meet (m, torso frame)."""
    from handwalk.kinematics.chain import arm_chain

    _, p = arm_chain(side).joint_frames(np.zeros(7))
    p_TS = np.array(p[0], dtype=float)
    p_TS.setflags(write=False)
    return p_TS


def wrist_centre_T(R_TH: np.ndarray, p_TH: np.ndarray) -> np.ndarray:
    """p_TW ``(..., 3)``: the wrist centre of hand TCP poses ``R_TH (..., 3, 3)``,
    ``p_TH (..., 3)`` (m, torso frame). The TCP lies ``spec.WRIST_TO_TCP`` from
    the wrist centre along the hand frame's −z."""
    return np.asarray(p_TH, dtype=float) + spec.WRIST_TO_TCP * np.asarray(R_TH, dtype=float)[..., :, 2]


def lowering_into_reach(d_SW: np.ndarray, reach: float = WRIST_REACH_M) -> np.ndarray:
    """The least lowering Δ ≥ 0 (m) of the torso, at fixed world hands, that
    brings wrist centres at ``d_SW (..., 3)`` (m, from the shoulder centre,
    torso axes, z up) within ``reach`` (m) of the shoulder: the smallest Δ
    with |d_SW + Δ ẑ| ≤ reach.

    With h² = reach² − d_x² − d_y², that is max(0, −d_z − h). Lowering cannot
    help a wrist too far away horizontally (h² < 0) nor one too high (it only
    moves the wrist up): both give 0, and the arm's other bounds handle them.
    """
    if not (math.isfinite(reach) and reach > 0.0):
        raise ValueError(f"reach must be positive, got {reach!r}")
    d = np.asarray(d_SW, dtype=float)
    h2 = reach ** 2 - d[..., 0] ** 2 - d[..., 1] ** 2
    h = np.sqrt(np.maximum(h2, 0.0))
    return np.where(h2 >= 0.0, np.maximum(-d[..., 2] - h, 0.0), 0.0)


def _semi_axes(semi_axes_m) -> np.ndarray:
    """The ellipsoid's semi-axes as an array, checked: three positive lengths (m)."""
    semi = np.asarray(semi_axes_m, dtype=float)
    if semi.shape != (3,) or not np.all(semi > 0.0):
        raise ValueError(f"semi_axes_m must be 3 positive lengths, got {semi_axes_m!r}")
    return semi


def clamp_to_reach(p_TH: np.ndarray, p_TC: np.ndarray, semi_axes_m=REACH_SEMI_AXES_M) -> tuple[np.ndarray, np.ndarray]:
    """Hand points ``p_TH (..., 3)`` (m, torso frame) moved into the reach
    ellipsoid centred at ``p_TC (3,)`` with semi-axes ``semi_axes_m``.

    With u = D⁻¹ (p_TH − p_TC) (D = diag(semi-axes)), a point with |u| > 1
    moves along the ray from the centre onto the surface, u / |u|; points
    inside are returned unchanged. The map is continuous, so a predicted
    hand trajectory stays continuous. Returns the points and a mask
    ``(...,)`` of the ones moved.
    """
    semi = _semi_axes(semi_axes_m)
    p = np.asarray(p_TH, dtype=float)
    c = np.asarray(p_TC, dtype=float)
    u = (p - c) / semi
    rho = np.linalg.norm(u, axis=-1)
    outside = rho > 1.0
    on_surface = c + u / np.maximum(rho, 1.0)[..., None] * semi
    return np.where(outside[..., None], on_surface, p), outside


def _edge_keep(rho: float, inner: float) -> float:
    """The share of an outward rate kept at normalized distance ``rho`` from
    the reach's centre (1 on the edge): whole up to ``inner``, falling
    linearly to none at the edge and beyond."""
    if not 0.0 <= inner < 1.0:
        raise ValueError(f"inner must be in [0, 1), got {inner!r}")
    return min(max((1.0 - rho) / (1.0 - inner), 0.0), 1.0)


def reach_bounded_velocity(
    v_W: np.ndarray,
    p_WH: np.ndarray,
    R_WT: np.ndarray,
    p_WT: np.ndarray,
    p_TC: np.ndarray,
    semi_axes_m: np.ndarray,
    inner: float = 0.75,
) -> np.ndarray:
    """v_W ``(3,)`` with its outward part removed near the edge of the arm's
    reach, so that a servoed hand command stays where the arm IK can follow
    it while the walking body catches up.

    The reachable region is an ellipsoid centred at p_TC (m, torso frame T),
    with semi-axes ``semi_axes_m`` (m, along T's axes). With
    ρ = |D⁻¹ (p_TH − p_TC)| (D = diag(semi-axes);
    ρ = 1 on the surface) and n the ellipsoid's outward normal at p_TH, the
    outward speed v·n (when positive) is kept whole for ρ ≤ ``inner``,
    scaled down linearly to zero at ρ = 1, and removed beyond. Tangential
    and inward motion is kept, so the hand slides along the edge while the
    torso transition planner walks the body after it.

    p_WH: the commanded hand point (m, world); R_WT, p_WT: the believed torso
    pose. Both come from the same dead-reckoned world, whose drift cancels in
    p_TH = R_WTᵀ (p_WH − p_WT).
    """
    semi = _semi_axes(semi_axes_m)
    if not 0.0 <= inner < 1.0:
        raise ValueError(f"inner must be in [0, 1), got {inner!r}")
    R_WT = np.asarray(R_WT, dtype=float)
    u = (R_WT.T @ (np.asarray(p_WH, dtype=float) - np.asarray(p_WT, dtype=float)) - p_TC) / semi
    rho = float(np.linalg.norm(u))
    v_W = np.asarray(v_W, dtype=float)
    if rho <= inner:
        return v_W.copy()
    n_T = u / semi
    n_T /= np.linalg.norm(n_T)
    n_W = R_WT @ n_T
    outward = float(n_W @ v_W)
    if outward <= 0.0:
        return v_W.copy()
    keep = _edge_keep(rho, inner)
    return v_W + (keep - 1.0) * outward * n_W


def reach_bounded_yaw_rate(rate: float, yaw_TH: float, max_yaw: float = REACH_ANGLE_RAD, inner: float = 0.75) -> float:
    """A hand command's yaw rate (rad/s, about the vertical) with its
    outward part removed near the edge of the wrist's reach: ``yaw_TH``
    (rad) is the hand's heading in the torso frame less its nominal one,
    ``max_yaw`` the reach (rad). As :func:`reach_bounded_velocity` with
    ρ = |yaw_TH| / max_yaw: a turn away from the nominal heading is kept whole
    up to ρ = ``inner`` and slowed to none at the edge; a turn back is kept."""
    if not (math.isfinite(max_yaw) and max_yaw > 0.0):
        raise ValueError(f"max_yaw must be positive, got {max_yaw!r}")
    keep = _edge_keep(abs(yaw_TH) / max_yaw, inner)
    if rate * yaw_TH <= 0.0:
        return rate
    return rate * keep
