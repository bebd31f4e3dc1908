"""Step adjustment (handwalk.walking.step_adjustment)."""

import math

import numpy as np
import pytest

from handwalk.walking.gait import GaitParams, plan_steps, smoothstep, standing_footprint
from handwalk.walking.step_adjustment import (
    SMOOTHSTEP_PEAK_RATE,
    StepAdjustmentLimits,
    adjust_plan,
    adjusted_plan,
    bounded_shift,
    held_error,
    not_inward,
    readjusted_plan,
    step_shift,
    swing_bounded,
)

L = StepAdjustmentLimits()
PARAMS = GaitParams()
LEFT = standing_footprint("l", 0.0, 0.09, 0.0)
RIGHT = standing_footprint("r", 0.0, -0.09, 0.0)


def _in_place(n=6, first="r"):
    """A footstep list stepping in place, and its plans of 3 steps from each
    step's start, as the footstep source cuts them."""
    sides = [first if k % 2 == 0 else ("l" if first == "r" else "r") for k in range(n)]
    targets = [(s, 0.0, 0.09 if s == "l" else -0.09, 0.0) for s in sides]
    walk = plan_steps(1.0, LEFT, RIGHT, targets, PARAMS)
    feet, plans = {"l": walk.left, "r": walk.right}, []
    for k, f in enumerate(walk.steps):
        t0 = walk.t_start if k == 0 else walk.steps[k - 1].t_touchdown
        plans.append(type(walk)(t0, feet["l"], feet["r"], walk.steps[k:k + 3], walk.params, k))
        feet[f.side] = f
    return plans


def test_no_error_no_shift_and_the_deadband():
    assert step_shift((0.0, 0.0), L) == (0.0, 0.0)
    assert step_shift((0.9 * L.deadband_m, -0.9 * L.deadband_m), L) == (0.0, 0.0)
    assert step_shift((0.1, -0.05), L) == pytest.approx((L.gain * 0.1, -L.gain * 0.05))


@pytest.mark.parametrize("error", [(0.5, 0.0), (-0.5, 0.0), (0.0, 0.5), (0.0, -0.5), (0.3, -0.3)])
@pytest.mark.parametrize("yaw", [0.0, math.radians(30.0)])
def test_the_shift_respects_the_gait_limits_and_never_crosses_the_feet(error, yaw):
    """Forward, backward and lateral bounds in the swing foot's frame, and
    the swing sole at least min_width_m to its own side of the stance."""
    c, s = math.cos(yaw), math.sin(yaw)
    stance = standing_footprint("l", 0.0, 0.0, yaw)
    swing = standing_footprint("r", 0.18 * s, -0.18 * c, yaw)
    shift = bounded_shift(step_shift(error, L), swing, stance, (0.0, 0.0), L)
    fwd = c * shift[0] + s * shift[1]
    lat = -s * shift[0] + c * shift[1]
    assert -L.backward_m - 1e-12 <= fwd <= L.forward_m + 1e-12
    assert abs(lat) <= L.lateral_m + 1e-12
    landed = np.array([swing.x + shift[0], swing.y + shift[1]]) - [stance.x, stance.y]
    width = -(-s * landed[0] + c * landed[1])  # right foot: to the right is positive
    assert width >= L.min_width_m - 1e-12


def test_the_accumulated_shift_is_bounded():
    shift = bounded_shift((0.2, 0.0), RIGHT, LEFT, (L.total_m - 0.05, 0.0), L)
    assert shift[0] == pytest.approx(0.05)


def test_a_push_moves_the_next_footprint_and_the_walk_follows_it():
    """An error at step 1's start moves step 1's footprint by gain × error
    and every later footprint by the same; each later plan stands on the feet
    the previous adjusted plan landed, which the generator requires."""
    plans = _in_place()
    shifts, walk = {"l": (0.0, 0.0), "r": (0.0, 0.0)}, (0.0, 0.0)
    out = []
    for k, plan in enumerate(plans):
        error = (0.06, 0.0) if k == 1 else (0.0, 0.0)
        adjusted, shifts, walk = adjust_plan(plan, shifts, walk, error, L)
        out.append(adjusted)
    dx = L.gain * 0.06
    assert out[0] == plans[0]
    assert out[1].steps[0].x == pytest.approx(plans[1].steps[0].x + dx)
    for k in range(2, len(plans)):
        assert all(f.x == pytest.approx(g.x + dx) for f, g in zip(out[k].steps, plans[k].steps))
    for prev, nxt in zip(out, out[1:]):
        landed = prev.steps[0]
        standing = nxt.foot(landed.side)
        assert (standing.x, standing.y, standing.yaw) == pytest.approx((landed.x, landed.y, landed.yaw))
        assert nxt.t_start == pytest.approx(landed.t_touchdown)


def test_no_shift_gives_the_source_plan():
    plan = _in_place()[2]
    assert adjusted_plan(plan, {"l": (0.0, 0.0), "r": (0.0, 0.0)}, (0.0, 0.0)) == plan


def test_bad_limits_are_rejected():
    with pytest.raises(ValueError):
        StepAdjustmentLimits(gain=-1.0)
    with pytest.raises(ValueError):
        StepAdjustmentLimits(forward_m=float("inf"))


def test_a_push_in_the_double_support_moves_the_foot_about_to_swing():
    """Step 2's plan started with no error; during its double support a
    capture-point error appears. readjusted_plan moves step 2's own
    footprint by gain × error (from the shifts the plan started from), the
    later steps with it, re-times the plan to start now, keeps every step's
    timing and the standing feet, and so chains with the next plan as the
    generator requires. It does nothing once the swing foot lifts within the
    margin, for an error whose shift is within the deadband of the one
    applied, or before the plan starts."""
    plans = _in_place()
    zero = {"l": (0.0, 0.0), "r": (0.0, 0.0)}
    source = plans[2]
    applied, shifts, walk = adjust_plan(source, zero, (0.0, 0.0), (0.0, 0.0), L)
    assert applied == source and walk == (0.0, 0.0)
    t_lift = source.steps[0].t_lift
    rng = np.random.default_rng(5)
    for error in rng.uniform(-0.06, 0.06, (20, 2)):
        error = tuple(error.tolist())
        t_now = source.t_start + 0.5 * (t_lift - source.t_start)
        again = readjusted_plan(source, t_now, zero, (0.0, 0.0), walk, error, L, 0.02)
        expected = adjust_plan(source, zero, (0.0, 0.0), error, L)
        if max(abs(e) for e in expected[2]) <= L.deadband_m:
            assert again is None
            continue
        plan, new_shifts, new_walk = again
        assert plan.t_start == t_now
        assert plan.steps == expected[0].steps and new_walk == expected[2] and new_shifts == expected[1]
        assert (plan.left, plan.right) == (source.left, source.right)
        assert [(f.t_lift, f.t_touchdown) for f in plan.steps] == [(f.t_lift, f.t_touchdown) for f in source.steps]
        nxt, _, _ = adjust_plan(plans[3], new_shifts, new_walk, (0.0, 0.0), L)
        landed = plan.steps[0]
        standing = nxt.foot(landed.side)
        assert (standing.x, standing.y) == pytest.approx((landed.x, landed.y))
    big = (0.06, -0.05)
    assert readjusted_plan(source, t_lift - 0.01, zero, (0.0, 0.0), walk, big, L, 0.02) is None
    assert readjusted_plan(source, source.t_start - 0.01, zero, (0.0, 0.0), walk, big, L, 0.02) is None
    shifted = adjust_plan(source, zero, (0.0, 0.0), big, L)[2]
    assert readjusted_plan(source, source.t_start + 0.05, zero, (0.0, 0.0), shifted, big, L, 0.02) is None


def test_a_push_in_the_swing_moves_the_landing_in_the_air():
    """Step 2's plan started with no error; once its foot is in the air a
    capture-point error appears. readjusted_plan re-plans the step from now
    in flight: the landing and the later steps move by swing_gain × error
    (bounded by the gait limits and by the speed a move in the time left may
    add, never toward the stance foot), the standing feet and every step's timing stay, and the next plan
    stands the landed foot where it landed. Nothing within the margin of the
    touchdown, and nothing with the moves in the air turned off."""
    plans = _in_place()
    zero = {"l": (0.0, 0.0), "r": (0.0, 0.0)}
    source = plans[2]
    step = source.steps[0]
    rng = np.random.default_rng(11)
    for error in rng.uniform(-0.12, 0.12, (30, 2)):
        error = tuple(error.tolist())
        t_now = float(rng.uniform(step.t_lift + 0.001, step.t_touchdown - 0.02))
        again = readjusted_plan(source, t_now, zero, (0.0, 0.0), (0.0, 0.0), error, L, 0.02)
        _, _, unbounded = adjust_plan(source, zero, (0.0, 0.0), error, L, gain=L.swing_gain)
        move = swing_bounded(not_inward(unbounded, step), step.t_touchdown - t_now, L)
        if max(abs(m) for m in move) <= L.deadband_m:
            assert again is None
            continue
        plan, shifts, walk = again
        assert walk == pytest.approx(move, abs=1e-15)
        assert plan.in_flight and plan.t_start == t_now
        assert (plan.left, plan.right) == (source.left, source.right)
        assert [(f.t_lift, f.t_touchdown) for f in plan.steps] == [(f.t_lift, f.t_touchdown) for f in source.steps]
        for f, g in zip(plan.steps, source.steps):
            assert (f.x - g.x, f.y - g.y) == pytest.approx(walk, abs=1e-15)
        outward = 1.0 if step.side == "l" else -1.0
        assert outward * walk[1] >= 0.0  # the steps are along x: lateral is y
        # The smoothstep's peak speed is 35/16 of its mean over the time left.
        peak = math.hypot(*walk) * SMOOTHSTEP_PEAK_RATE / (step.t_touchdown - t_now)
        assert peak <= L.swing_speed_mps + 1e-9
        nxt, _, _ = adjust_plan(plans[3], shifts, walk, (0.0, 0.0), L)
        standing = nxt.foot(step.side)
        assert (standing.x, standing.y) == pytest.approx((plan.steps[0].x, plan.steps[0].y))
    big = (0.1, -0.08)
    assert readjusted_plan(source, step.t_touchdown - 0.01, zero, (0.0, 0.0), (0.0, 0.0), big, L, 0.02) is None
    assert readjusted_plan(source, step.t_touchdown + 0.01, zero, (0.0, 0.0), (0.0, 0.0), big, L, 0.02) is None
    off = StepAdjustmentLimits(swing_gain=0.0)
    t_mid = 0.5 * (step.t_lift + step.t_touchdown)
    assert readjusted_plan(source, t_mid, zero, (0.0, 0.0), (0.0, 0.0), big, off, 0.02) is None
    # Off means off even when the plan's start already moved the step: the
    # landing is not pulled back toward the footstep list in the air.
    start_error = (0.05, 0.0)
    _, _, started = adjust_plan(source, zero, (0.0, 0.0), start_error, off)
    assert started[0] > off.deadband_m
    assert readjusted_plan(source, t_mid, zero, (0.0, 0.0), started, (0.055, 0.0), off, 0.02) is None


def test_swing_bounded_scales_a_move_to_the_speed_it_may_add():
    rng = np.random.default_rng(3)
    for move, left in zip(rng.uniform(-0.2, 0.2, (50, 2)), rng.uniform(0.0, 0.6, 50)):
        out = swing_bounded(tuple(move.tolist()), float(left), L)
        largest = L.swing_speed_mps * left / SMOOTHSTEP_PEAK_RATE
        assert math.hypot(*out) <= largest + 1e-15 or out == tuple(move.tolist())
        assert math.hypot(*out) == pytest.approx(min(math.hypot(*move), largest))
        # Along the same direction.
        assert out[0] * move[1] - out[1] * move[0] == pytest.approx(0.0, abs=1e-15)
    # The peak of smoothstep's rate, at τ = ½, is the constant.
    tau = np.linspace(0.0, 1.0, 100001)
    rate = np.gradient(np.asarray(smoothstep(tau)), tau)
    assert rate.max() == pytest.approx(SMOOTHSTEP_PEAK_RATE, rel=1e-6)


def test_the_held_error_is_the_peak_of_the_step_either_way():
    """held_error keeps, per axis, the larger in size of the two, with its
    sign: a shrinking error keeps the peak, a larger one of either sign
    replaces it."""
    assert held_error((0.05, -0.04), (0.03, -0.01)) == (0.05, -0.04)
    assert held_error((0.05, -0.04), (0.06, 0.05)) == (0.06, 0.05)
    assert held_error((0.05, 0.0), (-0.07, 0.0)) == (-0.07, 0.0)
    rng = np.random.default_rng(2)
    held = (0.0, 0.0)
    errors = rng.normal(0.0, 0.05, (200, 2))
    for e in errors:
        held = held_error(held, tuple(e.tolist()))
    for axis in range(2):
        k = int(np.argmax(np.abs(errors[:, axis])))
        assert held[axis] == errors[k, axis]


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0])
def test_not_inward_drops_only_the_part_toward_the_stance_foot(yaw):
    rng = np.random.default_rng(7)
    for side in ("l", "r"):
        landing = standing_footprint(side, 0.3, -0.2, yaw)
        outward = 1.0 if side == "l" else -1.0
        c, s = math.cos(yaw), math.sin(yaw)
        for move in rng.uniform(-0.1, 0.1, (40, 2)):
            out = not_inward(tuple(move.tolist()), landing)
            fwd = lambda m: c * m[0] + s * m[1]
            lat = lambda m: -s * m[0] + c * m[1]
            assert fwd(out) == pytest.approx(fwd(move), abs=1e-15)
            expected = lat(move) if outward * lat(move) >= 0.0 else 0.0
            assert lat(out) == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize("first", ["r", "l"])
def test_a_landing_is_not_moved_once_its_foot_stands(first):
    """The StepAdjustment system, a step's plan started without error, its
    foot lifted, then a capture-point error that asks for a move: with the
    estimator reading the swinging foot in the air (contact 0) the plan
    passed on is re-planned in flight; reading it loaded after its lift-off
    (an early touchdown) the plan stays the source's, whatever the error,
    since moving the landing would drag a standing foot. Before the lift-off
    a loaded foot is the foot about to swing, and its step is moved."""
    from pydrake.common.value import Value
    from pydrake.systems.analysis import Simulator

    from handwalk.systems.step_adjustment import StepAdjustment

    source = _in_place(first=first)[2]
    step = source.steps[0]
    k = 0 if step.side == "l" else 1
    big = (-0.08, 0.06 if step.side == "l" else -0.06)  # outward, beyond the deadband

    def passed_on(t_now: float, swing_foot_stands: bool):
        # Ticks of 1 ms from the plan's start with no error (nothing moves),
        # the swing foot read as it is at t_now; then 2 ms of the error.
        system = StepAdjustment(source)
        context = system.CreateDefaultContext()
        context.SetTime(source.t_start)
        system.GetInputPort("step_plan").FixValue(context, Value[object](source))
        system.GetInputPort("capture_point_error").FixValue(context, [0.0, 0.0])
        contact = [1.0, 1.0]
        if t_now >= step.t_lift and not swing_foot_stands:
            contact[k] = 0.0
        system.GetInputPort("foot_contact").FixValue(context, contact)
        simulator = Simulator(system, context)
        simulator.AdvanceTo(t_now - 0.002)
        assert system.GetOutputPort("step_plan").Eval(context) == source
        system.GetInputPort("capture_point_error").FixValue(context, list(big))
        simulator.AdvanceTo(t_now)
        return system.GetOutputPort("step_plan").Eval(context)

    t_air = 0.5 * (step.t_lift + step.t_touchdown)
    moved = passed_on(t_air, swing_foot_stands=False)
    assert moved.in_flight and (moved.steps[0].x, moved.steps[0].y) != (step.x, step.y)
    assert passed_on(t_air, swing_foot_stands=True) == source
    before = passed_on(step.t_lift - 0.05, swing_foot_stands=True)
    assert before != source and not before.in_flight
