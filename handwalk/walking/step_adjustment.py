"""Step adjustment: where the next footprint goes after a push.

A push that moves the divergent component of motion (the capture point,
ξ = c + ċ/ω) past the edge of the feet cannot be absorbed by any ZMP
inside them (Pratt et al. 2006; Englsberger et al. 2015). The robot must
step: the next footprint moves by the capture-point error, and the steps
after it follow by the same shift, so that the walk carries on from where
the robot caught itself (Englsberger 2015, Sec. VI; Khadiv et al. 2016
adjust the step location the same way). The shift is bounded by the gait
limits and never lets the swing foot cross the stance foot.

The shift is chosen when a step's plan starts, and chosen again while the
step's double support lasts (:func:`readjusted_plan`): a push in the double
support moves the foot that is about to swing, before it lifts, instead of
the next one, a step later.
"""

from __future__ import annotations

import dataclasses
import math

from handwalk.walking.gait import Footprint, StepPlan


@dataclasses.dataclass(frozen=True)
class StepAdjustmentLimits:
    """Gains and gait limits of the step adjustment.

    deadband_m: a capture-point error within this (m, per axis) moves no
        foot: the stabilizer's ZMP alone absorbs it.
    gain: the footprint shift per metre of capture-point error
        (dimensionless); above 1 because the error is read when the step's
        plan starts, a double support and a swing before the foot lands,
        while the stabilizer only holds it from growing.
    forward_m, backward_m, lateral_m: the largest shift of one step (m),
        in the walking frame of the stepping foot (x forward, y left).
    total_m: the largest accumulated shift of the walk from its footstep
        list, per axis (m).
    min_width_m: the least lateral distance between the two soles' centres
        in the walking frame (m): the feet never cross or overlap.
    """

    deadband_m: float = 0.03
    gain: float = 1.5
    forward_m: float = 0.2
    backward_m: float = 0.12
    lateral_m: float = 0.10
    total_m: float = 0.3
    min_width_m: float = 0.14

    def __post_init__(self):
        values = dataclasses.astuple(self)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0 for v in values):
            raise ValueError(f"step adjustment limits must be finite and >= 0, got {self}")


def step_shift(
    capture_error: tuple[float, float],
    limits: StepAdjustmentLimits,
) -> tuple[float, float]:
    """The footprint shift (m, world x, y) for a capture-point error (m,
    world x, y): each component times the gain, zero where it is within the
    deadband."""
    out = [limits.gain * e if abs(e) > limits.deadband_m else 0.0 for e in capture_error]
    return out[0], out[1]


def _clamp(v: float, low: float, high: float) -> float:
    return min(max(v, low), high)


def bounded_shift(
    shift: tuple[float, float],
    swing: Footprint,
    stance: Footprint,
    accumulated: tuple[float, float],
    limits: StepAdjustmentLimits,
) -> tuple[float, float]:
    """``shift`` (m, world) bounded by the gait limits for ``swing`` stepping
    next to ``stance``, with ``accumulated`` (m, world) already applied to the
    walk (and so to ``swing``).

    The shift is clamped in the swing footprint's frame (forward, backward,
    lateral), then so that the total stays within ``total_m`` per axis, and
    then so that the swing sole stays at least ``min_width_m`` to its own
    side of the stance sole.
    """
    c, s = math.cos(swing.yaw), math.sin(swing.yaw)
    fwd = c * shift[0] + s * shift[1]
    lat = -s * shift[0] + c * shift[1]
    fwd = _clamp(fwd, -limits.backward_m, limits.forward_m)
    lat = _clamp(lat, -limits.lateral_m, limits.lateral_m)
    # The swing sole's lateral place relative to the stance sole (walking
    # frame of the swing foot), + to the left.
    dx, dy = swing.x - stance.x, swing.y - stance.y
    side = 1.0 if swing.side == "l" else -1.0
    width = side * (-s * dx + c * dy)  # > 0: on its own side
    lat_min = limits.min_width_m - width  # side * lat must be >= this
    if side * lat < lat_min:
        lat = side * lat_min
    x = c * fwd - s * lat
    y = s * fwd + c * lat
    x = _clamp(accumulated[0] + x, -limits.total_m, limits.total_m) - accumulated[0]
    y = _clamp(accumulated[1] + y, -limits.total_m, limits.total_m) - accumulated[1]
    return x, y


def _moved(f: Footprint, dx: float, dy: float) -> Footprint:
    return dataclasses.replace(f, x=f.x + dx, y=f.y + dy)


def adjusted_plan(
    plan: StepPlan,
    foot_shift: dict[str, tuple[float, float]],
    walk_shift: tuple[float, float],
) -> StepPlan:
    """``plan`` (from the footstep list) as the robot walks it after its
    adjustments: the standing feet moved by where each last landed
    (``foot_shift[side]``, m), every upcoming step by ``walk_shift`` (m)."""
    left = _moved(plan.left, *foot_shift["l"])
    right = _moved(plan.right, *foot_shift["r"])
    steps = tuple(_moved(f, *walk_shift) for f in plan.steps)
    return dataclasses.replace(plan, left=left, right=right, steps=steps)


def adjust_plan(
    plan: StepPlan,
    foot_shift: dict[str, tuple[float, float]],
    walk_shift: tuple[float, float],
    capture_error: tuple[float, float],
    limits: StepAdjustmentLimits,
) -> tuple[StepPlan, dict[str, tuple[float, float]], tuple[float, float]]:
    """A new plan from the footstep list, adjusted for the capture-point
    error now.

    Args:
        plan: the footstep list's plan that starts now.
        foot_shift: for each side, the shift (m, world) of the footprint it
            stands on from the list's.
        walk_shift: the accumulated shift (m, world) of the walk.
        capture_error: ξ_e, the estimated less the planned capture point
            (m, world x, y).
        limits: :class:`StepAdjustmentLimits`.

    Returns:
        The adjusted plan, the new ``foot_shift`` (the swing foot's entry is
        where it will land) and the new ``walk_shift``.
    """
    base = adjusted_plan(plan, foot_shift, walk_shift)
    if not base.steps:
        return base, dict(foot_shift), walk_shift
    swing = base.steps[0]
    stance = base.right if swing.side == "l" else base.left
    extra = bounded_shift(step_shift(capture_error, limits), swing, stance, walk_shift, limits)
    walk = (walk_shift[0] + extra[0], walk_shift[1] + extra[1])
    shifts = dict(foot_shift)
    shifts[swing.side] = walk
    return adjusted_plan(plan, foot_shift, walk), shifts, walk


def readjustable(source: StepPlan, t_now: float, margin_s: float) -> bool:
    """Whether ``source``'s step may still be chosen again at ``t_now`` (s):
    its plan has started and its swing foot lifts more than ``margin_s``
    (s) from now."""
    return bool(source.steps) and source.t_start <= t_now <= source.steps[0].t_lift - margin_s


def readjusted_plan(
    source: StepPlan,
    t_now: float,
    start_shift: dict[str, tuple[float, float]],
    start_walk: tuple[float, float],
    applied_walk: tuple[float, float],
    capture_error: tuple[float, float],
    limits: StepAdjustmentLimits,
    margin_s: float,
) -> tuple[StepPlan, dict[str, tuple[float, float]], tuple[float, float]] | None:
    """The plan of the step under way chosen again for the capture-point
    error now, while both feet still stand: :func:`adjust_plan` of
    ``source`` from the shifts it started from (``start_shift``,
    ``start_walk``), re-timed to start at ``t_now`` (s), whose double
    support then moves the ZMP from where it is onto the support foot by the
    same lift-off. None when the swing foot lifts within ``margin_s`` (s)
    of now, or when the new walk shift differs from ``applied_walk`` (m) by
    no more than the deadband on either axis: a new plan regenerates the
    pattern, which only a real change is worth."""
    if not readjustable(source, t_now, margin_s):
        return None
    plan, shifts, walk = adjust_plan(
        dataclasses.replace(source, t_start=t_now), start_shift, start_walk, capture_error, limits)
    if max(abs(walk[0] - applied_walk[0]), abs(walk[1] - applied_walk[1])) <= limits.deadband_m:
        return None
    return plan, shifts, walk
