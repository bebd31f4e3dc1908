"""The ground plane under the feet, as the robot estimates it, and foot
poses laid onto it.

A plane is (n_x, n_y, n_z, d): the points p with n · p = d, n the unit
upward normal (world). A sole standing flat on the ground has its z axis
along n, so the pose of a standing sole (from the attitude estimate and the
leg encoders: :mod:`handwalk.kinematics.dead_reckoning`) gives the plane
through it. The walking plan is made for level ground z = 0; a planned
foot (x, y, lift above the ground, heading) is laid onto the estimated
plane by :func:`foot_on_ground`: the sole tilted with the ground, at the
ground's height under (x, y), lifted along world z. On level ground the
result is the planned pose itself.

Plain floats (rotations as nine floats, row-major); the functions the
compensator's compiled tick calls are kernels, each with its float adapter.
"""

from __future__ import annotations

import math

from handwalk.util.jit import floats, kernel

#: The level floor z = 0.
LEVEL_GROUND = (0.0, 0.0, 1.0, 0.0)

#: A floor's normal points up by at least this much (its z component).
MIN_NORMAL_Z = 0.5


def ground_plane_of_sole(R_WS, p_WS) -> tuple[float, float, float, float]:
    """The plane through a flat sole at X_WS: n = R_WS e_z, d = n · p_WS."""
    return plane_of_sole(float(R_WS[2]), float(R_WS[5]), float(R_WS[8]), float(p_WS[0]), float(p_WS[1]),
                         float(p_WS[2]))


@kernel
def plane_of_sole(n0, n1, n2, x, y, z):
    """:func:`ground_plane_of_sole` from R_WS's third column and p_WS, compiled."""
    norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
    return (n0, n1, n2, n0 * x + n1 * y + n2 * z)


def mean_plane(total, count: float) -> tuple[float, float, float, float]:
    """The mean of ``count`` >= 1 planes from their entry-wise sum: the
    normal's mean renormalized, and the mean offset (for planes whose
    normals are close, as the same floor seen over many ticks)."""
    if not count >= 1.0:
        raise ValueError(f"a mean needs at least one plane, got {count!r}")
    t = floats(total)
    return mean_plane_kernel(t[0], t[1], t[2], t[3], float(count))


@kernel
def mean_plane_kernel(s0, s1, s2, s3, count):
    """:func:`mean_plane` of the sum (s0, s1, s2, s3), compiled (count >= 1)."""
    n0, n1, n2, d = s0 / count, s1 / count, s2 / count, s3 / count
    norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    return (n0 / norm, n1 / norm, n2 / norm, d / norm)


def level_within(plane, angle_rad: float) -> tuple[float, float, float, float]:
    """``plane`` itself, or the level plane at its height under the origin
    if its normal is within ``angle_rad`` of vertical."""
    return level_within_kernel(floats(plane), float(angle_rad))


@kernel
def level_within_kernel(plane, angle_rad):
    """:func:`level_within` of a 4-tuple, compiled."""
    n0, n1, n2, d = plane
    if math.acos(max(-1.0, min(1.0, n2))) <= angle_rad:
        return (0.0, 0.0, 1.0, d / n2)
    return plane


def check_ground_plane(plane) -> tuple[float, float, float, float]:
    """The plane as four floats; raises ValueError unless its normal is a
    finite unit vector pointing up by at least :data:`MIN_NORMAL_Z`."""
    n0, n1, n2, d = (float(v) for v in plane)
    if not all(map(math.isfinite, (n0, n1, n2, d))) or abs(n0 * n0 + n1 * n1 + n2 * n2 - 1.0) > 1e-6:
        raise ValueError(f"a ground plane needs a finite unit normal, got {tuple(plane)!r}")
    if n2 < MIN_NORMAL_Z:
        raise ValueError(f"the ground plane's normal {n0, n1, n2} does not point up")
    return (n0, n1, n2, d)


def ground_height(plane, x: float, y: float) -> float:
    """z (m) of the plane above (x, y): (d − n_x x − n_y y) / n_z."""
    n0, n1, n2, d = plane
    return plane_height(float(n0), float(n1), float(n2), float(d), float(x), float(y))


@kernel
def plane_height(n0, n1, n2, d, x, y):
    """:func:`ground_height` of the plane (n0, n1, n2, d), compiled."""
    return (d - n0 * x - n1 * y) / n2


def tilt_to_normal(n) -> tuple[float, ...]:
    """The smallest rotation taking e_z to the unit vector n (nine floats):
    about e_z × n by the angle between them (Rodrigues)."""
    n0, n1, n2 = n
    return tilt_to(float(n0), float(n1), float(n2))


@kernel
def tilt_to(n0, n1, n2):
    """:func:`tilt_to_normal` of (n0, n1, n2), compiled."""
    # axis·sin = e_z × n = (−n1, n0, 0); cos = n2.
    s2 = n0 * n0 + n1 * n1
    if s2 < 1e-30:
        return (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    k = (1.0 - n2) / s2  # (1 − cos)/sin²
    return (
        1.0 - k * n0 * n0, -k * n0 * n1, n0,
        -k * n0 * n1, 1.0 - k * n1 * n1, n1,
        -n0, -n1, n2,
    )


def foot_on_ground(plane, x: float, y: float, lift: float, yaw: float):
    """The sole pose (R_WF nine floats, p_WF m) of a planned foot at (x, y),
    ``lift`` (m) above the level plan's ground, heading ``yaw`` (rad), laid
    onto ``plane``: R_WF = tilt(n) Rz(yaw), p_WF = (x, y, ground height +
    lift)."""
    n0, n1, n2, d = plane
    return foot_on_plane(float(n0), float(n1), float(n2), float(d), float(x), float(y), float(lift), float(yaw))


@kernel
def foot_on_plane(n0, n1, n2, d, x, y, lift, yaw):
    """:func:`foot_on_ground` on the plane (n0, n1, n2, d), compiled."""
    t00, t01, t02, t10, t11, t12, t20, t21, t22 = tilt_to(n0, n1, n2)
    c, s = math.cos(yaw), math.sin(yaw)
    R = (
        t00 * c + t01 * s, -t00 * s + t01 * c, t02,
        t10 * c + t11 * s, -t10 * s + t11 * c, t12,
        t20 * c + t21 * s, -t20 * s + t21 * c, t22,
    )
    return R, (x, y, plane_height(n0, n1, n2, d, x, y) + lift)


def lay_on_plane(plane, R_WF, p_WF):
    """A sole pose (R_WF nine floats, p_WF m) laid flat onto ``plane``: its
    z axis the plane's normal n, its x axis its own projected onto the plane
    (the heading kept), its origin moved along world z onto the plane (x, y
    kept). A pose already flat on the plane is returned as it is. Raises
    ValueError for a sole whose x axis is the normal."""
    return lay_on_plane_kernel(floats(plane), floats(R_WF), floats(p_WF))


@kernel
def lay_on_plane_kernel(plane, R_WF, p_WF):
    """:func:`lay_on_plane` on float tuples, compiled."""
    n0, n1, n2, d = plane
    x0, x1, x2 = R_WF[0], R_WF[3], R_WF[6]
    dot = x0 * n0 + x1 * n1 + x2 * n2
    x0, x1, x2 = x0 - dot * n0, x1 - dot * n1, x2 - dot * n2
    m = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if not m > 1e-9:
        raise ValueError("a sole standing on its toe or heel cannot be laid onto the floor")
    x0, x1, x2 = x0 / m, x1 / m, x2 / m
    y0, y1, y2 = n1 * x2 - n2 * x1, n2 * x0 - n0 * x2, n0 * x1 - n1 * x0
    return (x0, y0, n0, x1, y1, n1, x2, y2, n2), (p_WF[0], p_WF[1], plane_height(n0, n1, n2, d, p_WF[0], p_WF[1]))


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    foot_on_ground(LEVEL_GROUND, 0.0, 0.0, 0.0, 0.0)
    eye = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    lay_on_plane(LEVEL_GROUND, eye, (0.0, 0.0, 0.0))
    level_within(mean_plane(ground_plane_of_sole(eye, (0.0, 0.0, 0.0)), 1.0), 0.01)
