"""Gait primitives: footprints, step timing, the desired ZMP and the swing feet.

Pure functions of a :class:`StepPlan`, vectorized over sample times. Frames,
in monogram notation: W is the world (z up, the ground is z = 0 unless a
footprint says otherwise), F a sole frame ``{side}_sole`` (at the ankle's
projection on the sole, x forward), T the torso.

Timing of one step (paper Sec. 3; Nishiwaki et al. use the same structure):
step k of a plan begins when the previous step touches down (``t_start`` for
k = 0). It opens with a double-support phase, during which the desired ZMP
moves from the old support foot to the new one, and continues with single
support, during which the swing foot travels from its old footprint to the
new one while the desired ZMP stays on the support foot. After the last
step of a plan a final double support moves the ZMP to the middle of the two
feet and the robot stands for ``final_stand`` seconds, so every plan ends at
rest: if no new plan arrives, the robot simply stops. A plan may also start
in the middle of its first step's swing, when that step's landing is moved
while the foot is in the air (:attr:`Footprint.swing_shifts`,
:func:`continued_swing`).
"""

from __future__ import annotations

import dataclasses
import enum
import math

import numpy as np

from handwalk.model import robot, spec
from handwalk.util.immutable import CopiesAsItself

SIDES = spec.SIDES  # ("l", "r")

#: Default torso height while walking (m): the nominal posture's. At 0.72 m
#: the 0.3 m thigh and shin reach only 0.24 m ahead or behind the hip, and a
#: 0.2 m step puts the rear foot that far behind the torso at lift-off.
WALKING_TORSO_HEIGHT = robot.NOMINAL_TORSO_HEIGHT


class Phase(enum.IntEnum):
    """Support phase. LEFT means the left foot supports (the right swings)."""

    DOUBLE = 0
    LEFT = 1
    RIGHT = 2


def _check_side(side: str) -> None:
    if side not in SIDES:
        raise ValueError(f"side must be 'l' or 'r', got {side!r}")


def wrap_angle(a):
    """Angle(s) wrapped to (−π, π] (rad)."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)


@dataclasses.dataclass(frozen=True)
class GaitParams:
    """Scenario-level gait parameters.

    period: duration of one step, double plus single support (s).
    double_support_ratio: fraction of the period spent in double support.
    clearance: height of the swing sole above the straight line between its
        footprints at mid-swing (m).
    torso_height: torso frame height above the mean ground height of the feet (m).
    zmp_offset_F: where the desired ZMP sits in the support sole frame F, (x, y)
        in m. The default is the centre of the sole box, which is ahead of
        the ankle by ``spec.FOOT_FORWARD``.
    final_stand: time spent standing after the final double support of a
        plan (s); long enough for the torso to come to rest.
    """

    period: float = 0.8
    double_support_ratio: float = 0.2
    clearance: float = 0.04
    torso_height: float = WALKING_TORSO_HEIGHT
    zmp_offset_F: tuple[float, float] = (spec.FOOT_FORWARD, 0.0)
    final_stand: float = 0.8

    def __post_init__(self):
        if not self.period > 0.0:
            raise ValueError(f"period must be positive, got {self.period}")
        if not 0.0 < self.double_support_ratio < 1.0:
            raise ValueError(f"double_support_ratio must be in (0, 1), got {self.double_support_ratio}")
        if not self.clearance >= 0.0:
            raise ValueError(f"clearance must be non-negative, got {self.clearance}")
        if not self.torso_height > 0.0:
            raise ValueError(f"torso_height must be positive, got {self.torso_height}")
        if not self.final_stand >= 0.0:
            raise ValueError(f"final_stand must be non-negative, got {self.final_stand}")

    @property
    def double_support(self) -> float:
        """Double-support duration of a step (s)."""
        return self.period * self.double_support_ratio

    @property
    def single_support(self) -> float:
        """Single-support (swing) duration of a step (s)."""
        return self.period - self.double_support


@dataclasses.dataclass(frozen=True)
class Footprint:
    """Where and when a sole is placed.

    side: ``"l"`` or ``"r"``.
    x, y, z: p_WF, the sole frame origin in world (m).
    yaw: heading of the sole frame about world z (rad); soles are flat.
    t_lift: when the foot leaves its previous footprint (s).
    t_touchdown: when it lands on this one (s). For a foot already standing,
        ``t_lift == t_touchdown`` (any time at or before the plan starts).
    swing_shifts: the moves of this landing made while the foot was in the
        air, in order, each ``(t_from, dx, dy)``: from ``t_from`` (s, inside
        the swing) the landing is (dx, dy) (m, world) further than before.
        ``x``, ``y`` are the final landing, all shifts included. The swing
        (:func:`foot_trajectory`) blends each shift in from its own time to
        the touchdown, so that the foot's path stays smooth through it.
    """

    side: str
    x: float
    y: float
    yaw: float
    t_lift: float
    t_touchdown: float
    z: float = 0.0
    swing_shifts: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self):
        _check_side(self.side)
        for name in ("x", "y", "z", "yaw", "t_lift", "t_touchdown"):
            object.__setattr__(self, name, float(getattr(self, name)))
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"footprint {name} must be finite, got {getattr(self, name)}")
        if self.t_touchdown < self.t_lift:
            raise ValueError(f"footprint touches down at {self.t_touchdown} before it lifts at {self.t_lift}")
        shifts = tuple(tuple(float(v) for v in shift) for shift in self.swing_shifts)
        object.__setattr__(self, "swing_shifts", shifts)
        last = self.t_lift
        for shift in shifts:
            if len(shift) != 3 or not all(map(math.isfinite, shift)):
                raise ValueError(f"a swing shift must be three finite numbers (t_from, dx, dy), got {shift}")
            t_from = shift[0]
            if not last <= t_from < self.t_touchdown:
                raise ValueError(f"a swing shift from {t_from} s must come after {last} s and before the "
                                 f"touchdown at {self.t_touchdown} s")
            last = t_from

    def shifted_in_swing(self, t_from: float, dx: float, dy: float) -> "Footprint":
        """This footprint with its landing moved by (dx, dy) (m, world) from
        ``t_from`` (s) on, while the foot is in the air."""
        return dataclasses.replace(self, x=self.x + dx, y=self.y + dy,
                                   swing_shifts=self.swing_shifts + ((t_from, dx, dy),))

    @property
    def p_W(self) -> np.ndarray:
        """p_WF (m)."""
        return np.array([self.x, self.y, self.z])

    def zmp_point(self, params: GaitParams) -> np.ndarray:
        """The desired ZMP in world (x, y, m) when this foot supports alone."""
        ox, oy = params.zmp_offset_F
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([self.x + c * ox - s * oy, self.y + s * ox + c * oy])


def standing_footprint(side: str, x: float, y: float, yaw: float, t: float = 0.0, z: float = 0.0) -> Footprint:
    """A footprint of a foot that is already standing at time ``t``."""
    return Footprint(side, x, y, yaw, t, t, z)


@dataclasses.dataclass(frozen=True)
class StepPlan(CopiesAsItself):
    """The upcoming steps, as the walking pattern generator receives them.

    t_start: when steps[0]'s double support begins (s); the feet stand at
        ``left`` and ``right`` from then until their first lift-off. Or a
        time inside steps[0]'s swing (:attr:`in_flight`): the plan then
        re-plans a step under way, whose foot lifted from its footprint in
        ``left``/``right`` at ``steps[0].t_lift``.
    left, right: the current footprints of the two feet.
    steps: upcoming footprints in the order they are stepped, each with its
        timing (see :func:`plan_steps`). Empty for standing still.
    params: the gait parameters.
    step_index: walk-wide index of ``steps[0]`` (step counter for metrics).

    The generator assumes the robot stops after the last step of the plan, and
    a later plan replaces it (usually at the next step's start).
    """

    t_start: float
    left: Footprint
    right: Footprint
    steps: tuple[Footprint, ...]
    params: GaitParams = GaitParams()
    step_index: int = 0

    def __post_init__(self):
        if self.left.side != "l" or self.right.side != "r":
            raise ValueError("StepPlan.left must be a left footprint and StepPlan.right a right one")
        if not math.isfinite(self.t_start):
            raise ValueError(f"t_start must be finite, got {self.t_start}")
        object.__setattr__(self, "steps", tuple(self.steps))
        last = self.t_start
        for k, f in enumerate(self.steps):
            if not isinstance(f, Footprint):
                raise ValueError(f"steps[{k}] is not a Footprint")
            if k == 0 and f.t_lift < last <= f.t_touchdown - 1e-9:
                pass  # in flight at t_start
            elif f.t_lift < last - 1e-9:
                raise ValueError(f"steps[{k}] lifts at {f.t_lift} before the previous touchdown at {last}")
            if f.t_touchdown <= f.t_lift:
                raise ValueError(f"steps[{k}] has no swing time ({f.t_lift} to {f.t_touchdown})")
            last = f.t_touchdown

    def foot(self, side: str) -> Footprint:
        _check_side(side)
        return self.left if side == "l" else self.right

    @property
    def in_flight(self) -> bool:
        """Whether the plan starts inside its first step's swing."""
        return bool(self.steps) and self.steps[0].t_lift < self.t_start

    @property
    def t_last_touchdown(self) -> float:
        """When the last step lands (``t_start`` if there are none), s."""
        return self.steps[-1].t_touchdown if self.steps else self.t_start

    @property
    def t_end(self) -> float:
        """When the plan is at rest: last touchdown, final double support and
        the final stand (s)."""
        return self.t_last_touchdown + self.params.double_support + self.params.final_stand

    def final_footprints(self) -> tuple[Footprint, Footprint]:
        """The (left, right) footprints after every step has landed."""
        feet = {"l": self.left, "r": self.right}
        for f in self.steps:
            feet[f.side] = f
        return feet["l"], feet["r"]


def on_stance(plan: StepPlan, left: tuple[float, float, float, float], right: tuple[float, float, float, float],
              tolerance_m: float = 1e-6) -> StepPlan:
    """``plan`` with its standing footprints moved to where the feet really
    stand at its start: ``left`` and ``right`` are (x, y, z, yaw) of each sole
    (m, rad). A plan is made from what its maker believes the last plan
    did; when that plan was not carried out as made (a generation that
    failed, a step moved after it was planned), a foot that stands or is
    landing would otherwise jump to the believed footprint in one tick. A
    foot within ``tolerance_m`` (and ``tolerance_m`` rad) of its footprint
    keeps the plan's own, and so does a foot in flight at the plan's start
    (:attr:`StepPlan.in_flight`): its footprint is where it lifted from."""
    feet = {}
    flying = plan.steps[0].side if plan.in_flight else None
    for side, f, (x, y, z, yaw) in (("l", plan.left, left), ("r", plan.right, right)):
        if side == flying:
            feet[side] = f
            continue
        moved = max(abs(f.x - x), abs(f.y - y), abs(f.z - z), abs(math.remainder(f.yaw - yaw, math.tau)))
        feet[side] = f if moved <= tolerance_m else standing_footprint(side, x, y, yaw, f.t_touchdown, z)
    if feet["l"] is plan.left and feet["r"] is plan.right:
        return plan
    return dataclasses.replace(plan, left=feet["l"], right=feet["r"])


def continued_swing(plan: StepPlan, current: StepPlan | None) -> StepPlan:
    """``plan``, which starts in flight (:attr:`StepPlan.in_flight`), made to
    continue the swing that ``current`` (the plan being carried out) is
    making: the foot lifted from ``current``'s footprint, and the landing
    moves from ``current``'s to ``plan``'s by a swing shift from
    ``plan.t_start`` (:meth:`Footprint.shifted_in_swing`), so that the swing
    foot's path stays smooth where the plans meet. ``plan`` as it is when it
    is not in flight, or when ``current`` is not swinging the same step
    (side, lift-off and touchdown times, heading) as its first."""
    if not plan.in_flight or not isinstance(current, StepPlan) or not current.steps:
        return plan
    step, swinging = plan.steps[0], current.steps[0]
    same = (step.side == swinging.side and abs(step.t_lift - swinging.t_lift) <= 1e-9
            and abs(step.t_touchdown - swinging.t_touchdown) <= 1e-9
            and abs(math.remainder(step.yaw - swinging.yaw, math.tau)) <= 1e-9 and step.z == swinging.z)
    if not same or current.t_start > plan.t_start:
        return plan
    dx, dy = step.x - swinging.x, step.y - swinging.y
    landing = swinging if dx == 0.0 and dy == 0.0 else swinging.shifted_in_swing(plan.t_start, dx, dy)
    lifted = {"l": plan.left, "r": plan.right}
    lifted[step.side] = current.foot(step.side)
    return dataclasses.replace(plan, left=lifted["l"], right=lifted["r"], steps=(landing,) + plan.steps[1:])


def plan_steps(
    t_start: float,
    left: Footprint,
    right: Footprint,
    targets,
    params: GaitParams = GaitParams(),
    step_index: int = 0,
) -> StepPlan:
    """A StepPlan with the standard timing: step k's double support starts at
    ``t_start + k * period`` and its swing fills the rest of the period.

    targets: iterable of ``(side, x, y, yaw)`` (m, rad) or of Footprints whose
        timing is replaced.
    """
    steps = []
    for k, target in enumerate(targets):
        if isinstance(target, Footprint):
            side, x, y, yaw, z = target.side, target.x, target.y, target.yaw, target.z
        else:
            side, x, y, yaw = target
            z = 0.0
        t0 = t_start + k * params.period
        steps.append(Footprint(side, float(x), float(y), float(yaw), t0 + params.double_support, t0 + params.period, float(z)))
    return StepPlan(t_start, left, right, tuple(steps), params, step_index)


def walk_targets(
    num_steps: int,
    step_length: float,
    turn: float = 0.0,
    first_swing: str = "r",
    foot_y: float = spec.HIP_Y,
    start=(0.0, 0.0, 0.0),
    turn_from: int = 0,
    lateral_step: float = 0.0,
) -> list[tuple[str, float, float, float]]:
    """Footstep targets ``(side, x, y, yaw)`` of a regular walk.

    A walking frame starts at ``start`` (x, y, yaw in world; m, rad) and, at
    every step, advances ``step_length`` (m, negative backwards) along its
    heading, then turns by ``turn`` (rad) once ``turn_from`` steps have been
    taken; the swing foot lands ``foot_y`` to its side of the frame.
    ``step_length = 0`` steps in place.

    lateral_step: sideways distance (m, + to the left, along the frame's y)
        that each foot moves at its step. The frame moves sideways by it at
        every step of the leading foot (the left one for a positive value)
        and stays at the trailing foot's steps, so the leading foot steps
        out to a stance ``2 foot_y + |lateral_step|`` wide and the trailing
        one follows back to ``2 foot_y``: the stance never narrows, and the
        feet cannot collide, whichever foot swings first.
    """
    _check_side(first_swing)
    if not (isinstance(num_steps, int) and num_steps >= 0):
        raise ValueError(f"num_steps must be an int >= 0, got {num_steps!r}")
    for name, value in (("step_length", step_length), ("turn", turn), ("lateral_step", lateral_step)):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value}")
    x, y, yaw = (float(v) for v in start)
    leading = "l" if lateral_step > 0.0 else "r"
    side = first_swing
    targets = []
    for k in range(num_steps):
        x += step_length * math.cos(yaw)
        y += step_length * math.sin(yaw)
        if side == leading and lateral_step != 0.0:
            x -= lateral_step * math.sin(yaw)
            y += lateral_step * math.cos(yaw)
        if k >= turn_from:
            yaw += turn
        sign = 1.0 if side == "l" else -1.0
        targets.append((side, x - sign * foot_y * math.sin(yaw), y + sign * foot_y * math.cos(yaw), yaw))
        side = "l" if side == "r" else "r"
    return targets


# ---------------------------------------------------------------------------
# Desired ZMP
# ---------------------------------------------------------------------------


def zmp_knots(plan: StepPlan, p_zmp_start=None) -> tuple[np.ndarray, np.ndarray]:
    """Knots of the piecewise-linear desired ZMP: times ``(K,)`` (s) and world
    positions ``(K, 2)`` (m). Hold the first and last values outside.

    p_zmp_start: desired ZMP (x, y) at ``t_start``; by default the middle of
        the two feet's ZMP points (standing). The generator passes the current
        reference's value so that the ZMP stays continuous.
    """
    params = plan.params
    feet = {"l": plan.left, "r": plan.right}
    mid = 0.5 * (feet["l"].zmp_point(params) + feet["r"].zmp_point(params))
    p = mid if p_zmp_start is None else np.asarray(p_zmp_start, dtype=float).reshape(2)
    times, points = [plan.t_start], [p]
    for f in plan.steps:
        support = feet["r" if f.side == "l" else "l"]
        q = support.zmp_point(params)
        # Double support: move onto the support foot by lift-off (at once
        # for a step in flight, whose ZMP is already there).
        times += [max(f.t_lift, plan.t_start), f.t_touchdown]
        points += [q, q]
        feet[f.side] = f
    # Final double support to the middle of the feet, then stand.
    mid = 0.5 * (feet["l"].zmp_point(params) + feet["r"].zmp_point(params))
    t_land = plan.t_last_touchdown
    times += [t_land + params.double_support, plan.t_end]
    points += [mid, mid]
    t = np.array(times)
    # Knots at equal times (a zero-length double support) are kept in order.
    return t, np.array(points)


def desired_zmp(plan: StepPlan, t, p_zmp_start=None) -> np.ndarray:
    """Desired ZMP in world at times ``t`` (any shape), ``(..., 2)`` in m."""
    tk, pk = zmp_knots(plan, p_zmp_start)
    t = np.asarray(t, dtype=float)
    return np.stack([np.interp(t, tk, pk[:, 0]), np.interp(t, tk, pk[:, 1])], axis=-1)


# ---------------------------------------------------------------------------
# Support phase
# ---------------------------------------------------------------------------


def phase_schedule(plan: StepPlan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phase changes of the plan: start times ``(P,)`` (s), the phase from
    each time on ``(P,)`` (:class:`Phase` values) and the step index ``(P,)``
    (walk-wide index of the step being executed or last executed).

    Before ``t_start`` and after the last touchdown the phase is DOUBLE.
    """
    times, phases, index = [-math.inf], [int(Phase.DOUBLE)], [plan.step_index - 1]
    for k, f in enumerate(plan.steps):
        i = plan.step_index + k
        start = plan.t_start if k == 0 else plan.steps[k - 1].t_touchdown
        times += [start, max(f.t_lift, start)]
        phases += [int(Phase.DOUBLE), int(Phase.RIGHT if f.side == "l" else Phase.LEFT)]
        index += [i, i]
    times.append(plan.t_last_touchdown)
    phases.append(int(Phase.DOUBLE))
    index.append(plan.step_index + len(plan.steps) - 1)
    return np.array(times), np.array(phases), np.array(index)


def support_phase(plan: StepPlan, t) -> tuple[np.ndarray, np.ndarray]:
    """Phase (:class:`Phase` values) and step index at times ``t``."""
    times, phases, index = phase_schedule(plan)
    i = np.searchsorted(times, np.asarray(t, dtype=float), side="right") - 1
    return phases[i], index[i]


# ---------------------------------------------------------------------------
# Swing feet
# ---------------------------------------------------------------------------


def smoothstep(tau):
    """s(τ) = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷ on τ clipped to [0, 1]: from 0 to 1
    with zero velocity, acceleration and jerk at both ends (a smoother swing
    than a quintic, whose jerk jumps at lift-off and touchdown and shows up as
    ZMP spikes there)."""
    tau = np.clip(tau, 0.0, 1.0)
    t4 = tau**4
    return t4 * (35.0 + tau * (-84.0 + tau * (70.0 - 20.0 * tau)))


def bump(tau):
    """b(τ) = 256 τ⁴ (1 − τ)⁴ on τ clipped to [0, 1]: 0 at both ends, 1 at
    τ = ½, with zero velocity, acceleration and jerk at both ends."""
    tau = np.clip(tau, 0.0, 1.0)
    return 256.0 * (tau * (1.0 - tau)) ** 4


def _foot_sequence(plan: StepPlan, side: str) -> list[Footprint]:
    return [plan.foot(side)] + [f for f in plan.steps if f.side == side]


def foot_trajectory(plan: StepPlan, side: str, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sole pose of foot ``side`` at times ``t`` (shape ``(N,)``).

    Returns p_WF ``(N, 3)`` (m), its yaw ``(N,)`` (rad) and the ground height
    under it ``(N,)`` (m: the footprint heights blended without the clearance
    bump, which the torso height follows). The foot is flat at all times; it
    moves from footprint to footprint with :func:`smoothstep` and rises by the
    clearance along :func:`bump`. Each of a landing's swing shifts adds its
    own smoothstep, from its time to the touchdown: zero velocity,
    acceleration and jerk where it starts, so the path stays smooth there.
    """
    _check_side(side)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    seq = _foot_sequence(plan, side)
    clearance = plan.params.clearance
    f0 = seq[0]
    x = np.full(t.shape, f0.x, dtype=float)
    y = np.full(t.shape, f0.y, dtype=float)
    z = np.full(t.shape, f0.z, dtype=float)
    yaw = np.full(t.shape, f0.yaw, dtype=float)
    ground = np.full(t.shape, f0.z, dtype=float)
    bumps = np.zeros(t.shape)
    for prev, f in zip(seq[:-1], seq[1:]):
        after = t >= f.t_lift
        if not after.any():
            break
        tau = (t[after] - f.t_lift) / (f.t_touchdown - f.t_lift)
        s = smoothstep(tau)
        x_aim, y_aim = f.x, f.y
        for t_from, dx, dy in f.swing_shifts:
            x_aim, y_aim = x_aim - dx, y_aim - dy
        x[after] = prev.x + (x_aim - prev.x) * s
        y[after] = prev.y + (y_aim - prev.y) * s
        for t_from, dx, dy in f.swing_shifts:
            s_shift = smoothstep((t[after] - t_from) / (f.t_touchdown - t_from))
            x[after] += dx * s_shift
            y[after] += dy * s_shift
        dz = f.z - prev.z
        ground[after] = prev.z + dz * s
        # Lift the apex above the higher of the two footprints.
        bumps[after] = (clearance + 0.5 * abs(dz)) * bump(tau)
        yaw[after] = prev.yaw + wrap_angle(f.yaw - prev.yaw) * s
    z = ground + bumps
    return np.stack([x, y, z], axis=-1), yaw, ground


def torso_height_yaw(plan: StepPlan, t) -> tuple[np.ndarray, np.ndarray]:
    """Torso frame height z_WT ``(N,)`` (m) and yaw ``(N,)`` (rad) at times
    ``t``: the height is ``torso_height`` above the mean ground height of the
    two feet, the yaw the mean heading of the two soles (so each hip yaws by
    half the angle between the feet)."""
    (_, yaw_l, g_l) = foot_trajectory(plan, "l", t)
    (_, yaw_r, g_r) = foot_trajectory(plan, "r", t)
    yaw = yaw_l + 0.5 * wrap_angle(yaw_r - yaw_l)
    return plan.params.torso_height + 0.5 * (g_l + g_r), yaw


def walking_frame(plan: StepPlan, t, dt: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """A smooth frame B that walks with the robot: ``p_WB (N, 2)`` (m, x y)
    and yaw ``(N,)`` (rad) at times ``t``.

    It is the mean pose of the two feet averaged over a sliding window of one
    step period, so that in steady walking it moves at constant velocity
    rather than in the stop-and-go of the feet. Hands "held in front of the
    robot" ride on it.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    T = plan.params.period
    # A window of exactly one period, n samples, so that the stop-and-go of
    # the feet averages out completely in steady walking.
    n = max(2, int(round(T / dt)))
    grid = np.arange(t.min() - (n + 1) * dt, t.max() + (n + 2) * dt, dt)
    p_l, yaw_l, _ = foot_trajectory(plan, "l", grid)
    p_r, yaw_r, _ = foot_trajectory(plan, "r", grid)
    mean = np.column_stack(
        [0.5 * (p_l[:, 0] + p_r[:, 0]), 0.5 * (p_l[:, 1] + p_r[:, 1]), yaw_l + 0.5 * wrap_angle(yaw_r - yaw_l)]
    )
    mean[:, 2] = np.unwrap(mean[:, 2])
    c = np.cumsum(np.vstack([np.zeros((1, 3)), mean]), axis=0)
    avg = (c[n:] - c[:-n]) / n
    centres = grid[: len(avg)] + 0.5 * (n - 1) * dt
    out = np.column_stack([np.interp(t, centres, avg[:, i]) for i in range(3)])
    return out[:, :2], out[:, 2]
