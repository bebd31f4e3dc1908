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
step lasts (:func:`readjusted_plan`): a push in the double support moves the
foot that is about to swing, before it lifts, and a push in the swing moves
the swinging foot's landing while it is in the air (as the capture-point
step adjustment of Englsberger et al. 2015 and Khadiv et al. 2016 re-plans
the step under way), instead of the next foot, a step later. A move in the
air must be made in the swing time that is left: it is bounded so that it
adds at most ``swing_speed_mps`` to the foot's speed, and it never moves the
landing toward the stance foot.

Each re-choice places the step for the largest capture-point error of the
step so far (:func:`held_error`): the error read after a move is smaller by
what the regenerated reference already did for it.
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
        in the walking frame (m): the feet never cross or overlap. A
        footstep list narrower than this is widened to it at each step's
        plan start, error or not.
    swing_speed_mps: the largest speed (m/s) that a move of the landing in
        the air adds to the swing foot; the move is a smoothstep over the
        swing time left, whose peak speed is 35/16 of its mean.
    swing_gain: ``gain`` for an error read while the foot is in the air
        (dimensionless): 1, since the landing is near, and the regenerated
        reference's capture point moves with the landing at once. 0 turns
        the moves in the air off.
    """

    deadband_m: float = 0.03
    gain: float = 1.5
    forward_m: float = 0.2
    backward_m: float = 0.12
    lateral_m: float = 0.10
    total_m: float = 0.3
    min_width_m: float = 0.14
    swing_speed_mps: float = 1.0
    swing_gain: float = 1.0

    def __post_init__(self):
        values = dataclasses.astuple(self)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0 for v in values):
            raise ValueError(f"step adjustment limits must be finite and >= 0, got {self}")


def step_shift(
    capture_error: tuple[float, float],
    limits: StepAdjustmentLimits,
    gain: float | None = None,
) -> tuple[float, float]:
    """The footprint shift (m, world x, y) for a capture-point error (m,
    world x, y): each component times ``gain`` (``limits.gain`` if None),
    zero where it is within the deadband."""
    k = limits.gain if gain is None else gain
    out = [k * e if abs(e) > limits.deadband_m else 0.0 for e in capture_error]
    return out[0], out[1]


def _clamp(v: float, low: float, high: float) -> float:
    return min(max(v, low), high)


def _in_frame(v: tuple[float, float], yaw: float) -> tuple[float, float]:
    """A world vector (x, y) in the frame of a footprint heading ``yaw``
    (rad): (forward, lateral, + to the left)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * v[0] + s * v[1], -s * v[0] + c * v[1]


def _in_world(forward: float, lateral: float, yaw: float) -> tuple[float, float]:
    """The world vector (x, y) of (forward, lateral) in a footprint's frame
    heading ``yaw`` (rad): :func:`_in_frame` undone."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * forward - s * lateral, s * forward + c * lateral


def _outward(f: Footprint) -> float:
    """+1 for a left footprint, −1 for a right one: the sign of the lateral
    direction away from the other foot."""
    return 1.0 if f.side == "l" else -1.0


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
    fwd, lat = _in_frame(shift, swing.yaw)
    fwd = _clamp(fwd, -limits.backward_m, limits.forward_m)
    lat = _clamp(lat, -limits.lateral_m, limits.lateral_m)
    # The swing sole's lateral place relative to the stance sole (walking
    # frame of the swing foot), + to the left.
    side = _outward(swing)
    width = side * _in_frame((swing.x - stance.x, swing.y - stance.y), swing.yaw)[1]  # > 0: on its own side
    lat_min = limits.min_width_m - width  # side * lat must be >= this
    if side * lat < lat_min:
        lat = side * lat_min
    x, y = _in_world(fwd, lat, swing.yaw)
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
    gain: float | None = None,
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
        gain: the shift per metre of error; ``limits.gain`` if None.

    Returns:
        The adjusted plan, the new ``foot_shift`` (the swing foot's entry is
        where it will land) and the new ``walk_shift``.
    """
    base = adjusted_plan(plan, foot_shift, walk_shift)
    if not base.steps:
        return base, dict(foot_shift), walk_shift
    swing = base.steps[0]
    stance = base.right if swing.side == "l" else base.left
    extra = bounded_shift(step_shift(capture_error, limits, gain), swing, stance, walk_shift, limits)
    return _walked(plan, foot_shift, (walk_shift[0] + extra[0], walk_shift[1] + extra[1]))


def _walked(
    plan: StepPlan, foot_shift: dict[str, tuple[float, float]], walk: tuple[float, float],
) -> tuple[StepPlan, dict[str, tuple[float, float]], tuple[float, float]]:
    """``plan`` with the walk shifted by ``walk`` (m, world) from the feet's
    ``foot_shift``: the adjusted plan, the feet's shifts once its first step
    has landed (that foot's is ``walk``), and ``walk``."""
    shifts = dict(foot_shift)
    shifts[plan.steps[0].side] = walk
    return adjusted_plan(plan, foot_shift, walk), shifts, walk


#: The peak speed of a smoothstep move over its mean speed (the largest of
#: ds/dτ for :func:`handwalk.walking.gait.smoothstep`, at τ = ½).
SMOOTHSTEP_PEAK_RATE = 35.0 / 16.0


def readjustable(source: StepPlan, t_now: float, margin_s: float) -> bool:
    """Whether ``source``'s step may still be chosen again at ``t_now`` (s):
    its plan has started, and its swing foot lifts more than ``margin_s``
    (s) from now, or has lifted and lands more than ``margin_s`` from now."""
    if not source.steps or t_now < source.t_start:
        return False
    step = source.steps[0]
    return t_now <= step.t_lift - margin_s or step.t_lift < t_now <= step.t_touchdown - margin_s


def swing_bounded(move: tuple[float, float], time_left_s: float, limits: StepAdjustmentLimits) -> tuple[float, float]:
    """``move`` (m, world) of a landing in the air, scaled down so that its
    smoothstep over ``time_left_s`` (s) to the touchdown adds at most
    ``limits.swing_speed_mps`` to the foot's speed."""
    largest = limits.swing_speed_mps * max(time_left_s, 0.0) / SMOOTHSTEP_PEAK_RATE
    norm = math.hypot(*move)
    if norm <= largest:
        return move
    return move[0] * largest / norm, move[1] * largest / norm


def not_inward(move: tuple[float, float], landing: Footprint) -> tuple[float, float]:
    """``move`` (m, world) of ``landing`` without its part toward the
    stance foot (lateral, in the landing's frame). A push toward the stance
    side puts the capture point beyond the stance foot, where a swing foot
    that may not cross it cannot reach; moving it inward only narrows the
    stance that the next steps recover from."""
    forward, lateral = _in_frame(move, landing.yaw)
    if _outward(landing) * lateral < 0.0:
        lateral = 0.0
    return _in_world(forward, lateral, landing.yaw)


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
    error now: :func:`adjust_plan` of ``source`` from the shifts it started
    from (``start_shift``, ``start_walk``), re-timed to start at ``t_now``
    (s).

    While both feet stand, the re-timed double support moves the ZMP from
    where it is onto the support foot by the same lift-off. Once the foot is
    in the air the plan starts in flight (:attr:`StepPlan.in_flight`), the
    error counts with ``limits.swing_gain``, and the landing's move from
    ``applied_walk`` keeps only its part that is not toward the stance foot
    (:func:`not_inward`) and is bounded by :func:`swing_bounded` over the
    swing time left; the generator continues the swing under way into the
    new landing (:func:`handwalk.walking.gait.continued_swing`).

    ``capture_error`` is the one the step is placed for: the caller holds
    the largest of the step so far (:func:`held_error`).

    None when :func:`readjustable` says no (``margin_s``, s), or when the new
    walk shift differs from ``applied_walk`` (m) by no more than the
    deadband on either axis: a new plan regenerates the pattern, which only
    a real change is worth."""
    if not readjustable(source, t_now, margin_s):
        return None
    step = source.steps[0]
    in_air = t_now > step.t_lift
    if in_air and limits.swing_gain == 0.0:
        return None  # moves in the air are off: the landing stays as the lift-off left it
    gain = limits.swing_gain if in_air else limits.gain
    if start_walk == applied_walk and step_shift(capture_error, limits, gain) == (0.0, 0.0):
        return None  # the plan's start chose the same, with no error
    retimed = dataclasses.replace(source, t_start=t_now)
    _, _, wanted = adjust_plan(retimed, start_shift, start_walk, capture_error, limits, gain)
    move = [w - a for w, a in zip(wanted, applied_walk)]
    if in_air:
        move = swing_bounded(not_inward((move[0], move[1]), step), step.t_touchdown - t_now, limits)
    if max(abs(move[0]), abs(move[1])) <= limits.deadband_m:
        return None
    return _walked(retimed, start_shift, (applied_walk[0] + move[0], applied_walk[1] + move[1]))


def held_error(held: tuple[float, float], error: tuple[float, float]) -> tuple[float, float]:
    """The capture-point error (m, world x, y) a step is placed for: on each
    axis the larger in size of ``held`` (the step's so far) and ``error``
    (now), each with its sign.

    A peak, not the error now: once a footprint moves, the regenerated
    reference heads for it, and its capture point with it (the pattern
    previews the footprints), so the error read later shrinks by what the
    move already did, not because the robot needs less. A move undone on a
    shrinking error would have to be made again. An error that grows past
    the peak, either way, is new: the robot is falling further."""
    out = [e if abs(e) > abs(h) else h for h, e in zip(held, error)]
    return out[0], out[1]
