"""The fast generation method of a walking pattern that follows a desired ZMP
(paper Sec. 3; Kagami et al., Humanoids 2000), with the feet and the hands
fixed in world (Fig. 3(b)).

1. Initial trajectory. The feet follow the footprints (:mod:`gait`), the
   torso height and yaw follow the feet, the hands follow their desired world
   trajectory, and the torso's horizontal motion comes from a LIPM: Drake's
   ZmpPlanner (Tedrake et al. 2015) with a small control weight. Legs are
   solved by the closed-form IK, arms by the Eq. 7 IK, so the hands stay put
   whatever the torso does.
2. Iteration. The multibody ZMP (Eq. 1, :mod:`zmp`) of the whole-body
   trajectory is compared with the desired ZMP; Eq. 5, discretized by Eq. 6,
   is solved for the torso shift x^e in O(N) (:mod:`tridiagonal`), for x and
   y; the torso moves by x^e, and the IK is solved again. The loop stops when
   the largest ZMP error, or the largest part of it that a correction can
   remove, is under the tolerance, when that part stops falling, or at the
   iteration limit. The error of every iteration is recorded.

Online use (:func:`generate`). Each new step plan starts a regeneration from
the current reference, at the last reference sample at or before "now". The
initial torso trajectory is the current one plus the change of the LIPM plan:

    x_init(t) = c_new(t) + Rz(ψ_new(t) − ψ_old(t)) (x_old(t) − c_old(t)),

where c_old is the LIPM plan the current reference came from and c_new a
LIPM plan for the new step plan, started from c_old's state now. Near "now"
both plans agree (the step plans differ only two steps ahead, e^{−ωΔt} ≈
0.3 % later), so the initial trajectory already carries the corrections of
the previous generation and its ZMP error is small where it matters. The
corrections keep x^e = 0 at the first two samples (position and velocity of
the torso are unchanged, see :func:`tridiagonal.solve_zmp_correction`) and
bring the torso to rest at the end (the plan ends at rest).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from typing import Protocol

import numpy as np
from pydrake.planning import ZmpPlanner
from pydrake.trajectories import PiecewisePolynomial

from handwalk.kinematics import arm_reach
from handwalk.kinematics.arm_ik import ArmIkParams, solve_arm_ik_batch
from handwalk.kinematics.chain import rpy_matrix
from handwalk.kinematics.leg_ik import solve_leg_ik
from handwalk.kinematics.rotations import rot_z
from handwalk.model import robot, spec
from handwalk.walking import gait, hand_filter
from handwalk.walking.gait import SIDES, GaitParams, StepPlan, Footprint
from handwalk.walking.reference import WalkingReference
from handwalk.walking.tridiagonal import correction_holding_start, solve_zmp_correction
from handwalk.walking.zmp import GRAVITY, whole_body

DT = 0.005  # s, the reference sample period


class GenerationError(RuntimeError):
    """The pattern cannot be generated (a foot or hand out of reach)."""


@dataclasses.dataclass(frozen=True)
class FastMethodParams:
    """Parameters of the fast generation method.

    dt: sample period (s).
    max_iterations: limit of Eq. 5 corrections per generation.
    tolerance: stop when the largest ZMP error, or its largest correctable
        part (see :func:`iterate_zmp`), is below this (m).
    lipm_R: control weight of the ZmpPlanner LIPM initial guess (its
        default 0.1 tracks the ZMP poorly, DESIGN.md).
    lipm_height: CoM height of the LIPM (m); None for the nominal posture's.
    arm_ik: parameters of the Eq. 7 arm IK.
    max_torso_lowering: the most the torso may sink below the gait's height
        to keep the hands within the arms' length (m; see
        :func:`torso_lowering`); 0 never.
    lowering_blend_s: the time over which the torso moves to a new lowering
        (s), from its current height and vertical velocity.
    """

    dt: float = DT
    max_iterations: int = 5
    tolerance: float = 1e-3
    lipm_R: float = 1e-4
    lipm_height: float | None = None
    arm_ik: ArmIkParams = ArmIkParams(max_iterations=30, position_tolerance=2e-6, rotation_tolerance=2e-5)
    max_torso_lowering: float = 0.05
    lowering_blend_s: float = 0.8

    def __post_init__(self):
        if not self.dt > 0.0:
            raise ValueError(f"dt must be positive, got {self.dt}")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 0):
            raise ValueError(f"max_iterations must be an int >= 0, got {self.max_iterations!r}")
        if not self.tolerance > 0.0:
            raise ValueError(f"tolerance must be positive, got {self.tolerance}")
        if not self.lipm_R > 0.0:
            raise ValueError(f"lipm_R must be positive, got {self.lipm_R}")
        if not 0.0 <= self.max_torso_lowering <= 0.2:
            raise ValueError(f"max_torso_lowering must be in [0, 0.2] m, got {self.max_torso_lowering}")
        if not self.lowering_blend_s > 0.0:
            raise ValueError(f"lowering_blend_s must be positive, got {self.lowering_blend_s}")


# ---------------------------------------------------------------------------
# Hand trajectories
# ---------------------------------------------------------------------------


class HandTrajectory(Protocol):
    """Desired world poses of both hand TCPs over time."""

    def poses(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """R_WH ``(2, N, 3, 3)`` and p_WH ``(2, N, 3)`` (m) at times ``t (N,)``,
        l then r."""


@dataclasses.dataclass(frozen=True)
class ConstantHands:
    """Hands held at fixed world poses (the prediction when only the current
    command is known). R_WH ``(2, 3, 3)``, p_WH ``(2, 3)`` m, l then r."""

    R_WH: np.ndarray
    p_WH: np.ndarray

    def __post_init__(self):
        R = np.asarray(self.R_WH, dtype=float)
        p = np.asarray(self.p_WH, dtype=float)
        if R.shape != (2, 3, 3) or p.shape != (2, 3):
            raise ValueError(f"expected R_WH (2, 3, 3) and p_WH (2, 3), got {R.shape}, {p.shape}")
        if not (np.isfinite(R).all() and np.isfinite(p).all()):
            raise ValueError("hand poses must be finite")
        object.__setattr__(self, "R_WH", R)
        object.__setattr__(self, "p_WH", p)

    def poses(self, t):
        n = np.shape(t)[0]
        return (np.broadcast_to(self.R_WH[:, None], (2, n, 3, 3)), np.broadcast_to(self.p_WH[:, None], (2, n, 3)))


@dataclasses.dataclass(frozen=True)
class ExtrapolatedHands:
    """The paper's hand prediction (Sec. 6): the current command carried on
    at its current linear velocity over the next ``horizon`` seconds (one
    step), then held. R_WH ``(2, 3, 3)``, p_WH ``(2, 3)`` m at time t0 (s),
    v_WH ``(2, 3)`` m/s; orientations are held.

    The command the controllers hold the hands at comes through the jump
    filter (:mod:`hand_filter`). While it spreads a jump, its output still
    owes the command a deficit d ``(2, 3)`` (m) with rate ḋ ``(2, 3)`` (m/s),
    which decays as d̈ = −2ω ḋ − ω² d (ω = ``omega``, rad/s): the
    prediction adds what the filter will yet pass, d(0) − d(τ), so that a
    hand commanded at t = 0 to a far point is planned there, not where the
    filter has it on the first tick. v_WH is then the command's velocity
    (the output's plus ḋ)."""

    R_WH: np.ndarray
    p_WH: np.ndarray
    v_WH: np.ndarray
    t0: float
    horizon: float
    deficit: np.ndarray | None = None
    deficit_rate: np.ndarray | None = None
    omega: float = 0.0

    def poses(self, t):
        t = np.asarray(t, dtype=float)
        ahead = np.clip(t - self.t0, 0.0, self.horizon)[None, :, None]
        p = np.asarray(self.p_WH)[:, None, :] + np.asarray(self.v_WH)[:, None, :] * ahead
        if self.deficit is not None and np.any(self.deficit):
            d0 = np.asarray(self.deficit, dtype=float).ravel().tolist()
            r0 = np.asarray(self.deficit_rate, dtype=float).ravel().tolist()
            later = [hand_filter.decay(d0, r0, self.omega, tau)[0] for tau in np.maximum(t - self.t0, 0.0).tolist()]
            p = p + (np.asarray(d0)[None, :] - np.asarray(later)).reshape(t.shape[0], 2, 3).transpose(1, 0, 2)
        return np.broadcast_to(np.asarray(self.R_WH)[:, None], (2, t.shape[0], 3, 3)), p


def prediction_horizon(plan: StepPlan, t_now: float) -> float:
    """How far ahead (s) to carry the hands at their current velocity for
    ``plan``: until the plan's last touchdown, and at least one step.

    The paper extrapolates over the next step (Sec. 6) and then holds the
    hands. When the hands move with the body (carried along a walk), a plan
    whose torso walks two or three steps on while the predicted hands stop
    after one stretches the arms behind the torso and out of reach in the
    later part of the window, and the ZMP plan then carries the arms' mass in
    the wrong place. Carrying the hands on until the plan stops keeps them
    with the torso; for a fixed hand (zero velocity) the two agree.
    """
    return max(plan.params.period, plan.t_last_touchdown - float(t_now))


@dataclasses.dataclass(frozen=True)
class HandsOnWalkingFrame:
    """Hands held at a fixed offset from the walking frame B of a walk
    (:func:`gait.walking_frame`): X_WH(t) = X_WB(t) X_BH. B sits on the ground
    (z = 0) with its x axis along the walking direction.

    walk: the StepPlan of the whole walk. R_BH ``(2, 3, 3)``, p_BH ``(2, 3)`` m.
    """

    walk: StepPlan
    R_BH: np.ndarray
    p_BH: np.ndarray

    def poses(self, t):
        t = np.asarray(t, dtype=float)
        p_B, yaw = gait.walking_frame(self.walk, t)
        c, s = np.cos(yaw), np.sin(yaw)
        Rz = np.zeros(t.shape + (3, 3))
        Rz[..., 0, 0], Rz[..., 0, 1], Rz[..., 1, 0], Rz[..., 1, 1], Rz[..., 2, 2] = c, -s, s, c, 1.0
        R = np.einsum("nij,sjk->snik", Rz, np.asarray(self.R_BH))
        p = np.einsum("nij,sj->sni", Rz, np.asarray(self.p_BH))
        p[..., 0] += p_B[:, 0]
        p[..., 1] += p_B[:, 1]
        return R, p


# ---------------------------------------------------------------------------
# Whole-body IK over a trajectory
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Targets:
    """What the whole-body IK must realize on every sample.

    p_WF ``(2, N, 3)`` m, yaw_F ``(2, N)`` rad: soles. R_WH ``(2, N, 3, 3)``,
    p_WH ``(2, N, 3)`` m: hand TCPs. z_T ``(N,)`` m, yaw_T ``(N,)`` rad: the
    torso's height and heading (its horizontal position is the unknown).
    """

    p_WF: np.ndarray
    yaw_F: np.ndarray
    R_WH: np.ndarray
    p_WH: np.ndarray
    z_T: np.ndarray
    yaw_T: np.ndarray


def targets_for(plan: StepPlan, hands: HandTrajectory, t: np.ndarray) -> Targets:
    """The feet, hands and torso height/yaw of ``plan`` at times ``t``."""
    feet = [gait.foot_trajectory(plan, s, t) for s in SIDES]
    z_T, yaw_T = gait.torso_height_yaw(plan, t)
    R_WH, p_WH = hands.poses(t)
    return Targets(
        p_WF=np.stack([f[0] for f in feet]),
        yaw_F=np.stack([f[1] for f in feet]),
        R_WH=np.asarray(R_WH, dtype=float),
        p_WH=np.asarray(p_WH, dtype=float),
        z_T=z_T,
        yaw_T=yaw_T,
    )


def solve_whole_body(
    p_WT: np.ndarray, targets: Targets, q_start: np.ndarray, arm_params: ArmIkParams
) -> tuple[np.ndarray, dict]:
    """Joint angles ``(N, 30)`` that put the feet and hands on their targets
    for the torso positions ``p_WT (N, 3)`` (m; the torso is upright at
    yaw_T). Legs by closed-form IK, arms by Eq. 7 from ``q_start (N, 30)``;
    neck and grippers keep their q_start values.

    Raises GenerationError when a foot is out of reach; returns with the
    second value holding the arm IK status (``arm_ok (2, N)``,
    ``hand_error (2, N)`` m).
    """
    q = np.array(q_start, dtype=float, copy=True)
    _solve_legs(p_WT, targets, q)
    arms = _solve_arms(p_WT, targets, q, arm_params)
    info = {"arm_ok": np.array([a.ok for a in arms]), "hand_error": np.array([a.position_error for a in arms])}
    return q, info


def torso_lowering(targets: Targets, p_WT: np.ndarray, max_lowering: float, n_next: int) -> float:
    """How far the torso must sink below the positions ``p_WT (N, 3)`` (m;
    upright at yaw_T) for every predicted hand of ``targets`` to lie within
    its arm's length, capped at ``max_lowering`` (m).

    The paper lets the hands decide the torso's motion. With the feet fixed,
    the one free direction that brings a low, far hand closer to the
    shoulder without moving the ZMP is down: a hand held ahead, outward and
    low, with the walking sway carrying the torso away from it, straightens
    the elbow (:data:`arm_reach.WRIST_REACH_M`), and a few centimetres of
    knee bend give it back. The largest lowering any sample needs
    (:func:`arm_reach.lowering_into_reach`) holds for the whole plan, so the
    torso's height changes only at the step rate of the plans.

    Only the samples up to ``n_next`` count: the next step, over which the
    paper trusts its hand prediction (Sec. 6). Later, a still prediction of
    hands that will move with the body falls behind the walking torso and
    through every depth of reach on its way out; the later plans see where
    the hands really go."""
    R_WT = rot_z(targets.yaw_T[:n_next])
    need = 0.0
    for k, s in enumerate(SIDES):
        p_TH = np.einsum("nji,nj->ni", R_WT, targets.p_WH[k, :n_next] - p_WT[:n_next])
        R_TH = np.einsum("nji,njk->nik", R_WT, targets.R_WH[k, :n_next])
        d_SW = arm_reach.wrist_centre_T(R_TH, p_TH) - arm_reach.shoulder_centre_T(s)
        need = max(need, float(arm_reach.lowering_into_reach(d_SW).max()))
    return min(need, max_lowering)


def lowered_heights(t: np.ndarray, z_T: np.ndarray, z_now: float, zd_now: float, lowering: float,
                    blend_s: float) -> np.ndarray:
    """Torso heights ``(N,)`` (m) at times ``t (N,)`` from the gait's
    heights ``z_T (N,)``: the offset from them moves from its current value
    (``z_now − z_T[0]``, rate ``zd_now`` less the gait's) to −``lowering``
    along a cubic Hermite over ``blend_s`` (s), then stays; position and
    velocity are continuous with the current torso."""
    dt = t[1] - t[0]
    start = z_now - z_T[0]
    rate = zd_now - (z_T[1] - z_T[0]) / dt
    if start == 0.0 and rate == 0.0 and lowering == 0.0:
        return z_T
    knots = np.array([t[0], t[0] + blend_s])
    offset, _ = _hermite(knots, np.array([[start], [-lowering]]), np.array([[rate], [0.0]]),
                         np.minimum(t, knots[1]))
    return z_T + offset[:, 0]


def hands_within_reach(targets: Targets, p_WT: np.ndarray) -> tuple[Targets, int]:
    """``targets`` with each predicted hand pose moved into its arm's reach
    about the torso positions ``p_WT (N, 3)`` (m; the torso upright at
    yaw_T): the point into the reach ellipsoid
    (:func:`arm_reach.clamp_to_reach`), the orientation to within
    :data:`arm_reach.REACH_ANGLE_RAD` of the nominal one
    (:func:`arm_reach.clamp_rotation`); and the number of hand samples
    moved.

    The prediction carries the hands on at their current velocity and then
    holds them (Sec. 6), while the plan's torso walks on for several steps;
    a hand held still in world (the walk has not reached the hands yet, or
    the command stopped) falls behind the planned torso. Where the arm
    cannot go, its mass will not be either: the ZMP plan carries the arm at
    the edge of its reach, where the compensator's IK will hold it. A hand
    held in world while the planned body turns likewise turns, in the torso
    frame, past what the wrist reaches."""
    R_WT = rot_z(targets.yaw_T)
    p_WH = np.array(targets.p_WH, copy=True)
    R_WH = np.array(targets.R_WH, copy=True)
    moved = np.zeros(p_WH.shape[:2], dtype=bool)
    for k, s in enumerate(SIDES):
        p_TH = np.einsum("nji,nj->ni", R_WT, p_WH[k] - p_WT)
        p_TH, outside = arm_reach.clamp_to_reach(p_TH, arm_reach.nominal_reach_centre_T(s))
        if outside.any():
            p_WH[k] = p_WT + np.einsum("nij,nj->ni", R_WT, p_TH)
            moved[k] |= outside
        R_TH = np.einsum("nji,njk->nik", R_WT, R_WH[k])
        R_TH, turned = arm_reach.clamp_rotation(R_TH, arm_reach.nominal_hand_rotation_T(s))
        if turned.any():
            R_WH[k] = np.einsum("nij,njk->nik", R_WT, R_TH)
            moved[k] |= turned
    if not moved.any():
        return targets, 0
    return dataclasses.replace(targets, p_WH=p_WH, R_WH=R_WH), int(moved.sum())


# ---------------------------------------------------------------------------
# LIPM initial guess
# ---------------------------------------------------------------------------


@functools.cache
def nominal_com_height() -> float:
    """CoM height of the nominal standing posture above the soles (m)."""
    X = robot.nominal_torso_pose()
    R = X.rotation().matrix()[None]
    p = X.translation()[None]
    wb = whole_body()
    Rb, pb = wb.link_poses(R, p, robot.nominal_joint_angles()[None])
    c = p_com(wb, Rb, pb)
    return float(c[0, 2])


def lipm_height(gait_params: GaitParams) -> float:
    """LIPM height for a gait (m): the nominal posture's CoM height above
    the torso, added to the gait's torso height."""
    return gait_params.torso_height + nominal_com_height() - robot.NOMINAL_TORSO_HEIGHT


def p_com(wb, R, p) -> np.ndarray:
    """Whole-body CoM ``(N, 3)`` from body poses (time last)."""
    s = wb._com
    c = p + R[:, :, 0] * s[:, 0, None, None] + R[:, :, 1] * s[:, 1, None, None] + R[:, :, 2] * s[:, 2, None, None]
    return (np.tensordot(wb.mass, c, axes=(0, 0)) / wb.total_mass).T


def _hermite(tk: np.ndarray, x: np.ndarray, v: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite interpolation of samples x ``(K, d)`` with derivatives
    v ``(K, d)`` at knots tk ``(K,)``, evaluated at t ``(N,)``: value and
    derivative ``(N, d)``."""
    i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, max(tk.size - 2, 0))
    if tk.size < 2:
        return np.broadcast_to(x[0], (t.size, x.shape[1])).copy(), np.broadcast_to(v[0], (t.size, x.shape[1])).copy()
    h = (tk[i + 1] - tk[i])[:, None]
    s = ((t - tk[i])[:, None]) / h
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    val = h00 * x[i] + h10 * h * v[i] + h01 * x[i + 1] + h11 * h * v[i + 1]
    d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
    der = (d00 * x[i] + d01 * x[i + 1]) / h + d10 * v[i] + d11 * v[i + 1]
    return val, der


def lipm_zmp_planner(
    t: np.ndarray, knot_t: np.ndarray, knot_p: np.ndarray, x0: np.ndarray, height: float, R: float
) -> tuple[np.ndarray, np.ndarray]:
    """LIPM CoM trajectory from Drake's ZmpPlanner.

    t ``(N,)`` s: evaluation times, from the first knot on. knot_t ``(K,)``,
    knot_p ``(K, 2)``: the piecewise-linear desired ZMP (m). x0: ``(4,)`` the
    initial CoM state (x, y, ẋ, ẏ) at knot_t[0]. height: CoM height (m).
    Returns c ``(N, 2)`` (m) and ċ ``(N, 2)`` (m/s).
    """
    kt = np.array(knot_t, dtype=float)
    # ZmpPlanner needs strictly increasing breaks.
    for i in range(1, kt.size):
        if kt[i] <= kt[i - 1]:
            kt[i] = kt[i - 1] + 1e-6
    zmp_d = PiecewisePolynomial.FirstOrderHold(kt, np.asarray(knot_p, dtype=float).T)
    planner = ZmpPlanner()
    planner.Plan(zmp_d, np.asarray(x0, dtype=float), height, GRAVITY, np.eye(2), R * np.eye(2))
    # Each evaluation of Drake's trajectories is a call into C++, so evaluate
    # every 4th sample and fill in by cubic Hermite interpolation (the CoM is
    # C² for a piecewise-linear ZMP; the error is below 0.1 µm).
    tt = np.clip(t, kt[0], kt[-1])
    coarse = np.unique(np.concatenate([tt[::4], tt[-1:]]))
    cc = planner.get_nominal_com().vector_values(coarse).T
    cdc = planner.get_nominal_comd().vector_values(coarse).T
    c, cd = _hermite(coarse, cc, cdc, tt)
    return c, cd


# ---------------------------------------------------------------------------
# Generation
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class GenerationReport:
    """What one generation did.

    zmp_error_max, zmp_error_rms: per iteration, starting with the initial
        trajectory (index 0), the largest and RMS distance between the
        multibody and the desired ZMP over the window (m).
    zmp_error_correctable_max: per iteration, the largest distance left
        after removing the start mode, which no correction can change in
        Eq. 5's linear model (m; see :func:`iterate_zmp`; on the multibody
        model the start mode drifts by about a millimetre over the passes).
    best_iteration: the iteration whose trajectory was returned.
    iterations: Eq. 5 corrections computed (the returned trajectory carries
        ``best_iteration`` of them).
    wall_time_s: wall-clock time of the generation (s).
    num_samples: samples in the window.
    hand_error_max: largest hand TCP position error of the arm IK (m).
    arm_ik_ok: every arm IK sample converged.
    hands_clamped: hand samples whose prediction lay beyond the arm's reach
        about the initial torso trajectory and was moved onto its edge
        (:func:`hands_within_reach`).
    torso_lowering: how far the plan sinks the torso below the gait's
        height at the window's end to keep the hands within the arms'
        length (m; :func:`torso_lowering`).
    """

    zmp_error_max: tuple[float, ...]
    zmp_error_rms: tuple[float, ...]
    zmp_error_correctable_max: tuple[float, ...]
    best_iteration: int
    iterations: int
    wall_time_s: float
    num_samples: int
    hand_error_max: float
    arm_ik_ok: bool
    hands_clamped: int = 0
    torso_lowering: float = 0.0


def _velocities(x: np.ndarray, dt: float, v0: np.ndarray) -> np.ndarray:
    """Central differences along axis 0, the given first value, and a
    backward difference at the end."""
    v = np.empty_like(x)
    v[1:-1] = (x[2:] - x[:-2]) / (2.0 * dt)
    v[0] = v0
    v[-1] = (x[-1] - x[-2]) / dt
    return v


def _zmp_errors(e: np.ndarray) -> tuple[float, float]:
    """Largest and RMS ZMP error distance (m) over the samples that have a
    three-point stencil (the two ends have none)."""
    e = e[1:-1]
    d = np.sqrt((e * e).sum(axis=1))
    return float(d.max()), float(np.sqrt((d * d).mean()))


class HandOnBodies:
    """One hand's tool centre point from the body poses that the ZMP pass
    has already computed (time last)."""

    def __init__(self, side: str, wb=None):
        wb = wb or whole_body()
        frame = spec.FRAME_BY_NAME[f"{side}_hand_tcp"]
        b, R_BL, p_BL = wb.body_of_link(frame.link)
        self.tip = b
        self.p_BH = p_BL + R_BL @ np.asarray(frame.p_LF)
        self.R_BH = R_BL @ rpy_matrix(frame.rpy_LF)

    def pose(self, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hand TCP pose from body poses (time last): R_WH ``(3, 3, N)``,
        p_WH ``(3, N)``."""
        Rb = R[self.tip]
        p_H = p[self.tip] + np.einsum("ijn,j->in", Rb, self.p_BH)
        R_H = np.einsum("ijn,jk->ikn", Rb, self.R_BH)
        return R_H, p_H


@functools.cache
def _hands_on_bodies() -> tuple[HandOnBodies, HandOnBodies]:
    return HandOnBodies("l"), HandOnBodies("r")


@functools.cache
def _correction_step(arm_params: ArmIkParams) -> ArmIkParams:
    """The arm IK for a correction's step: one iteration, undamped, without
    the null-space push and not clamped to the joint limits. In a correction
    the torso moves by x^e (mm) while the hands must stay put; the step that
    undoes the shift must be exact, or the arms' residual motion feeds the
    next ZMP pass. The push and the damping matter for the initial solve's
    limit avoidance and singularity. A clamp would leave a hand that the
    initial solve put at the edge of reach (a still hand behind a walking
    torso) off its target in the ZMP model, which then misses the desired
    ZMP by centimetres; the arm commands themselves come from the
    compensator's clamped IK."""
    return dataclasses.replace(arm_params, max_iterations=1, null_space_gain=0.0, max_damping=0.0, clamp_to_limits=False)


def _solve_arms(p_WT: np.ndarray, targets: Targets, q: np.ndarray, arm_params: ArmIkParams) -> list:
    """Eq. 7 for each arm into ``q`` (in place), towards its hand target
    from the torso at ``p_WT`` (upright at yaw_T), from the arm angles in
    ``q``; returns each arm's batch solution (left, right)."""
    R_WT = rot_z(targets.yaw_T)
    arms = []
    for k, s in enumerate(SIDES):
        p_TH = np.einsum("nji,nj->ni", R_WT, targets.p_WH[k] - p_WT)
        R_TH = np.einsum("nji,njk->nik", R_WT, targets.R_WH[k])
        arm = solve_arm_ik_batch(s, R_TH, p_TH, q[:, robot.ARM[s]], arm_params)
        q[:, robot.ARM[s]] = arm.q
        arms.append(arm)
    return arms


def _arms_step(p_WT: np.ndarray, targets: Targets, q: np.ndarray, arm_params: ArmIkParams) -> None:
    """One Eq. 7 step of each arm (the arm IK kernel, :func:`_correction_step`)
    into ``q`` (in place), towards its hand target from the torso at ``p_WT``."""
    _solve_arms(p_WT, targets, q, _correction_step(arm_params))


def _solve_legs(p_WT: np.ndarray, targets: Targets, q: np.ndarray) -> None:
    """Closed-form leg IK into ``q`` (in place) for the torso at p_WT."""
    R_WT = rot_z(targets.yaw_T)
    for k, s in enumerate(SIDES):
        p_TF = np.einsum("nji,nj->ni", R_WT, targets.p_WF[k] - p_WT)
        leg = solve_leg_ik(s, rot_z(targets.yaw_F[k] - targets.yaw_T), p_TF)
        if not leg.reachable.all():
            bad = int(np.flatnonzero(~leg.reachable)[0])
            raise GenerationError(f"{s} foot out of reach at sample {bad} (p_TF = {np.round(p_TF[bad], 3)})")
        q[:, robot.LEG[s]] = leg.q


def iterate_zmp(
    p_WT: np.ndarray,
    q: np.ndarray,
    targets: Targets,
    p_des: np.ndarray,
    params: FastMethodParams,
    hold_initial_velocity: bool,
    max_iterations: int | None = None,
):
    """The Sec. 3 loop from an initial whole-body trajectory (not modified).

    Each pass computes the multibody ZMP; unless done, it solves Eq. 5/6 for
    x^e, shifts the torso, re-solves the legs in closed form and takes an
    Eq. 7 step on each arm (:func:`_arms_step`).

    With ``hold_initial_velocity`` (online regeneration) part of the error
    cannot be corrected: the start mode (:func:`tridiagonal.start_mode`), the
    ZMP excursion that the torso's current state needs to enter the new plan,
    decaying like e^{−t/√a} (√a ≈ 0.27 s) from the window start. It can be
    centimetres when the first weight shift comes soon after the start, and
    no correction removes it, so it would dominate the largest error and
    hide the progress on the rest of the window. Progress is judged on the
    correctable error, the error minus its start mode (the whole error when
    the start is free). The loop ends when the largest error is under
    ``params.tolerance``, when the largest correctable error is under it too
    (what is left is the start mode), when the largest correctable error
    fails to fall by 10 %, or after ``max_iterations`` corrections; the pass
    with the smallest correctable error is returned.

    Returns ``(p_WT, q, zmp_result, errors_max, errors_rms,
    errors_correctable, best, hand_error)``: the per-pass largest and RMS
    errors and largest correctable errors in metres (index 0 = initial
    trajectory), the index of the returned pass, and the largest hand TCP
    position error (m) of the returned trajectory.
    """
    wb = whole_body()
    hands = _hands_on_bodies()
    dt = params.dt
    R_WT = rot_z(targets.yaw_T)
    n_max = params.max_iterations if max_iterations is None else max_iterations
    errs_max, errs_rms, errs_fix = [], [], []
    p_WT = p_WT.copy()
    q = q.copy()
    best = None
    while True:
        Rb, pb = wb.link_poses(R_WT, p_WT, q)
        res = wb.zmp(Rb, pb, dt)
        e = p_des - res.p_zmp
        emax, erms = _zmp_errors(e)
        if hold_initial_velocity:
            # The correction, and the start mode it cannot remove, from one solve.
            xe, mode = correction_holding_start(res.eq5_coefficient, e, dt, rest_at_end=True)
            efix = _zmp_errors(e - mode)[0]
        else:
            xe, efix = None, emax  # solved below, if a correction is due
        errs_max.append(emax)
        errs_rms.append(erms)
        errs_fix.append(efix)
        if best is None or efix < best[0]:
            best = (efix, len(errs_fix) - 1, p_WT.copy(), q.copy(), res, Rb, pb)
        if emax < params.tolerance or efix < params.tolerance or len(errs_max) > n_max:
            break
        # Stop when a correction no longer removes what it can.
        if len(errs_fix) >= 2 and efix > 0.9 * errs_fix[-2]:
            break
        if xe is None:
            xe = solve_zmp_correction(res.eq5_coefficient, e, dt, rest_at_end=True)
        p_WT[:, :2] += xe
        _arms_step(p_WT, targets, q, params.arm_ik)
        _solve_legs(p_WT, targets, q)
    _, k_best, p_WT, q, res, Rb, pb = best
    hand_error = 0.0
    for k in range(2):
        _, p_H = hands[k].pose(Rb, pb)
        hand_error = max(hand_error, float(np.abs(p_H.T - targets.p_WH[k]).max()))
    return p_WT, q, res, errs_max, errs_rms, errs_fix, k_best, hand_error


def _offset_sources(
    plan: StepPlan, previous: WalkingReference, t: np.ndarray
) -> list[tuple[np.ndarray, bool, np.ndarray]]:
    """Where in ``previous`` to take the torso-minus-LIPM offset (the
    multibody correction) for each new sample time, as a list of
    ``(index (N,), mirror, weight (N,))`` whose weights sum to one.

    When the new plan ends n steps later than the previous one (n = 1 in
    steady walking), it is the previous plan shifted by n steps: the same
    steps ahead, the same final stop. So the offset at time t is taken from
    t − n·period, mirrored left-right when the last steps are by different
    feet, and rotated with the heading (see :func:`torso_from_lipm`). Over
    the first step the guess blends from the previous offset at the same
    time (exact continuity at the start) to the shifted one.
    """
    def index(times):
        return np.clip(np.round((times - previous.t0) / previous.dt).astype(int), 0, previous.num_samples - 1)

    same = index(t)
    old_plan = previous.plan
    if not isinstance(old_plan, StepPlan) or not old_plan.steps or not plan.steps:
        return [(same, False, np.ones(t.shape))]
    shift = plan.t_last_touchdown - old_plan.t_last_touchdown
    if shift <= 0.5 * previous.dt:
        return [(same, False, np.ones(t.shape))]
    n = round(shift / plan.params.period)
    mirror = n % 2 == 1 and plan.steps[-1].side != old_plan.steps[-1].side
    T = plan.params.period
    w = gait.smoothstep((t - (t[0] + 0.25 * T)) / (0.75 * T))
    return [(same, False, 1.0 - w), (index(t - shift), mirror, w)]


def torso_from_lipm(
    c: np.ndarray, yaw_T: np.ndarray, x_old: np.ndarray, c_old: np.ndarray, yaw_old: np.ndarray, mirror: bool = False
) -> np.ndarray:
    """Initial torso horizontal positions ``(N, 2)``: the new LIPM plan ``c``
    plus the old torso-minus-LIPM offset ``x_old − c_old``, carried from the
    old heading ``yaw_old`` to the new one ``yaw_T`` (and mirrored left-right
    in the torso frame if ``mirror``)."""
    d = x_old - c_old
    # Offset in the old torso frame.
    co, so = np.cos(yaw_old), np.sin(yaw_old)
    fx, fy = co * d[:, 0] + so * d[:, 1], -so * d[:, 0] + co * d[:, 1]
    if mirror:
        fy = -fy
    cn, sn = np.cos(yaw_T), np.sin(yaw_T)
    return c + np.column_stack([cn * fx - sn * fy, sn * fx + cn * fy])


def generate(
    plan: StepPlan,
    hands: HandTrajectory,
    previous: WalkingReference,
    t_now: float | None = None,
    params: FastMethodParams = FastMethodParams(),
) -> tuple[WalkingReference, GenerationReport]:
    """Generate the reference for ``plan``, continuing ``previous``.

    plan: the new step plan; its ``t_start`` must not be before the window
        start, and its feet must match the previous reference's there.
    hands: desired hand trajectory (world) over the window.
    previous: the current reference (:func:`standing_reference` at start-up).
    t_now: when the plan arrived (s); the window starts at the last sample
        of ``previous`` at or before it, or at the one before that if the
        plan starts between the two. Default: ``plan.t_start``.
    params: method parameters; ``params.dt`` must equal ``previous.dt``.

    The new reference runs from the window start to ``plan.t_end`` and is
    continuous with ``previous`` in torso position and velocity there.
    """
    wall0 = time.perf_counter()
    if abs(previous.dt - params.dt) > 1e-12:
        raise ValueError(f"previous reference is sampled at {previous.dt} s, the method at {params.dt} s")
    dt = params.dt
    t_now = plan.t_start if t_now is None else float(t_now)
    k0 = previous.index_at(t_now)
    if k0 > 0 and previous.t0 + (k0 - 1) * dt - 1e-9 < plan.t_start < previous.t0 + k0 * dt - 1e-9:
        # A plan made a tick before it arrives (by a system that updates
        # its state in the tick the generator reads it) can start just
        # before the sample at or before now: the window starts at the one
        # before.
        k0 -= 1
    t_s = previous.t0 + k0 * dt
    if plan.t_start < t_s - 1e-9:
        raise ValueError(f"the plan starts at {plan.t_start} s, before the window start {t_s} s")
    N = int(math.ceil((plan.t_end - t_s) / dt - 1e-9)) + 1
    N = max(N, 4)
    t = t_s + dt * np.arange(N)

    p_zmp_start = previous.p_zmp_desired[k0]
    knot_t, knot_p = gait.zmp_knots(plan, p_zmp_start)
    if knot_t[0] > t_s:
        knot_t = np.concatenate([[t_s], knot_t])
        knot_p = np.vstack([p_zmp_start, knot_p])
    p_des = np.column_stack([np.interp(t, knot_t, knot_p[:, 0]), np.interp(t, knot_t, knot_p[:, 1])])
    targets = targets_for(plan, hands, t)

    # Initial trajectory: LIPM from the previous LIPM state, plus the old offset.
    height = params.lipm_height or lipm_height(plan.params)
    x0 = np.concatenate([previous.com_lipm[k0], previous.comd_lipm[k0]])
    c, cd = lipm_zmp_planner(t, knot_t, knot_p, x0, height, params.lipm_R)
    xy = c.copy()
    q0 = np.zeros((N, robot.NUM_JOINTS))
    for src, mirror, w in _offset_sources(plan, previous, t):
        off = torso_from_lipm(c, targets.yaw_T, previous.p_WT[src, :2], previous.com_lipm[src], previous.yaw_T[src], mirror)
        xy += w[:, None] * (off - c)
        # Warm start of the arm IK from the same samples (arms swapped and
        # mirrored where the offset is).
        qs = previous.q[src]
        if mirror:
            qs = qs.copy()
            qs[:, robot.ARM["l"]] = robot.mirror_arm(previous.q[src][:, robot.ARM["r"]])
            qs[:, robot.ARM["r"]] = robot.mirror_arm(previous.q[src][:, robot.ARM["l"]])
        q0 += w[:, None] * qs
    p_WT = np.column_stack([xy, targets.z_T])
    t_next = plan.steps[0].t_touchdown if plan.steps else plan.t_end
    lowering = torso_lowering(targets, p_WT, params.max_torso_lowering, int(np.searchsorted(t, t_next, side="right")))
    targets = dataclasses.replace(targets, z_T=lowered_heights(
        t, targets.z_T, previous.p_WT[k0, 2], previous.v_WT[k0, 2], lowering, params.lowering_blend_s))
    p_WT[:, 2] = targets.z_T
    targets, hands_clamped = hands_within_reach(targets, p_WT)
    q, info = solve_whole_body(p_WT, targets, q0, params.arm_ik)

    p_WT, q, res, errs_max, errs_rms, errs_fix, best, hand_error = iterate_zmp(
        p_WT, q, targets, p_des, params, hold_initial_velocity=True
    )
    # The arm IK's null-space term moves the redundant arms by a few µrad at
    # every solve; fade that difference out over 0.2 s so that the joint
    # angles too start exactly where the previous reference is. The
    # difference is self-motion, which leaves the hands where they are.
    fade = 1.0 - gait.smoothstep((t - t_s) / 0.2)
    for s in SIDES:
        cols = robot.ARM[s]
        q[:, cols] += fade[:, None] * (previous.q[k0, cols] - q[0, cols])
    ref = WalkingReference(
        t0=t_s,
        dt=dt,
        p_WT=p_WT,
        v_WT=_velocities(p_WT, dt, previous.v_WT[k0]),
        yaw_T=targets.yaw_T,
        p_WF=targets.p_WF,
        yaw_F=targets.yaw_F,
        p_WH=targets.p_WH,
        R_WH=targets.R_WH,
        q=q,
        v=_velocities(q, dt, previous.v[k0]),
        p_zmp_desired=p_des,
        p_zmp=res.p_zmp,
        com_lipm=c,
        comd_lipm=cd,
        **_phases(plan),
        plan=plan,
    )
    report = GenerationReport(
        zmp_error_max=tuple(errs_max),
        zmp_error_rms=tuple(errs_rms),
        zmp_error_correctable_max=tuple(errs_fix),
        best_iteration=best,
        iterations=len(errs_max) - 1,
        wall_time_s=time.perf_counter() - wall0,
        num_samples=N,
        hand_error_max=hand_error,
        arm_ik_ok=bool(info["arm_ok"].all()),
        hands_clamped=hands_clamped,
        torso_lowering=lowering,
    )
    return ref, report


def _phases(plan: StepPlan | None) -> dict:
    if plan is None:
        return dict(phase_times=[-math.inf], phase_values=[int(gait.Phase.DOUBLE)], phase_steps=[-1])
    times, values, steps = gait.phase_schedule(plan)
    return dict(phase_times=times, phase_values=values, phase_steps=steps)


def standing_reference(
    left: Footprint,
    right: Footprint,
    hands: HandTrajectory,
    t0: float = 0.0,
    gait_params: GaitParams = GaitParams(),
    params: FastMethodParams = FastMethodParams(),
) -> WalkingReference:
    """A reference standing still on two footprints from ``t0`` on, with the
    torso placed so that the CoM is over the middle of the feet (static
    balance: the ZMP is the CoM's projection) and the hands at ``hands(t0)``."""
    plan = StepPlan(t0, left, right, (), gait_params)
    t = np.array([t0, t0 + params.dt])
    targets = targets_for(plan, hands, t)
    p_zmp = np.broadcast_to(gait.desired_zmp(plan, t0), (2, 2)).copy()
    wb = whole_body()
    R_WT = rot_z(targets.yaw_T)
    # Start with the CoM of the nominal posture ahead of the torso.
    xy = p_zmp[0] - (R_WT[0, :2, :2] @ np.array([0.03, 0.0]))
    p_WT = np.column_stack([np.broadcast_to(xy, (2, 2)), targets.z_T])
    q = np.broadcast_to(robot.nominal_joint_angles(), (2, robot.NUM_JOINTS)).copy()
    for _ in range(8):
        q, info = solve_whole_body(p_WT, targets, q, params.arm_ik)
        Rb, pb = wb.link_poses(R_WT, p_WT, q)
        com = p_com(wb, Rb, pb)
        shift = p_zmp[0] - com[0, :2]
        if np.abs(shift).max() < 1e-7:
            break
        p_WT[:, :2] += shift
    if not info["arm_ok"].all():
        raise GenerationError("the hands are out of reach of the standing posture")
    zero = np.zeros((2, 3))
    return WalkingReference(
        t0=t0,
        dt=params.dt,
        p_WT=p_WT,
        v_WT=zero,
        yaw_T=targets.yaw_T,
        p_WF=targets.p_WF,
        yaw_F=targets.yaw_F,
        p_WH=targets.p_WH,
        R_WH=targets.R_WH,
        q=q,
        v=np.zeros_like(q),
        p_zmp_desired=p_zmp,
        p_zmp=com[:, :2],
        com_lipm=p_zmp,
        comd_lipm=np.zeros((2, 2)),
        **_phases(None),
        plan=None,
    )
