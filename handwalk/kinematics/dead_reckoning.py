"""Dead reckoning of the torso pose from the support foot (paper Sec. 4).

The robot knows where its support foot stands (the sole pose it landed on),
measures its legs with the encoders and its torso attitude with the IMU
(filtered: :mod:`handwalk.kinematics.attitude`). Chaining the two gives the
torso pose in world:

    R_WT = R̂_WT (the attitude estimate),    p_WT = p_WS − R_WT · p_TS

where S is the support sole frame and X_TS the sole pose in the torso frame
from leg forward kinematics. A foot that lands gets its sole pose from the
same chain through the foot that still stands, X_WS' = X_WT · X_TS'. Nothing
assumes a level floor: the sole poses are full 3-D poses, and the floor is a
plane estimated from the chain and the IMU's gravity direction (R_WT) while
the robot first stands (:mod:`handwalk.kinematics.ground`). As the paper
flattens each footprint onto the level ground, a landed foot is laid flat
onto that plane, at its estimated x, y and heading: its height and tilt then
do not walk randomly from step to step.

Averaging in double support: the pose placed at the landing tick alone
carries that tick's attitude and encoder noise into every later footprint
(a random walk over the steps). While both feet stand, the landing foot's
pose is instead the running mean of the chain's estimates through the foot
that still stands (:func:`mean_pose`), and the torso is placed from that
standing foot; when it lifts, the mean is frozen and the landed foot takes
over. White noise of σ per tick averages down to σ/√n over n ticks of
double support (the filtered attitude's error, correlated over its time
constant, does not average further).

Poses are plain floats: rotations as nine floats, row-major; the 1 kHz
estimator calls these on 3-vectors, where numpy's per-call cost exceeds the
arithmetic.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from handwalk.kinematics.chain import AxisChain, leg_axis_chain
from handwalk.kinematics.ground import lay_on_plane


def torso_from_sole(R_WT, p_WS, p_TS) -> tuple[float, float, float]:
    """p_WT = p_WS − R_WT p_TS (m): the torso position from the attitude
    R_WT (nine floats), the sole position p_WS in world and the sole
    position p_TS in the torso frame."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R_WT
    x, y, z = p_TS
    return (
        p_WS[0] - (r00 * x + r01 * y + r02 * z),
        p_WS[1] - (r10 * x + r11 * y + r12 * z),
        p_WS[2] - (r20 * x + r21 * y + r22 * z),
    )


def sole_in_world(R_WT, p_WT, R_TS, p_TS) -> tuple[tuple[float, ...], tuple[float, float, float]]:
    """X_WS = X_WT X_TS: R_WS (nine floats) and p_WS (m) of a sole at X_TS
    seen from a torso at X_WT."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R_WT
    s00, s01, s02, s10, s11, s12, s20, s21, s22 = R_TS
    x, y, z = p_TS
    return (
        r00 * s00 + r01 * s10 + r02 * s20, r00 * s01 + r01 * s11 + r02 * s21, r00 * s02 + r01 * s12 + r02 * s22,
        r10 * s00 + r11 * s10 + r12 * s20, r10 * s01 + r11 * s11 + r12 * s21, r10 * s02 + r11 * s12 + r12 * s22,
        r20 * s00 + r21 * s10 + r22 * s20, r20 * s01 + r21 * s11 + r22 * s21, r20 * s02 + r21 * s12 + r22 * s22,
    ), (
        p_WT[0] + r00 * x + r01 * y + r02 * z,
        p_WT[1] + r10 * x + r11 * y + r12 * z,
        p_WT[2] + r20 * x + r21 * y + r22 * z,
    )


def footprint_of_pose(R_WS, p_WS) -> tuple[float, float, float]:
    """The footprint (x, y, yaw) (m, rad) of a sole pose: its position's x
    and y, and the heading of its x axis in the world's horizontal plane."""
    return (p_WS[0], p_WS[1], math.atan2(R_WS[3], R_WS[0]))


def level_sole_pose(footprint) -> tuple[tuple[float, ...], tuple[float, float, float]]:
    """The sole pose of a footprint (x, y, yaw) on level ground z = 0."""
    x, y, yaw = footprint
    c, s = math.cos(yaw), math.sin(yaw)
    return (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0), (float(x), float(y), 0.0)


def mean_pose(total, count: float) -> tuple[tuple[float, ...], tuple[float, float, float]]:
    """The mean of ``count`` >= 1 sole poses from their entry-wise sum
    ``total`` (12 floats: R row-major, then p), its rotation projected back
    onto SO(3) (:func:`orthonormalized`). The entry-wise mean of rotations
    within δ rad of each other is a rotation to O(δ²) before the projection,
    and the projection moves it by as little."""
    if not count >= 1.0:
        raise ValueError(f"a mean needs at least one sample, got {count!r}")
    k = 1.0 / count
    mean = [k * v for v in total]
    return orthonormalized(mean[:9]), (mean[9], mean[10], mean[11])


def orthonormalized(R) -> tuple[float, ...]:
    """The rotation nearest a near-rotation R (nine floats), to first order:
    Gram–Schmidt on its first two columns, the third their cross product."""
    r00, r01, _, r10, r11, _, r20, r21, _ = R
    n = math.sqrt(r00 * r00 + r10 * r10 + r20 * r20)
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError("cannot orthonormalize a matrix with a zero or non-finite column")
    x0, x1, x2 = r00 / n, r10 / n, r20 / n
    d = x0 * r01 + x1 * r11 + x2 * r21
    y0, y1, y2 = r01 - d * x0, r11 - d * x1, r21 - d * x2
    m = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    y0, y1, y2 = y0 / m, y1 / m, y2 / m
    z0, z1, z2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
    return (x0, y0, z0, x1, y1, z1, x2, y2, z2)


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
        if tuple(map(int, chain.axis)) != cls.AXES or any(any(o[i]) for i in (1, 2, 5)):
            raise ValueError(
                f"leg chain with axes {chain.axis} and offsets {o} is not a yaw-roll-pitch hip, "
                "pitch knee and pitch-roll ankle"
            )
        point = lambda a: tuple(map(float, a))  # noqa: E731
        return cls(tuple(map(float, chain.axis_sign)), point(o[0]), point(o[3]), point(o[4]), point(chain.p_tip))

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


def torso_position_noise(encoder_sigma: float, leg_angles, side: str = "l") -> float:
    """σ (m) of the dead-reckoned torso position's white noise from the
    encoders: p_WT = p_WS − R_WT p_TS moves with p_TS, whose noise from
    independent joint noise of ``encoder_sigma`` (rad) is σ_q ‖J_i‖ along
    each torso axis i, J the leg's positional Jacobian at ``leg_angles``
    (the six angles of the ``side`` leg). Returns the largest of the three
    (the attitude's error is filtered and slow: it is not part of it)."""
    if not (math.isfinite(encoder_sigma) and encoder_sigma >= 0.0):
        raise ValueError(f"encoder_sigma must be >= 0 rad, got {encoder_sigma!r}")
    from handwalk.kinematics.chain import leg_chain

    J = leg_chain(side).jacobian(np.asarray(leg_angles, dtype=float))[2][3:]
    return float(encoder_sigma * np.linalg.norm(J, axis=1).max())


def place_feet(R_WT, soles, was_contact, contact, support: int, poses, fixed, sums, counts, floor=None):
    """One tick of the sole-pose bookkeeping and the torso position.

    R_WT: the attitude (nine floats). soles: per foot (left, right) its X_TS
    from the encoders, (R_TS nine floats, p_TS three). was_contact, contact:
    per foot, in contact before and after this tick's force reading.
    support: 0 (left) or 1 (right), after this tick's reading
    (:func:`support_after`). poses: per foot its believed sole pose, 12
    floats (R_WS row-major, p_WS). fixed: per foot, whether that pose is
    established (the foot stands and its pose is final). sums, counts: per
    foot the running sum (12 floats) and number of the chain's estimates of
    a landed foot whose pose is still being averaged. floor: the floor plane
    (n_x, n_y, n_z, d) (:mod:`handwalk.kinematics.ground`) or None; with a
    floor, a landed foot's mean pose is laid flat onto it at the mean's x, y
    and heading (the paper's footprint on the level ground, on the
    estimated floor), which keeps its height from walking randomly.

    The rules, in order:

    1. A foot that lifts is no longer fixed; a foot that lands starts a new
       average (count 0).
    2. A landed foot being averaged is frozen (fixed, at its mean) once no
       other fixed foot stands to place the torso from.
    3. The anchor, the foot the torso is placed from, is the support foot if
       it is fixed, else the other foot if that one is fixed and standing,
       else the support foot as it is.
    4. p_WT = p_WS(anchor) − R_WT p_TS(anchor).
    5. Every other foot: standing and being averaged, its pose is the mean
       of its chain estimates X_WT X_TS so far (this one included); in the
       air, it is this tick's estimate; standing and fixed, it keeps its pose.

    Returns (p_WT, poses, fixed, sums, counts, anchor), new lists and the
    anchor's index; the inputs are not modified.
    """
    poses = [list(p) for p in poses]
    fixed = list(fixed)
    sums = [list(s) for s in sums]
    counts = list(counts)
    for j in (0, 1):
        if was_contact[j] and not contact[j]:
            fixed[j] = False
        elif contact[j] and not was_contact[j]:
            fixed[j] = False
            sums[j] = [0.0] * 12
            counts[j] = 0.0
    for j in (0, 1):
        o = 1 - j
        if contact[j] and not fixed[j] and not (fixed[o] and contact[o]):
            if counts[j] >= 1.0:
                R, p = _landed(mean_pose(sums[j], counts[j]), floor)
                poses[j] = [*R, *p]
            fixed[j] = True
    other = 1 - support
    if fixed[support]:
        anchor = support
    elif fixed[other] and contact[other]:
        anchor = other
    else:
        anchor = support
    p_WT = torso_from_sole(R_WT, poses[anchor][9:12], soles[anchor][1])
    j = 1 - anchor
    if not (contact[j] and fixed[j]):
        R_WS, p_WS = sole_in_world(R_WT, p_WT, *soles[j])
        if contact[j]:
            sums[j] = [a + b for a, b in zip(sums[j], (*R_WS, *p_WS))]
            counts[j] += 1.0
            R_WS, p_WS = _landed(mean_pose(sums[j], counts[j]), floor)
        poses[j] = [*R_WS, *p_WS]
    return p_WT, poses, fixed, sums, counts, anchor


def _landed(pose, floor):
    """A standing foot's mean pose, laid onto ``floor`` if there is one."""
    if floor is None:
        return pose
    return lay_on_plane(floor, *pose)
