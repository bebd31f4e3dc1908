"""Step adjustment (handwalk.walking.step_adjustment)."""

import math

import numpy as np
import pytest

from handwalk.walking.gait import GaitParams, plan_steps, standing_footprint
from handwalk.walking.step_adjustment import (
    StepAdjustmentLimits,
    adjust_plan,
    adjusted_plan,
    bounded_shift,
    readjusted_plan,
    step_shift,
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
