"""Rotation helpers for the kinematics layer.

Rotation matrices are ``(..., 3, 3)`` arrays and rotation vectors (axis times
angle, radians) are ``(..., 3)`` arrays; every function broadcasts over the
leading batch shape. :func:`log_so3_rowmajor`, the compiled log that every
other kernel calls, and :func:`is_rotation` take one rotation as nine
entries, row-major.

A rotation vector w = θ u of R satisfies R = exp([w]×) with θ in [0, π].
"""

from __future__ import annotations

import math

import numpy as np

from handwalk.util.jit import c_array, kernel


def skew(w: np.ndarray) -> np.ndarray:
    """The matrix [w]× with [w]× v = w × v, ``(..., 3) -> (..., 3, 3)``."""
    w = np.asarray(w, dtype=float)
    S = np.zeros(w.shape + (3,))
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    S[..., 0, 1], S[..., 0, 2] = -z, y
    S[..., 1, 0], S[..., 1, 2] = z, -x
    S[..., 2, 0], S[..., 2, 1] = -y, x
    return S


def rot_x(angle: np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` (rad) about x, ``(...,) -> (..., 3, 3)``."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(np.shape(angle) + (3, 3))
    R[..., 0, 0] = 1.0
    R[..., 1, 1], R[..., 1, 2] = c, -s
    R[..., 2, 1], R[..., 2, 2] = s, c
    return R


def rot_y(angle: np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` (rad) about y, ``(...,) -> (..., 3, 3)``."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(np.shape(angle) + (3, 3))
    R[..., 1, 1] = 1.0
    R[..., 0, 0], R[..., 0, 2] = c, s
    R[..., 2, 0], R[..., 2, 2] = -s, c
    return R


def rot_z(angle: np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` (rad) about z, ``(...,) -> (..., 3, 3)``.

    This is also the yaw matrix of a heading ``angle`` in the horizontal plane.
    """
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(np.shape(angle) + (3, 3))
    R[..., 2, 2] = 1.0
    R[..., 0, 0], R[..., 0, 1] = c, -s
    R[..., 1, 0], R[..., 1, 1] = s, c
    return R


def yaw_of(R: np.ndarray) -> np.ndarray:
    """The yaw (rad, in (−π, π]) of R = Rz(yaw) Ry(pitch) Rx(roll):
    the heading of R's x axis projected on the horizontal plane."""
    R = np.asarray(R, dtype=float)
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def quaternion_to_matrix(wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of quaternions (w, x, y, z)
    ``(..., 4)``, normalized first."""
    q = np.asarray(wxyz, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def exp_so3(w: np.ndarray) -> np.ndarray:
    """R = exp([w]×) by Rodrigues' formula, ``(..., 3) -> (..., 3, 3)``.

    The small-angle series keeps the result exact to rounding near θ = 0.
    """
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)
    small = theta < 1e-6
    safe = np.where(small, 1.0, theta)
    # sin θ / θ and (1 − cos θ) / θ², with their Taylor series near 0.
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    K = skew(w)
    return np.eye(3) + a[..., None, None] * K + b[..., None, None] * (K @ K)


def log_so3(R: np.ndarray) -> np.ndarray:
    """The rotation vector w of R, with |w| = θ in [0, π], ``(..., 3, 3) -> (..., 3)``
    (:func:`log_so3_rowmajor` on every sample)."""
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"expected rotations (..., 3, 3), got {R.shape}")
    flat = c_array(R.reshape(-1, 9))
    w = np.empty((flat.shape[0], 3))
    _log_so3_many(flat, w)
    return w.reshape(R.shape[:-2] + (3,))


@kernel
def _log_so3_many(R9, w):
    for n in range(R9.shape[0]):
        log_so3_rowmajor(R9[n], w[n])


@kernel
def log_so3_rowmajor(r, w):
    """The rotation vector of the rotation ``r`` (nine entries, row-major)
    into ``w`` (three), |w| = θ in [0, π]: the one implementation of log on
    SO(3), compiled.

    Two well-conditioned branches. For θ ≤ π/2 the antisymmetric part
    v = vee(R − Rᵀ)/2 = sin θ u gives w = (θ / sin θ) v. For θ > π/2 the
    symmetric part (R + Rᵀ)/2 − cos θ I = (1 − cos θ) u uᵀ gives the axis from
    its largest column, with the sign taken from v (at θ = π either sign is
    the same rotation).
    """
    vx, vy, vz = 0.5 * (r[7] - r[5]), 0.5 * (r[2] - r[6]), 0.5 * (r[3] - r[1])
    sin_t = math.sqrt(vx * vx + vy * vy + vz * vz)
    cos_t = min(1.0, max(-1.0, 0.5 * (r[0] + r[4] + r[8] - 1.0)))
    theta = math.atan2(sin_t, cos_t)
    if cos_t >= 0.0:
        # θ / sin θ, with its series 1 + θ²/6 where sin θ is tiny.
        ratio = 1.0 + theta * theta / 6.0 if sin_t < 1e-8 else theta / sin_t
        w[0], w[1], w[2] = ratio * vx, ratio * vy, ratio * vz
        return
    d0, d1, d2 = r[0] - cos_t, r[4] - cos_t, r[8] - cos_t
    if d0 >= d1 and d0 >= d2:
        ux, uy, uz = d0, 0.5 * (r[3] + r[1]), 0.5 * (r[6] + r[2])
    elif d1 >= d2:
        ux, uy, uz = 0.5 * (r[1] + r[3]), d1, 0.5 * (r[7] + r[5])
    else:
        ux, uy, uz = 0.5 * (r[2] + r[6]), 0.5 * (r[5] + r[7]), d2
    n = max(math.sqrt(ux * ux + uy * uy + uz * uz), 1e-300)
    scale = theta / n if ux * vx + uy * vy + uz * vz >= 0.0 else -theta / n
    w[0], w[1], w[2] = scale * ux, scale * uy, scale * uz


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    log_so3(np.eye(3))
    is_rotation(np.eye(3))


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """The angle θ in [0, π] of R (its geodesic distance to the identity, rad)."""
    return np.linalg.norm(log_so3(R), axis=-1)


def is_rotation(R, tolerance: float = 1e-6) -> bool:
    """Whether a row-major 3×3 (nine entries) is a rotation: orthonormal
    rows within ``tolerance`` and a positive determinant
    (:func:`is_rotation_rowmajor`)."""
    return bool(is_rotation_rowmajor(np.asarray(R, dtype=float).ravel(), tolerance))


@kernel
def is_rotation_rowmajor(r, tolerance):
    """:func:`is_rotation` of the nine entries ``r``, compiled."""
    a0, a1, a2, b0, b1, b2, c0, c1, c2 = r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]
    return (
        abs(a0 * a0 + a1 * a1 + a2 * a2 - 1.0) <= tolerance
        and abs(b0 * b0 + b1 * b1 + b2 * b2 - 1.0) <= tolerance
        and abs(c0 * c0 + c1 * c1 + c2 * c2 - 1.0) <= tolerance
        and abs(a0 * b0 + a1 * b1 + a2 * b2) <= tolerance
        and abs(a0 * c0 + a1 * c1 + a2 * c2) <= tolerance
        and abs(b0 * c0 + b1 * c1 + b2 * c2) <= tolerance
        and (a1 * b2 - a2 * b1) * c0 + (a2 * b0 - a0 * b2) * c1 + (a0 * b1 - a1 * b0) * c2 > 0.0
    )
