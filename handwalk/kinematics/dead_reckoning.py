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

Rolling contact: a standing foot that rocks onto its toes or an edge, or
spins on them (a push, a late weight shift), moves its sole origin while
the point it stands on stays put. A flat foot cannot turn about an inner
point without slipping: it rolls about an edge, and its centre of pressure
(from the foot F/T) then sits on that edge. So each tick a standing foot
whose CoP is within an edge margin of its sole's contact area (or beyond
it) turns to its measured orientation R̂_WT R_TS about its CoP, the point
that does not slide (:func:`roll_about_contact_kernel`), and the torso is
placed from the contact point through the leg chain:

    p_WT = c_W − R_WT (p_TS + R_TS c_S),   c_W = p_WS + R_WS c_S

with c_S the CoP in the sole frame. A foot whose CoP is further in keeps
its pose: it stands flat, and the measured orientation's error (the
attitude filter's, a few mrad) times the CoP's travel across the sole
would otherwise move it by tenths of a millimetre a step. While a foot
rolls, the tick-to-tick noise of the measured orientation telescopes: it
moves the pose by its change times the CoP's offset, not by a random walk.
This is the stationary-contact assumption of contact-aided leg odometry
(Bloesch et al. 2013, "State estimation for legged robots", for point
feet) put at the edge a flat foot rolls on.

Poses are plain floats: rotations as nine floats, row-major. The functions
the 1 kHz estimator's compiled tick calls are compiled kernels
(``*_kernel``), each with a Python adapter that takes any sequence.
"""

from __future__ import annotations

import math

import numpy as np

from handwalk.kinematics.chain import leg_axis_chain
from handwalk.kinematics.ground import lay_on_plane_kernel
from handwalk.util.jit import floats, kernel


def torso_from_sole(R_WT, p_WS, p_TS) -> tuple[float, float, float]:
    """p_WT = p_WS − R_WT p_TS (m): the torso position from the attitude
    R_WT (nine floats), the sole position p_WS in world and the sole
    position p_TS in the torso frame."""
    return torso_from_sole_kernel(floats(R_WT), floats(p_WS), floats(p_TS))


@kernel
def torso_from_sole_kernel(R_WT, p_WS, p_TS):
    """:func:`torso_from_sole` on float tuples, compiled."""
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
    return sole_in_world_kernel(floats(R_WT), floats(p_WT), floats(R_TS), floats(p_TS))


@kernel
def sole_in_world_kernel(R_WT, p_WT, R_TS, p_TS):
    """:func:`sole_in_world` on float tuples, compiled."""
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
    return footprint_kernel(float(R_WS[0]), float(R_WS[3]), float(p_WS[0]), float(p_WS[1]))


@kernel
def footprint_kernel(r00, r10, x, y):
    """:func:`footprint_of_pose` from R_WS's first column (r00, r10) and p_WS's x, y."""
    return (x, y, math.atan2(r10, r00))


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
    return mean_pose_kernel(np.asarray(total, dtype=float), float(count))


@kernel
def mean_pose_kernel(total, count):
    """:func:`mean_pose` of the 12-array ``total``, compiled (count >= 1)."""
    k = 1.0 / count
    R = orthonormalized((k * total[0], k * total[1], k * total[2], k * total[3], k * total[4],
                                k * total[5], k * total[6], k * total[7], k * total[8]))
    return R, (k * total[9], k * total[10], k * total[11])


@kernel
def orthonormalized(R):
    """The rotation nearest a near-rotation R (a 9-tuple, row-major), to
    first order: Gram–Schmidt on its first two columns, the third their
    cross product."""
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
    k, left, right, touchdown = support_kernel(
        0 if support == "l" else 1, bool(in_contact[0]), bool(in_contact[1]), float(f_left), float(f_right),
        float(on_n), float(off_n), bool(swung[0]), bool(swung[1]))
    return ("l", "r")[k], (left, right), touchdown


@kernel
def support_kernel(k, was_left, was_right, f_left, f_right, on_n, off_n, swung_left, swung_right):
    """:func:`support_after` with the support as 0 (left) or 1 (right),
    compiled: (support, left in contact, right in contact, touchdown)."""
    left = f_left > off_n if was_left else f_left > on_n
    right = f_right > off_n if was_right else f_right > on_n
    contact = (left, right)
    was = (was_left, was_right)
    other = 1 - k
    # A landing counts only while the support foot stands: a reading with
    # neither foot down (the force sensors before the first physics step, or
    # a jump) is no step.
    touchdown = contact[other] and not was[other] and was[k] and (swung_right if other == 1 else swung_left)
    if touchdown or (contact[other] and not contact[k]):
        k = other
    return k, left, right, touchdown


def quaternion_rotation(wxyz) -> tuple[float, ...]:
    """R (nine floats, row-major) of the quaternion (w, x, y, z), normalized
    first (an IMU reading is unit only up to rounding and noise). A zero or
    non-finite quaternion gives NaNs."""
    return quaternion_rotation_kernel(floats(wxyz))


@kernel
def quaternion_rotation_kernel(wxyz):
    """:func:`quaternion_rotation` of a 4-tuple, compiled."""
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


@kernel
def roll_about_contact_kernel(R_WT, R_TS, cop, box, margin, pose):
    """Turn a standing sole's pose (12, in place: R_WS row-major, p_WS) to
    its measured orientation R_WT R_TS (R_WT nine floats, R_TS an array of
    nine) about its contact point, if the CoP ``cop`` (x, y in the sole
    frame, m) is within ``margin`` (m) of the edge of ``box`` (x_min, x_max,
    y_min, y_max, m: the sole's contact area) or beyond it: the CoP,
    clamped into the box, keeps its world position c_W = p_WS + R_WS c_S."""
    if (box[0] + margin < cop[0] < box[1] - margin) and (box[2] + margin < cop[1] < box[3] - margin):
        return
    cx = min(max(cop[0], box[0]), box[1])
    cy = min(max(cop[1], box[2]), box[3])
    c0 = pose[9] + pose[0] * cx + pose[1] * cy
    c1 = pose[10] + pose[3] * cx + pose[4] * cy
    c2 = pose[11] + pose[6] * cx + pose[7] * cy
    R_new, _ = sole_in_world_kernel(R_WT, (0.0, 0.0, 0.0),
                                    (R_TS[0], R_TS[1], R_TS[2], R_TS[3], R_TS[4], R_TS[5], R_TS[6], R_TS[7],
                                     R_TS[8]), (0.0, 0.0, 0.0))
    for i in range(9):
        pose[i] = R_new[i]
    pose[9] = c0 - (R_new[0] * cx + R_new[1] * cy)
    pose[10] = c1 - (R_new[3] * cx + R_new[4] * cy)
    pose[11] = c2 - (R_new[6] * cx + R_new[7] * cy)


def place_feet(R_WT, soles, was_contact, contact, support: int, poses, fixed, sums, counts, floor=None,
               cops=None, contact_box=None, edge_margin=0.0):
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
    cops: per foot its CoP (x, y) in its sole frame (m), or None;
    contact_box: (x_min, x_max, y_min, y_max) of the soles' contact area
    (m), which the CoPs are clamped into (needed with ``cops``);
    edge_margin: how near the box's edge (m) a CoP makes its foot roll.

    The rules (:func:`place_feet_kernel`), in order:

    1. A foot that lifts is no longer fixed; a foot that lands starts a new
       average (count 0).
    2. A landed foot being averaged is frozen (fixed, at its mean) once no
       other fixed foot stands to place the torso from.
    3. With ``cops``, every fixed foot that stands through this tick with
       its CoP within ``edge_margin`` of the contact area's edge rolls to
       its measured orientation about its CoP
       (:func:`roll_about_contact_kernel`).
    4. The anchor, the foot the torso is placed from, is the support foot if
       it is fixed, else the other foot if that one is fixed and standing,
       else the support foot as it is.
    5. p_WT = p_WS(anchor) − R_WT p_TS(anchor).
    6. Every other foot: standing and being averaged, its pose is the mean
       of its chain estimates X_WT X_TS so far (this one included); in the
       air, it is this tick's estimate; standing and fixed, it keeps its pose.

    Returns (p_WT, poses, fixed, sums, counts, anchor), new lists and the
    anchor's index; the inputs are not modified.
    """
    soles_R = np.array([list(soles[0][0]), list(soles[1][0])], dtype=float)
    soles_p = np.array([list(soles[0][1]), list(soles[1][1])], dtype=float)
    poses_a = np.array([list(poses[0]), list(poses[1])], dtype=float)
    fixed_a = np.array([1.0 if f else 0.0 for f in fixed])
    sums_a = np.array([list(sums[0]), list(sums[1])], dtype=float)
    counts_a = np.array(list(counts), dtype=float)
    plane = floats(floor) if floor is not None else (0.0, 0.0, 1.0, 0.0)
    rolls = cops is not None
    if rolls and contact_box is None:
        raise ValueError("cops need the soles' contact_box")
    cops_a = np.array([list(cops[0]), list(cops[1])], dtype=float) if rolls else np.zeros((2, 2))
    box = floats(contact_box) if rolls else (0.0, 0.0, 0.0, 0.0)
    p_WT, anchor = place_feet_kernel(
        floats(R_WT), soles_R, soles_p, bool(was_contact[0]), bool(was_contact[1]), bool(contact[0]),
        bool(contact[1]), int(support), poses_a, fixed_a, sums_a, counts_a, plane, floor is not None,
        cops_a, box, float(edge_margin), rolls,
    )
    return (p_WT, [poses_a[0].tolist(), poses_a[1].tolist()], [bool(f) for f in fixed_a],
            [sums_a[0].tolist(), sums_a[1].tolist()], counts_a.tolist(), anchor)


@kernel
def place_feet_kernel(R_WT, soles_R, soles_p, was_left, was_right, left, right, support, poses, fixed, sums,
                      counts, floor, has_floor, cops, contact_box, edge_margin, rolls):
    """:func:`place_feet` on arrays, compiled: soles_R (2, 9), soles_p
    (2, 3); poses (2, 12), fixed (2,) (1.0 or 0.0), sums (2, 12) and counts
    (2,) updated in place; floor a 4-tuple used when ``has_floor``; cops
    (2, 2), the 4-tuple contact_box and edge_margin (m) used when
    ``rolls``. Returns
    (p_WT, anchor)."""
    was = (was_left, was_right)
    contact = (left, right)
    for j in range(2):
        if was[j] and not contact[j]:
            fixed[j] = 0.0
        elif contact[j] and not was[j]:
            fixed[j] = 0.0
            sums[j, :] = 0.0
            counts[j] = 0.0
    for j in range(2):
        o = 1 - j
        if contact[j] and fixed[j] == 0.0 and not (fixed[o] != 0.0 and contact[o]):
            if counts[j] >= 1.0:
                _landed_into(sums[j], counts[j], floor, has_floor, poses[j])
            fixed[j] = 1.0
    if rolls:
        for j in range(2):
            if was[j] and contact[j] and fixed[j] != 0.0:
                roll_about_contact_kernel(R_WT, soles_R[j], cops[j], contact_box, edge_margin, poses[j])
    other = 1 - support
    if fixed[support] != 0.0:
        anchor = support
    elif fixed[other] != 0.0 and contact[other]:
        anchor = other
    else:
        anchor = support
    pa = soles_p[anchor]
    p_WT = torso_from_sole_kernel(R_WT, (poses[anchor, 9], poses[anchor, 10], poses[anchor, 11]),
                                  (pa[0], pa[1], pa[2]))
    j = 1 - anchor
    if not (contact[j] and fixed[j] != 0.0):
        r, pj = soles_R[j], soles_p[j]
        R_WS, p_WS = sole_in_world_kernel(R_WT, p_WT, (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]),
                                          (pj[0], pj[1], pj[2]))
        if contact[j]:
            for i in range(9):
                sums[j, i] += R_WS[i]
            for i in range(3):
                sums[j, 9 + i] += p_WS[i]
            counts[j] += 1.0
            _landed_into(sums[j], counts[j], floor, has_floor, poses[j])
        else:
            for i in range(9):
                poses[j, i] = R_WS[i]
            for i in range(3):
                poses[j, 9 + i] = p_WS[i]
    return p_WT, anchor


@kernel
def _landed_into(total, count, floor, has_floor, pose):
    """A standing foot's mean pose into ``pose`` (12), laid onto ``floor``
    if there is one."""
    R, p = mean_pose_kernel(total, count)
    if has_floor:
        R, p = lay_on_plane_kernel(floor, R, p)
    for i in range(9):
        pose[i] = R[i]
    for i in range(3):
        pose[9 + i] = p[i]


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    eye = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    sole = (eye, (0.0, 0.09, -0.6))
    place_feet(eye, (sole, sole), (True, True), (True, True), 0, ([*eye, 0.0, 0.09, 0.0],) * 2, (True, True),
               ([0.0] * 12,) * 2, (0.0, 0.0), (0.0, 0.0, 1.0, 0.0))
    support_after("l", (True, True), 300.0, 300.0, 150.0, 25.0)
    quaternion_rotation((1.0, 0.0, 0.0, 0.0))
