"""Inverse kinematics of one 7-DOF arm (Eq. 7) and the two emergency modes
of Sec. 5.

The arm is the serial chain :func:`handwalk.kinematics.chain.arm_chain`, from
the torso frame T to the hand's tool centre point H (``{side}_hand_tcp``), with
joints in :data:`spec.ARM_JOINTS` order. Each iteration applies Eq. 7,

    dθ = J# dx + (I − J# J) k,

to the 6×7 geometric Jacobian J (angular rows first, expressed in T) and the
pose error dx = [log(R_TH* R_THᵀ); p_TH* − p_TH], where * marks the target.

Task weighting. The linear rows of J and of dx are divided by the arm's reach
L = :data:`TASK_LENGTH`, so that both halves are dimensionless. This leaves
the undamped solution unchanged (the weighting cancels in J#) and gives the
damping and the manipulability below a unit-free meaning.

Damped pseudo-inverse. J# = Jᵀ (J Jᵀ + λ² I)⁻¹ (the singularity-robust
inverse of Nakamura & Hanafusa, "Inverse kinematic solutions with singularity
robustness for robot manipulator control", J. Dyn. Syst. Meas. Control 108,
1986). The damping grows as the manipulability w = √det(J Jᵀ) (Yoshikawa,
"Manipulability of robotic mechanisms", IJRR 4(2), 1985) falls below w₀:

    λ² = λ_max² (1 − w / w₀)²  for w < w₀,   0 otherwise,

so the solution is exact away from singularities and bounded at them (at
w = 0, |J# dx| ≤ |dx| / 2λ_max). On this arm w ≈ 0.13 at the nominal posture and falls
linearly with the elbow angle, w ≈ 0.18 |elbow|, as the elbow straightens;
w₀ = 0.01 starts damping at an elbow angle of about 3°.

Null-space term. k moves the joint nearest its limit, the one with the
smallest normalized margin m = min(θ − θ_lo, θ_hi − θ) / (θ_hi − θ_lo), away
from that limit (the paper's rule), once it is inside a band β of its range:

    k_i = ± κ (β − m) (θ_hi − θ_lo)  for that joint if m < β,   k = 0 otherwise,

with the sign towards the middle of the range. (I − J# J) removes the part of k
that would move the hand. The band keeps a comfortable arm still: with every
margin above β (the nominal posture's smallest is 0.2) a fixed hand target
gives a fixed arm, as the planner of Sec. 6 assumes. κ is a gain per
iteration. At 1 kHz with one iteration per tick, the defaults κ = 5e-3 and
β = 0.15 make the margin recover with a time constant of 1 / (κ · 1 kHz) =
0.2 s before the projection, which slows it (to about 0.8 s for the wrist yaw
at the nominal posture), and the push is at most κ β (θ_hi − θ_lo) · 1 kHz =
3.2 rad/s (shoulder pitch, the widest range), inside the arm's velocity
limits (4 rad/s and up). The term also lifts the arm out of the straight-elbow singularity
(the elbow then sits on its limit), where Newton steps alone cannot bend the
elbow.

Iteration. Each call takes at least one step (so the null-space term acts on
every control tick, as Eq. 7 does in the paper), then stops as soon as the
position and rotation errors are within tolerance, or after
``max_iterations`` steps. Each step is limited to ``max_step`` rad on every
joint and, by default, the result is clamped to the joint limits.

Emergency modes (Sec. 5). When a solve fails (not converged, singular, or a
non-finite target), :func:`arm_command` turns the solution into a safe joint
command: RELEASE holds the arm (for a hand in the air), LIMP cuts its power
(for a hand that grasps something fixed to the environment). See
:func:`arm_command` for the power-cut model and the latching rule.

J# across control ticks. J# is a smooth function of the arm angles
alone, and between two 1 ms ticks the arm moves by milliradians. So on the
control tick (:func:`arm_commands_tick` carrying each arm's stored
linearization, :data:`LINEARIZATION_SIZE` floats, in the compensator's
Context) the first step of a tick reuses a J# formed at a nearby
configuration, while no joint has moved more than ``jacobian_reuse_rad``
(0.01 rad) from it and it was computed with w ≥ 2 w₀. Every other step, and
every solve of :func:`solve_arm_ik`, linearizes afresh. The pose error dx is
still the exact forward kinematics at every step, so this is Newton's
method with a frozen Jacobian (the chord method): the step still drives the
exact error towards zero, by the factor ‖J J#_old − I‖ per step instead of
quadratically, and the convergence test is unchanged, with exact steps
following a reused one that leaves the error above tolerance. That factor
grows as the manipulability falls: it is small near the nominal posture and
can exceed 1 just above w₀, hence the margin of 2 w₀. The null-space term is
affected alike: (I − J#_old J) k keeps the hand still only to that factor,
so while the push acts a reused J# lets a small part of it into the hand,
which the next step's exact error takes out; forming J# afresh whenever the
push acts would cost a linear solve on each of those steps.
``jacobian_reuse_rad = 0`` gives Eq. 7 linearized at every step, to
rounding.

Implementation. The iteration is one compiled kernel (:func:`_solve`,
:mod:`handwalk.util.jit`) that serves the 1 kHz control tick (one sample,
tracking its J#) and the pattern generator's batches (:func:`_solve_many`,
the same kernel on every sample). J# comes from a Cholesky factor of
J Jᵀ + λ² I, whose diagonal also gives the manipulability w = √det(J Jᵀ).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from typing import NamedTuple, Sequence

import numpy as np

from handwalk.kinematics import chain
from handwalk.kinematics.chain import axis_chain_frames
from handwalk.kinematics.rotations import log_so3_rowmajor
from handwalk.model import spec
from handwalk.util.jit import all_finite, c_array, kernel

__all__ = [
    "TASK_LENGTH",
    "ArmIkParams",
    "IkStatus",
    "ArmIkSolution",
    "ArmIkBatchSolution",
    "solve_arm_ik",
    "solve_arm_ik_batch",
    "EmergencyMode",
    "ArmStatus",
    "ArmCommand",
    "arm_command",
    "LINEARIZATION_SIZE",
    "ArmRequest",
    "ArmTick",
    "arm_commands_tick",
]

#: Characteristic length of the arm (m): shoulder centre to the tool centre
#: point with the arm straight. Divides the linear rows of J and dx.
TASK_LENGTH = spec.UPPER_ARM + spec.FOREARM + spec.WRIST_TO_TCP

#: Added to λ² below the damping onset, so that an exactly singular J Jᵀ
#: still factors.
_EPS_DAMPING = 1e-12
#: A joint this close to a limit (rad), or beyond it, counts as at the limit.
_AT_LIMIT_TOL = 1e-6


# ---------------------------------------------------------------------------
# Parameters and results
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ArmIkParams:
    """Parameters of the Eq. 7 iteration.

    max_iterations: steps per call, at least 1.
    position_tolerance: converged when |p_TH* − p_TH| is below this (m) ...
    rotation_tolerance: ... and the angle of R_TH* R_THᵀ is below this (rad).
    damping_onset: w₀, manipulability below which damping starts (unitless).
    max_damping: λ_max, the damping at w = 0 (unitless).
    singular_manipulability: a solution whose manipulability is below this
        is reported singular (an emergency).
    null_space_gain: κ, per iteration (unitless, see the module docstring).
    null_space_band: β, the normalized margin below which k acts (0 to 0.5).
    clamp_to_limits: clamp every step to the joint limits.
    max_step: largest change of any joint in one step (rad).
    recovery_iterations: on the control tick (:func:`arm_commands_tick`),
        steps per tick while the arm is in an emergency, where each tick's
        solve only probes whether the target is reachable again from the
        held posture. It bounds both the cost of such a tick and the jump on
        recovery, to ``recovery_iterations · max_step`` per joint.
    jacobian_reuse_rad: on the control tick (:func:`arm_commands_tick` with a
        stored linearization), the first step of a tick may reuse the stored
        J# while no joint has moved more than this (rad) from where it was
        computed; 0 forms it afresh at every step. See the module docstring.
    """

    max_iterations: int = 8
    position_tolerance: float = 1e-4
    rotation_tolerance: float = 1e-3
    damping_onset: float = 0.01
    max_damping: float = 0.05
    singular_manipulability: float = 0.002
    null_space_gain: float = 5e-3
    null_space_band: float = 0.15
    clamp_to_limits: bool = True
    max_step: float = 0.2
    recovery_iterations: int = 2
    jacobian_reuse_rad: float = 0.01

    def __post_init__(self):
        for name in ("max_iterations", "recovery_iterations"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")
        for name in ("position_tolerance", "rotation_tolerance", "damping_onset", "max_step"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("max_damping", "singular_manipulability", "null_space_gain", "jacobian_reuse_rad"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)!r}")
        if not 0.0 <= self.null_space_band <= 0.5:
            raise ValueError(f"null_space_band must be in [0, 0.5], got {self.null_space_band!r}")


class IkStatus(enum.IntEnum):
    """Outcome of one solve. Anything but CONVERGED is a failure."""

    CONVERGED = 0
    NOT_CONVERGED = 1  # errors above tolerance after max_iterations steps
    SINGULAR = 2  # manipulability below ArmIkParams.singular_manipulability
    NON_FINITE_TARGET = 3  # the target pose had a NaN or an infinity


@dataclasses.dataclass(frozen=True)
class ArmIkSolution:
    """One arm IK solve.

    q: ``(7,)`` joint angles (rad), :data:`spec.ARM_JOINTS` order. Always
        finite; q_start itself when the target is not finite.
    status: the :class:`IkStatus`.
    converged: both errors within tolerance.
    position_error: |p_TH* − p_TH| at q (m); inf for a non-finite target.
    rotation_error: angle of R_TH* R_THᵀ at q (rad); inf likewise.
    iterations: steps taken (0 for a non-finite target).
    singular: manipulability below the threshold.
    at_limit: some joint is at (or beyond) its limit.
    manipulability: √det(J Jᵀ) of the task-weighted Jacobian at the last
        linearization point, one step before q (unitless).
    side: the arm, ``"l"`` or ``"r"``.
    """

    q: np.ndarray
    status: IkStatus
    converged: bool
    position_error: float
    rotation_error: float
    iterations: int
    singular: bool
    at_limit: bool
    manipulability: float
    side: str

    @property
    def ok(self) -> bool:
        """True when the solution may be commanded: converged, not singular."""
        return self.status == IkStatus.CONVERGED


@dataclasses.dataclass(frozen=True)
class ArmIkBatchSolution:
    """A batch of solves: the fields of :class:`ArmIkSolution` as arrays over
    the batch shape ``...`` (``q`` is ``(..., 7)``, ``status`` holds
    :class:`IkStatus` values as ints)."""

    q: np.ndarray
    status: np.ndarray
    converged: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray
    iterations: np.ndarray
    singular: np.ndarray
    at_limit: np.ndarray
    manipulability: np.ndarray
    side: str

    @property
    def ok(self) -> np.ndarray:
        return self.status == IkStatus.CONVERGED

    def sample(self, index) -> ArmIkSolution:
        """The solve at ``index`` (a tuple into the batch shape, or an int)."""
        return ArmIkSolution(
            q=self.q[index].copy(),
            status=IkStatus(int(self.status[index])),
            converged=bool(self.converged[index]),
            position_error=float(self.position_error[index]),
            rotation_error=float(self.rotation_error[index]),
            iterations=int(self.iterations[index]),
            singular=bool(self.singular[index]),
            at_limit=bool(self.at_limit[index]),
            manipulability=float(self.manipulability[index]),
            side=self.side,
        )


# ---------------------------------------------------------------------------
# The arm model and the compiled iteration
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _ArmModel:
    """The arm chain reduced to what the kernel needs (every joint axis is
    ± a coordinate axis of its frame, the tip frame parallel to the last
    joint frame), the joint limits and the velocity limits (arrays)."""

    chain: chain.AxisChain
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray


@functools.cache
def _arm_model(side: str) -> _ArmModel:
    joints = [spec.JOINT_BY_NAME[name] for name in chain.arm_chain(side).joints]
    return _ArmModel(
        chain=chain.arm_axis_chain(side),
        lower=np.array([j.lower for j in joints]),
        upper=np.array([j.upper for j in joints]),
        velocity=np.array([j.velocity for j in joints]),
    )


def _check_side(side: str) -> _ArmModel:
    if side not in spec.SIDES:
        raise ValueError(f"side must be 'l' or 'r', got {side!r}")
    return _arm_model(side)


#: An arm's stored linearization, flat, as the compensator keeps it in its
#: Context: [q (7, rad) | J# (7×6, row-major) | w]. All zeros is "none":
#: w = 0 is below any damping onset, so it is never reused.
LINEARIZATION_SIZE = 7 + 42 + 1
_LIN_W = 7 + 42
_NO_LINEARIZATION = (0.0,) * LINEARIZATION_SIZE

# Slots of the kernel's parameter vector (:func:`_parameter_vector`).
_MAX_ITERATIONS, _POSITION_TOL, _ROTATION_TOL, _DAMPING_ONSET, _MAX_DAMPING, _SINGULAR_W = range(6)
_NULL_GAIN, _NULL_BAND, _CLAMP, _MAX_STEP, _REUSE_RAD = range(6, 11)


@functools.cache
def _parameter_vector(p: ArmIkParams) -> np.ndarray:
    """``p`` as the float vector the kernels read (slots above)."""
    v = np.array([
        p.max_iterations, p.position_tolerance, p.rotation_tolerance, p.damping_onset, p.max_damping,
        p.singular_manipulability, p.null_space_gain, p.null_space_band, 1.0 if p.clamp_to_limits else 0.0,
        p.max_step, p.jacobian_reuse_rad,
    ], dtype=float)
    v.setflags(write=False)
    return v


@kernel
def _pose_error(Rd, pd, R, p, dx):
    """The task-weighted error dx = [log(R* Rᵀ); (p* − p) / L] into ``dx``
    (six), with |Δp| (m) and |ΔR| (rad); R* and R nine entries row-major."""
    E = np.empty(9)
    for a in range(3):
        for b in range(3):
            # R* Rᵀ: row a of R* dotted with row b of R.
            E[3 * a + b] = Rd[3 * a] * R[3 * b] + Rd[3 * a + 1] * R[3 * b + 1] + Rd[3 * a + 2] * R[3 * b + 2]
    log_so3_rowmajor(E, dx[:3])
    ex, ey, ez = pd[0] - p[0], pd[1] - p[1], pd[2] - p[2]
    dx[3], dx[4], dx[5] = ex / TASK_LENGTH, ey / TASK_LENGTH, ez / TASK_LENGTH
    return math.sqrt(ex * ex + ey * ey + ez * ez), math.sqrt(dx[0] ** 2 + dx[1] ** 2 + dx[2] ** 2)


@kernel
def _task_jacobian(p, axes, origins, J):
    """The task-weighted geometric Jacobian into ``J (6, 7)``: rows 0–2 the
    joint axes, rows 3–5 axis × (p_TH − origin) / L, all in T."""
    for i in range(axes.shape[0]):
        wx, wy, wz = axes[i, 0], axes[i, 1], axes[i, 2]
        dx, dy, dz = p[0] - origins[i, 0], p[1] - origins[i, 1], p[2] - origins[i, 2]
        J[0, i], J[1, i], J[2, i] = wx, wy, wz
        J[3, i] = (wy * dz - wz * dy) / TASK_LENGTH
        J[4, i] = (wz * dx - wx * dz) / TASK_LENGTH
        J[5, i] = (wx * dy - wy * dx) / TASK_LENGTH


@kernel
def _cholesky(A, shift, L):
    """L Lᵀ = A + shift · I into ``L`` (6×6, lower); False when that is not
    positive definite."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j] + shift
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@kernel
def _cholesky_solve(L, b, z):
    """z = (L Lᵀ)⁻¹ b."""
    n = L.shape[0]
    for i in range(n):
        t = b[i]
        for k in range(i):
            t -= L[i, k] * z[k]
        z[i] = t / L[i, i]
    for i in range(n - 1, -1, -1):
        t = z[i]
        for k in range(i + 1, n):
            t -= L[k, i] * z[k]
        z[i] = t / L[i, i]


@kernel
def _transpose_times(J, z, out):
    """out = Jᵀ z."""
    for r in range(J.shape[1]):
        t = 0.0
        for m in range(J.shape[0]):
            t += J[m, r] * z[m]
        out[r] = t


@kernel
def _damped_factor(J, prm, L):
    """Factor J Jᵀ + λ² I into ``L`` with λ² from the manipulability law,
    and return w = √det(J Jᵀ) (0 where J Jᵀ is numerically singular).

    J# = Jᵀ (J Jᵀ + λ² I)⁻¹ with λ² = λ_max² (1 − w / w₀)² below the onset
    w₀, plus :data:`_EPS_DAMPING` so that an exactly singular J still
    factors, and 0 above it: above the onset J# b is the minimum-norm
    solution of J y = b."""
    A = np.empty((6, 6))
    for r in range(6):
        for c in range(r + 1):
            t = 0.0
            for j in range(J.shape[1]):
                t += J[r, j] * J[c, j]
            A[r, c] = A[c, r] = t
    w = 0.0
    if _cholesky(A, 0.0, L):
        w = 1.0
        for i in range(L.shape[0]):
            w *= L[i, i]
        if w >= prm[_DAMPING_ONSET]:
            return w
    shortfall = max(0.0, 1.0 - w / prm[_DAMPING_ONSET])
    _cholesky(A, (prm[_MAX_DAMPING] * shortfall) ** 2 + _EPS_DAMPING, L)
    return w


@kernel
def _null_space_push(q, lower, upper, band, gain):
    """The joint i with the smallest normalized margin and its k_i (rad)."""
    best, i = math.inf, 0
    for j in range(q.shape[0]):
        margin = min(q[j] - lower[j], upper[j] - q[j]) / (upper[j] - lower[j])
        if margin < best:
            best, i = margin, j
    depth = band - best
    if depth <= 0.0:
        return i, 0.0
    span = upper[i] - lower[i]
    return i, gain * depth * (span if q[i] < 0.5 * (lower[i] + upper[i]) else -span)


@kernel
def _reusable(lin, q, prm):
    """Whether the stored linearization ``lin`` may stand for J# at q: it was
    undamped with a margin, w ≥ 2 w₀ (J# varies fast near a singularity,
    and below w₀ it depends on the damping too), and no joint has moved more
    than ``jacobian_reuse_rad`` since it was computed."""
    if not lin[_LIN_W] >= 2.0 * prm[_DAMPING_ONSET]:
        return False
    r = prm[_REUSE_RAD]
    for j in range(q.shape[0]):
        if not -r <= q[j] - lin[j] <= r:
            return False
    return True


@kernel
def _solve(axis, sign, offsets, p_tip, lower, upper, Rd, pd, q, prm, lin, tracked):
    """The Eq. 7 iteration of :func:`solve_arm_ik` on one sample: Rd nine
    entries (R_TH* row-major), pd three (p_TH*, m), all finite, from q
    (seven, rad), which it overwrites with the solution.

    With ``tracked``, ``lin`` (:data:`LINEARIZATION_SIZE`) is the stored
    linearization: the first step reuses its J# (the chord step of the
    module docstring) when :func:`_reusable`, and otherwise forms J# at q and
    stores it there. Every other step, and every step untracked, factors its
    own linearization.

    Returns (status, converged, position error (m), rotation error (rad),
    steps, manipulability, J# stored, linear solves)."""
    n = q.shape[0]
    R, p = np.empty(9), np.empty(3)
    axes, origins = np.empty((n, 3)), np.empty((n, 3))
    J, L = np.empty((6, n)), np.empty((6, 6))
    dx, b, z, unit, dq, column = np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(n), np.empty(n)
    axis_chain_frames(axis, sign, offsets, p_tip, q, R, p, axes, origins)
    pos_err, rot_err = _pose_error(Rd, pd, R, p, dx)
    converged, stored = False, False
    iterations, solves = 0, 0
    w = 0.0
    max_iterations = int(prm[_MAX_ITERATIONS])
    while iterations < max_iterations:
        iterations += 1
        i, k = _null_space_push(q, lower, upper, prm[_NULL_BAND], prm[_NULL_GAIN])
        _task_jacobian(p, axes, origins, J)
        # dθ = k + J#(dx − J k), which equals J# dx + (I − J# J) k; J k is
        # k times J's column i.
        for r in range(6):
            b[r] = dx[r] - k * J[r, i]
        if iterations > 1 or not tracked:
            w = _damped_factor(J, prm, L)
            solves += 1
            _cholesky_solve(L, b, z)
            _transpose_times(J, z, dq)
        else:
            if _reusable(lin, q, prm):
                w = lin[_LIN_W]
            else:
                w = _damped_factor(J, prm, L)
                solves += 1
                for c in range(6):  # J# = Jᵀ (L Lᵀ)⁻¹, column by column
                    unit[:] = 0.0
                    unit[c] = 1.0
                    _cholesky_solve(L, unit, z)
                    _transpose_times(J, z, column)
                    for r in range(n):
                        lin[n + 6 * r + c] = column[r]
                lin[:n] = q
                lin[_LIN_W] = w
                stored = True
            for r in range(n):  # the stored J# (row-major) times b
                t = 0.0
                for c in range(6):
                    t += lin[n + 6 * r + c] * b[c]
                dq[r] = t
        dq[i] += k
        largest = 0.0
        for r in range(n):
            largest = max(largest, abs(dq[r]))
        if not math.isfinite(largest):  # an absurdly distant (finite) target
            break
        scale = prm[_MAX_STEP] / largest if largest > prm[_MAX_STEP] else 1.0
        for r in range(n):
            x = q[r] + scale * dq[r]
            if prm[_CLAMP] != 0.0:
                x = min(max(x, lower[r]), upper[r])
            q[r] = x
        axis_chain_frames(axis, sign, offsets, p_tip, q, R, p, axes, origins)
        pos_err, rot_err = _pose_error(Rd, pd, R, p, dx)
        converged = pos_err < prm[_POSITION_TOL] and rot_err < prm[_ROTATION_TOL]
        if converged:
            break
    if w < prm[_SINGULAR_W]:
        status = 2  # IkStatus.SINGULAR
    elif converged:
        status = 0  # IkStatus.CONVERGED
    else:
        status = 1  # IkStatus.NOT_CONVERGED
    return status, converged, pos_err, rot_err, iterations, w, stored, solves


@kernel
def _solve_many(axis, sign, offsets, p_tip, lower, upper, Rd, pd, q, prm,
                status, converged, pos_err, rot_err, iterations, w):
    """:func:`_solve` untracked on every row of Rd (n, 9), pd (n, 3) and q
    (n, 7, overwritten), into the result arrays; a row with a non-finite
    target keeps its q, with status NON_FINITE_TARGET and infinite errors."""
    lin = np.zeros(LINEARIZATION_SIZE)
    for s in range(q.shape[0]):
        if not (all_finite(Rd[s]) and all_finite(pd[s])):
            status[s], converged[s], iterations[s], w[s] = 3, False, 0, 0.0
            pos_err[s] = rot_err[s] = math.inf
            continue
        st, ok, pe, re, it, ww, _, _ = _solve(axis, sign, offsets, p_tip, lower, upper, Rd[s], pd[s], q[s], prm,
                                              lin, False)
        status[s], converged[s], pos_err[s], rot_err[s], iterations[s], w[s] = st, ok, pe, re, it, ww


def _kernel_model(m: _ArmModel):
    c = m.chain
    return c.axis, c.axis_sign, c.offsets, c.p_tip, m.lower, m.upper


_IK_STATUS = tuple(IkStatus)


def solve_arm_ik(
    side: str,
    R_TH: np.ndarray,
    p_TH: np.ndarray,
    q_start: np.ndarray,
    params: ArmIkParams = ArmIkParams(),
) -> ArmIkSolution:
    """Arm angles that put the hand's tool centre point H at X_TH, by Eq. 7
    iterated from ``q_start``.

    side: ``"l"`` or ``"r"``.
    R_TH: ``(3, 3)`` target orientation of H (``{side}_hand_tcp``) in the
        torso frame T.
    p_TH: ``(3,)`` target position of H in T (m).
    q_start: ``(7,)`` initial joint angles (rad), usually the previous
        solution. Must be finite.

    A non-finite target is not an error: it returns q_start with status
    NON_FINITE_TARGET. For a batch of targets use :func:`solve_arm_ik_batch`;
    for both arms of a control tick, with their emergency commands, use
    :func:`arm_commands_tick`.
    """
    m = _check_side(side)
    R_TH = np.asarray(R_TH, dtype=float)
    p_TH = np.asarray(p_TH, dtype=float)
    q_start = np.asarray(q_start, dtype=float)
    if R_TH.shape != (3, 3) or p_TH.shape != (3,) or q_start.shape != (7,):
        raise ValueError(
            f"expected R_TH (3, 3), p_TH (3,), q_start (7,), got {R_TH.shape}, {p_TH.shape}, "
            f"{q_start.shape} (use solve_arm_ik_batch for batches)"
        )
    if not np.isfinite(q_start).all():
        raise ValueError("q_start must be finite")
    q = q_start.copy()
    if not (np.isfinite(R_TH).all() and np.isfinite(p_TH).all()):
        return ArmIkSolution(q, IkStatus.NON_FINITE_TARGET, False, math.inf, math.inf, 0, False,
                             bool(_at_limit(m, q)), 0.0, side)
    status, converged, pos_err, rot_err, iterations, w, _, _ = _solve(
        *_kernel_model(m), c_array(R_TH.ravel()), c_array(p_TH), q, _parameter_vector(params),
        np.zeros(LINEARIZATION_SIZE), False,
    )
    return ArmIkSolution(q, _IK_STATUS[status], converged, pos_err, rot_err, iterations, status == IkStatus.SINGULAR,
                         bool(_at_limit(m, q)), w, side)


def _at_limit(m: _ArmModel, q: np.ndarray):
    return np.any((q <= m.lower + _AT_LIMIT_TOL) | (q >= m.upper - _AT_LIMIT_TOL), axis=-1)


def solve_arm_ik_batch(
    side: str,
    R_TH: np.ndarray,
    p_TH: np.ndarray,
    q_start: np.ndarray,
    params: ArmIkParams = ArmIkParams(),
) -> ArmIkBatchSolution:
    """:func:`solve_arm_ik` for every sample of a batch, the same compiled
    iteration sample by sample.

    R_TH: ``(..., 3, 3)``, p_TH: ``(..., 3)`` (m), q_start: ``(..., 7)`` (rad);
    the three batch shapes broadcast against each other.
    """
    m = _check_side(side)
    R_TH = np.asarray(R_TH, dtype=float)
    p_TH = np.asarray(p_TH, dtype=float)
    q_start = np.asarray(q_start, dtype=float)
    if R_TH.shape[-2:] != (3, 3) or p_TH.shape[-1:] != (3,) or q_start.shape[-1:] != (7,):
        raise ValueError(
            f"expected R_TH (..., 3, 3), p_TH (..., 3), q_start (..., 7), got {R_TH.shape}, "
            f"{p_TH.shape}, {q_start.shape}"
        )
    try:
        batch = np.broadcast_shapes(R_TH.shape[:-2], p_TH.shape[:-1], q_start.shape[:-1])
    except ValueError:
        raise ValueError(
            f"batch shapes of R_TH {R_TH.shape}, p_TH {p_TH.shape}, q_start {q_start.shape} do not broadcast"
        ) from None
    if not np.isfinite(q_start).all():
        raise ValueError("q_start must be finite")
    Rd = c_array(np.broadcast_to(R_TH, batch + (3, 3)).reshape(-1, 9))
    pd = c_array(np.broadcast_to(p_TH, batch + (3,)).reshape(-1, 3))
    q = np.broadcast_to(q_start, batch + (7,)).reshape(-1, 7).copy()
    n = q.shape[0]
    status = np.empty(n, dtype=np.int64)
    converged = np.empty(n, dtype=bool)
    pos_err, rot_err, w = np.empty(n), np.empty(n), np.empty(n)
    iterations = np.empty(n, dtype=np.int64)
    _solve_many(*_kernel_model(m), Rd, pd, q, _parameter_vector(params), status, converged, pos_err, rot_err,
                iterations, w)
    return ArmIkBatchSolution(
        q=q.reshape(batch + (7,)),
        status=status.reshape(batch),
        converged=converged.reshape(batch),
        position_error=pos_err.reshape(batch),
        rotation_error=rot_err.reshape(batch),
        iterations=iterations.reshape(batch),
        singular=(status == IkStatus.SINGULAR).reshape(batch),
        at_limit=_at_limit(m, q).reshape(batch),
        manipulability=w.reshape(batch),
        side=side,
    )


class EmergencyMode(enum.Enum):
    """What an arm does when its IK fails; chosen per hand by the scenario."""

    RELEASE = "release"  # a hand in the air: stop fixing it, hold the arm
    LIMP = "limp"  # a hand grasping something fixed: cut the arm's power


class ArmStatus(enum.IntEnum):
    """State of one arm's command; an int so that it fits Drake state."""

    OK = 0
    RELEASED = 1
    LIMP = 2


_ARM_STATUS = tuple(ArmStatus)


@dataclasses.dataclass(frozen=True)
class ArmCommand:
    """Desired state for one arm's PD servos.

    q: ``(7,)`` desired joint angles (rad). Pass it as the next tick's q_start.
    v: ``(7,)`` desired joint velocities (rad/s).
    status: the :class:`ArmStatus`.
    engaged: an emergency began on this tick (the previous status was OK),
        so a caller that counts emergencies adds one.
    """

    q: np.ndarray
    v: np.ndarray
    status: ArmStatus
    engaged: bool


def arm_command(
    mode: EmergencyMode,
    solution: ArmIkSolution,
    q_previous_command: np.ndarray,
    q_measured: np.ndarray,
    v_measured: np.ndarray,
    dt: float,
    previous_status: ArmStatus = ArmStatus.OK,
) -> ArmCommand:
    """The arm's PD set-point for this tick, from this tick's IK solution.

    mode: the emergency mode of this hand.
    solution: this tick's :func:`solve_arm_ik`, started from last tick's
        command (``ArmCommand.q``).
    q_previous_command: ``(7,)`` last tick's commanded angles (rad).
    q_measured, v_measured: ``(7,)`` encoder angles (rad) and velocities
        (rad/s) of this arm.
    dt: the control period (s).
    previous_status: last tick's status, to flag the start of an emergency.

    When the solution is OK the command is the solution, with the velocity
    feed-forward (q − q_previous_command) / dt clipped to the joints' velocity
    limits. Otherwise:

    RELEASE: the hand is no longer fixed and the arm holds still: q = the
    previous command, v = 0.

    LIMP: the arm's power is cut. Drake's implicit PD gains cannot change after
    Finalize, so the cut is modelled by making the PD error vanish: q = the
    measured angles, v = the measured velocities. The servo torque
    Kp (q_d − q) + Kd (v_d − v) is then zero up to the lag of the held
    command, one or two 1 ms ticks: a residual viscous torque of about
    Kp · Δt · v (4 N·m·s/rad on the shoulder, Kp = 4000, Δt = 1 ms), and the
    reflected rotor inertia stays, as it does on a real unpowered geared arm.
    Non-finite encoder readings fall back to RELEASE's hold.

    Latching: the emergency holds for as long as the solve fails when started
    from the held posture, and clears on the first tick whose solve succeeds
    (converged, not singular, finite target). This needs no state of its own
    because the caller passes ``ArmCommand.q`` as the next q_start: during
    RELEASE that is the held posture, during LIMP the measured one. A target
    that stays out of reach from there keeps the arm in its emergency, and on
    recovery the command moves by at most n · max_step per joint in one tick,
    for a solve of n steps: :func:`arm_commands_tick` solves with
    ``recovery_iterations`` steps during an emergency.

    Neither branch produces a NaN.
    """
    if not isinstance(mode, EmergencyMode):
        raise ValueError(f"mode must be an EmergencyMode, got {mode!r}")
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, got {dt!r}")
    q_prev = np.asarray(q_previous_command, dtype=float)
    if q_prev.shape != (7,) or not np.isfinite(q_prev).all():
        raise ValueError("q_previous_command must be a finite (7,) array")
    m = _check_side(solution.side)
    q_meas = np.asarray(q_measured, dtype=float)
    v_meas = np.asarray(v_measured, dtype=float)
    if not solution.ok and mode is EmergencyMode.LIMP and (q_meas.shape != (7,) or v_meas.shape != (7,)):
        raise ValueError("q_measured and v_measured must be (7,) arrays")
    q, v, status, engaged = _command(
        mode, m, solution.ok, solution.q.tolist(), q_prev.tolist(), q_meas.ravel().tolist(),
        v_meas.ravel().tolist(), dt, previous_status,
    )
    return ArmCommand(np.array(q), np.array(v), status, engaged)


def _command(mode, m, solve_ok, q_solution, q_prev, q_meas, v_meas, dt, previous_status):
    """The rule of :func:`arm_command` for arguments already checked, on
    sequences of seven floats: (q, v, status, engaged) (:func:`_command_kernel`)."""
    q, v = np.empty(7), np.empty(7)
    status, engaged = _command_kernel(
        mode is EmergencyMode.LIMP, solve_ok, c_array(q_solution), c_array(q_prev), c_array(q_meas), c_array(v_meas),
        m.velocity, dt, int(previous_status), q, v,
    )
    return q.tolist(), v.tolist(), _ARM_STATUS[status], engaged


@kernel
def _command_kernel(limp, solve_ok, q_solution, q_prev, q_meas, v_meas, velocity, dt, previous_status, q, v):
    """The rule of :func:`arm_command` into ``q`` and ``v`` (seven each);
    returns the ArmStatus code and whether an emergency began."""
    if solve_ok:
        for j in range(7):
            q[j] = q_solution[j]
            v[j] = min(max((q_solution[j] - q_prev[j]) / dt, -velocity[j]), velocity[j])
        return 0, False  # ArmStatus.OK
    engaged = previous_status == 0
    measured = all_finite(q_meas) and all_finite(v_meas)
    for j in range(7):
        if limp and measured:
            q[j], v[j] = q_meas[j], v_meas[j]
        else:
            q[j], v[j] = q_prev[j], 0.0
    return (2 if limp else 1), engaged  # ArmStatus.LIMP or RELEASED


@kernel
def _arm_tick(axis, sign, offsets, p_tip, lower, upper, velocity, limp, Rd, pd, q_prev, q_meas, v_meas,
              previous_status, lin, tracked, prm, prm_recovery, dt, q, v):
    """One arm's control tick (:func:`arm_commands_tick`) into ``q`` and
    ``v``: the solve from q_prev (``prm``, or ``prm_recovery`` during an
    emergency), tracking ``lin`` when ``tracked`` (a linearization with an
    entry that is not finite is reset to none first), then the command
    rule. Returns (ArmStatus code, emergency began, IkStatus code, J#
    stored, linear solves)."""
    if tracked and not all_finite(lin):
        lin[:] = 0.0
    finite = all_finite(Rd) and all_finite(pd)
    solution = q_prev.copy()
    ik_status, stored, solves = 3, False, 0  # IkStatus.NON_FINITE_TARGET
    if finite:
        params = prm if previous_status == 0 else prm_recovery
        ik_status, _, _, _, _, _, stored, solves = _solve(axis, sign, offsets, p_tip, lower, upper, Rd, pd, solution,
                                                          params, lin, tracked)
    status, engaged = _command_kernel(limp, ik_status == 0, solution, q_prev, q_meas, v_meas, velocity, dt,
                                      previous_status, q, v)
    return status, engaged, ik_status, stored, solves


# ---------------------------------------------------------------------------
# A control tick: every arm's solve and command in one call
# ---------------------------------------------------------------------------


class ArmRequest(NamedTuple):
    """One arm's inputs to :func:`arm_commands_tick`, as plain floats.

    side: ``"l"`` or ``"r"``. mode: its :class:`EmergencyMode`.
    R_TH: nine floats, the target orientation R_TH* of H in the torso frame
        T, row-major. p_TH: three floats, the target position p_TH* (m), in T.
    q_previous: seven floats, last tick's commanded angles (rad); the solve
        starts from them.
    q_measured, v_measured: seven floats each, this arm's encoder angles
        (rad) and velocities (rad/s).
    previous_status: last tick's :class:`ArmStatus`.
    linearization: the J# this arm's last tick left (:attr:`ArmTick.linearization`,
        :data:`LINEARIZATION_SIZE` floats; all zeros, or any that are not
        finite, for none), which the first step may reuse
        (:attr:`ArmIkParams.jacobian_reuse_rad`). None linearizes at every
        step, exactly as :func:`solve_arm_ik`.
    """

    side: str
    mode: EmergencyMode
    R_TH: Sequence[float]
    p_TH: Sequence[float]
    q_previous: Sequence[float]
    q_measured: Sequence[float]
    v_measured: Sequence[float]
    previous_status: ArmStatus = ArmStatus.OK
    linearization: Sequence[float] | None = None


class ArmTick(NamedTuple):
    """One arm's result of :func:`arm_commands_tick`.

    q, v: seven floats each, the desired angles (rad) and velocities (rad/s),
        as :attr:`ArmCommand.q` and :attr:`ArmCommand.v`.
    status, engaged: as in :class:`ArmCommand`.
    ik_status: the :class:`IkStatus` of this tick's solve.
    linearization: what to pass as the next tick's
        :attr:`ArmRequest.linearization`: a new list when the first step
        formed J# afresh, else the request's own object (its J# reused, or a
        non-finite target); None when the request had none.
    linear_solves: how many times the solve factored J Jᵀ + λ² I (0 when
        the stored J# alone sufficed).
    """

    q: list[float]
    v: list[float]
    status: ArmStatus
    engaged: bool
    ik_status: IkStatus
    linearization: Sequence[float] | None = None
    linear_solves: int = 0


@functools.cache
def _recovery_params(params: ArmIkParams) -> ArmIkParams:
    """``params`` as an emergency tick solves with them."""
    return dataclasses.replace(params, max_iterations=min(params.recovery_iterations, params.max_iterations))


def arm_commands_tick(
    requests: Sequence[ArmRequest], dt: float, params: ArmIkParams = ArmIkParams()
) -> list[ArmTick]:
    """The arms' PD set-points for one control tick.

    For a request without a linearization this is exactly
    ``arm_command(mode, solve_arm_ik(side, R_TH, p_TH, q_previous, params'),
    q_previous, q_measured, v_measured, dt, previous_status)``: the same
    steps, emergency modes and latching, where params' is params itself
    while the previous status is OK and params with ``max_iterations =
    recovery_iterations`` during an emergency
    (:attr:`ArmIkParams.recovery_iterations`). With one, the first step may
    reuse its J# (see the module docstring), and the angles differ from those
    by the chord step's residual, micrometres at the hand. Each arm is one
    call of the compiled :func:`_arm_tick`, the same that the compensator's
    tick runs.
    """
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, got {dt!r}")
    out = []
    for r in requests:
        if not isinstance(r.mode, EmergencyMode):
            raise ValueError(f"mode must be an EmergencyMode, got {r.mode!r}")
        m = _check_side(r.side)
        q_prev = np.array(r.q_previous, dtype=float)
        if q_prev.shape != (7,) or not np.isfinite(q_prev).all():
            raise ValueError("q_previous must be seven finite floats")
        if len(r.q_measured) != 7 or len(r.v_measured) != 7:
            raise ValueError("q_measured and v_measured must be seven floats each")
        Rd, pd = np.array(r.R_TH, dtype=float), np.array(r.p_TH, dtype=float)
        if Rd.shape != (9,) or pd.shape != (3,):
            raise ValueError(f"expected nine rotation and three position entries, got {Rd.size} and {pd.size}")
        tracked = r.linearization is not None
        if tracked and len(r.linearization) != LINEARIZATION_SIZE:
            raise ValueError(f"linearization must be {LINEARIZATION_SIZE} floats, got {len(r.linearization)}")
        lin = np.array(r.linearization, dtype=float) if tracked else np.zeros(LINEARIZATION_SIZE)
        poisoned = tracked and not np.isfinite(lin).all()
        q, v = np.empty(7), np.empty(7)
        status, engaged, ik_status, stored, solves = _arm_tick(
            *_kernel_model(m), m.velocity, r.mode is EmergencyMode.LIMP, Rd, pd, q_prev,
            c_array(r.q_measured), c_array(r.v_measured), int(r.previous_status),
            lin, tracked, _parameter_vector(params), _parameter_vector(_recovery_params(params)), dt, q, v,
        )
        carried = lin.tolist() if stored or poisoned else r.linearization
        out.append(ArmTick(q.tolist(), v.tolist(), _ARM_STATUS[status], engaged, _IK_STATUS[ik_status], carried,
                           solves))
    return out


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    m = _arm_model("l")
    q0 = 0.5 * (m.lower + m.upper)
    R, p = m.chain.forward_one(q0)
    solve_arm_ik_batch("l", R, p, q0)
    request = ArmRequest("l", EmergencyMode.RELEASE, R.ravel().tolist(), p.tolist(), q0.tolist(), q0.tolist(),
                         [0.0] * 7, ArmStatus.OK, _NO_LINEARIZATION)
    arm_commands_tick([request], 1e-3)
