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

import dataclasses
import functools
import math

import numpy as np

from handwalk.kinematics.chain import AxisChain, leg_axis_chain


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
    swung: tuple[bool, bool] = (True, True),
) -> tuple[str, tuple[bool, bool], bool]:
    """The support foot after reading the foot normal forces (N).

    Each foot is in contact from the moment it carries more than ``on_n``
    until it carries less than ``off_n`` (hysteresis, so that a foot sharing
    the load in double support does not flicker). The support switches at a
    touchdown: the other foot coming into contact. It also switches when the
    support foot itself leaves the ground while the other stands (the first
    lift-off from double support). A foot landing while the support foot is
    not down is not a touchdown, and nor is a foot landing again before it
    has swung: ``swung`` says, for each foot, whether it has been out of
    contact long enough for its landing to be a step (a bounce on landing
    lifts a foot for some tens of milliseconds; a swing lasts hundreds).

    ``in_contact``: (left, right) flags before this reading. Returns the new
    support, the new flags, and whether this reading is a touchdown.
    """
    was_left, was_right = in_contact
    # Written out for the 1 kHz estimator (a generator costs more than this).
    contact = (
        f_left > off_n if was_left else f_left > on_n,
        f_right > off_n if was_right else f_right > on_n,
    )
    k = 0 if support == "l" else 1
    other = 1 - k
    # A landing counts only while the support foot stands: a reading with
    # neither foot down (the force sensors before the first physics step, or
    # a jump) is no step.
    touchdown = contact[other] and not in_contact[other] and in_contact[k] and swung[other]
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


@dataclasses.dataclass(frozen=True)
class LegFloats:
    """Closed-form forward kinematics of a leg, on plain floats.

    The leg's joints turn, torso to sole, about z, x, y, y, y, x (hip yaw,
    hip roll, hip pitch, knee, ankle pitch, ankle roll), each about ± that
    axis of its frame; the hip roll and pitch axes pass through the hip yaw
    origin and the ankle roll axis through the ankle pitch origin. The three
    pitch axes are then parallel, so the sole pose is

        R_TS = R_TH · Ry(θ2 + θ3 + θ4) Rx(θ5),  R_TH = Rz(θ0) Rx(θ1),
        p_TS = p_TH + R_TH · (Ry(θ2) p_K + Ry(θ2 + θ3) p_A + Ry(θ2 + θ3 + θ4) Rx(θ5) p_S),

    with θi = ± qi (axis signs), p_TH the hip origin in T (m), p_K, p_A the
    knee and ankle origins in the frame of the joint before them, p_S the
    sole in the ankle roll frame. It gives :meth:`AxisChain.forward_floats`
    (to rounding) in about a third of the time, for the 1 kHz estimator.
    """

    sign: tuple[float, ...]
    p_TH: tuple[float, float, float]
    p_K: tuple[float, float, float]
    p_A: tuple[float, float, float]
    p_S: tuple[float, float, float]

    AXES = (2, 0, 1, 1, 1, 0)

    @classmethod
    def of(cls, chain: AxisChain) -> "LegFloats":
        """Raises ValueError when ``chain`` is not laid out as above."""
        o = chain.offsets
        if tuple(chain.axis) != cls.AXES or any(any(o[i]) for i in (1, 2, 5)):
            raise ValueError(
                f"leg chain with axes {chain.axis} and offsets {o} is not a yaw-roll-pitch hip, "
                "pitch knee and pitch-roll ankle"
            )
        return cls(tuple(chain.axis_sign), o[0], o[3], o[4], chain.p_tip)

    def forward(self, q) -> tuple[tuple[float, ...], tuple[float, float, float]]:
        """R_TS (nine floats, row-major) and p_TS (m) for the six leg
        angles ``q`` (rad, torso to sole)."""
        g0, g1, g2, g3, g4, g5 = self.sign
        t0, t1, t2 = g0 * q[0], g1 * q[1], g2 * q[2]
        t23 = t2 + g3 * q[3]
        t234 = t23 + g4 * q[4]
        t5 = g5 * q[5]
        sin, cos = math.sin, math.cos
        s0, c0, s1, c1, s5, c5 = sin(t0), cos(t0), sin(t1), cos(t1), sin(t5), cos(t5)
        s2, c2, s23, c23 = sin(t2), cos(t2), sin(t23), cos(t23)
        s234, c234 = sin(t234), cos(t234)
        # R_HS = Ry(θ2 + θ3 + θ4) Rx(θ5) in the hip frame H (its entry h10 is 0).
        h00, h01, h02 = c234, s234 * s5, s234 * c5
        h11, h12 = c5, -s5
        h20, h21, h22 = -s234, c234 * s5, c234 * c5
        kx, ky, kz = self.p_K
        ax, ay, az = self.p_A
        x, y, z = self.p_S
        px = c2 * kx + s2 * kz + c23 * ax + s23 * az + h00 * x + h01 * y + h02 * z
        py = ky + ay + h11 * y + h12 * z
        pz = c2 * kz - s2 * kx + c23 * az - s23 * ax + h20 * x + h21 * y + h22 * z
        # R_TH = Rz(θ0) Rx(θ1) (its entry r20 is 0).
        r00, r01, r02 = c0, -s0 * c1, s0 * s1
        r10, r11, r12 = s0, c0 * c1, -c0 * s1
        r21, r22 = s1, c1
        hx, hy, hz = self.p_TH
        return (
            r00 * h00 + r02 * h20, r00 * h01 + r01 * h11 + r02 * h21, r00 * h02 + r01 * h12 + r02 * h22,
            r10 * h00 + r12 * h20, r10 * h01 + r11 * h11 + r12 * h21, r10 * h02 + r11 * h12 + r12 * h22,
            r22 * h20, r21 * h11 + r22 * h21, r21 * h12 + r22 * h22,
        ), (
            hx + r00 * px + r01 * py + r02 * pz,
            hy + r10 * px + r11 * py + r12 * pz,
            hz + r21 * py + r22 * pz,
        )


@functools.cache
def leg_floats(side: str) -> LegFloats:
    """:class:`LegFloats` of the ``side`` leg (torso to ``{side}_sole``)."""
    return LegFloats.of(leg_axis_chain(side))


def sole_in_torso_scalar(side: str, leg_angles) -> tuple[tuple[float, ...], tuple[float, float, float]]:
    """:func:`sole_in_torso` on plain floats: R_TS (nine) and p_TS (three)."""
    return leg_floats(side).forward(leg_angles)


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
