"""Tests of the gait primitives: footprints, timing, desired ZMP, swing feet."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from handwalk.walking import gait
from handwalk.walking.gait import Footprint, GaitParams, Phase, StepPlan, plan_steps, standing_footprint

DT = 0.005


def _walk(n=4, params=GaitParams()):
    left = standing_footprint("l", 0.0, 0.09, 0.0)
    right = standing_footprint("r", 0.0, -0.09, 0.0)
    targets = []
    side = "r"
    for k in range(n):
        y = -0.09 if side == "r" else 0.09
        targets.append((side, 0.2 * (k + 1), y, 0.1 * (k + 1)))
        side = "l" if side == "r" else "r"
    return plan_steps(1.0, left, right, targets, params)


def test_step_timing():
    """Step k starts at t_start + k·period; its swing fills the part of the
    period after the double support (ratio × period)."""
    p = GaitParams(period=0.8, double_support_ratio=0.25)
    walk = _walk(3, p)
    for k, f in enumerate(walk.steps):
        assert f.t_lift == pytest.approx(1.0 + 0.8 * k + 0.2)
        assert f.t_touchdown == pytest.approx(1.0 + 0.8 * (k + 1))
    assert walk.t_end == pytest.approx(walk.t_last_touchdown + 0.2 + p.final_stand)


def test_swing_is_smooth_with_clearance():
    """The swing foot leaves and lands with zero velocity, stays put outside
    its swing, and reaches the clearance height at mid-swing."""
    walk = _walk()
    f = walk.steps[0]  # the right foot
    t = np.arange(0.0, walk.t_end, DT / 10)
    p, yaw, _ = gait.foot_trajectory(walk, "r", t)
    v = np.gradient(p, t, axis=0)
    for tc in (f.t_lift, f.t_touchdown):
        k = np.argmin(np.abs(t - tc))
        assert np.abs(v[k]).max() < 1e-6
    before = t < f.t_lift
    np.testing.assert_allclose(p[before], [[0.0, -0.09, 0.0]] * before.sum(), atol=1e-12)
    mid = np.argmin(np.abs(t - 0.5 * (f.t_lift + f.t_touchdown)))
    assert p[mid, 2] == pytest.approx(walk.params.clearance)
    at = np.argmin(np.abs(t - f.t_touchdown))
    np.testing.assert_allclose(p[at], f.p_W, atol=1e-12)
    assert yaw[at] == pytest.approx(f.yaw)


def test_desired_zmp_inside_support_foot():
    """During single support the desired ZMP is the support foot's ZMP
    point; it moves continuously in double support and ends in the middle
    of the final feet."""
    walk = _walk()
    t = np.arange(0.0, walk.t_end, DT)
    zmp = gait.desired_zmp(walk, t)
    phase, _ = gait.support_phase(walk, t)
    feet = {"l": walk.left, "r": walk.right}
    for f in walk.steps:
        support = feet["r" if f.side == "l" else "l"]
        single = (t > f.t_lift) & (t < f.t_touchdown)
        np.testing.assert_allclose(zmp[single], np.broadcast_to(support.zmp_point(walk.params), (single.sum(), 2)))
        assert np.all(phase[single] == (Phase.RIGHT if f.side == "l" else Phase.LEFT))
        feet[f.side] = f
    assert np.abs(np.diff(zmp, axis=0)).max() < 0.3 * DT / walk.params.double_support * 2.0
    l, r = walk.final_footprints()
    np.testing.assert_allclose(zmp[-1], 0.5 * (l.zmp_point(walk.params) + r.zmp_point(walk.params)))


def test_torso_yaw_between_the_feet():
    """The torso heading is the mean of the two soles' headings."""
    walk = _walk()
    t = np.linspace(0.0, walk.t_end, 500)
    z, yaw = gait.torso_height_yaw(walk, t)
    _, yl, _ = gait.foot_trajectory(walk, "l", t)
    _, yr, _ = gait.foot_trajectory(walk, "r", t)
    np.testing.assert_allclose(yaw, 0.5 * (yl + yr), atol=1e-12)
    np.testing.assert_allclose(z, walk.params.torso_height)


def test_walking_frame_moves_steadily():
    """In steady walking the walking frame advances at a constant speed of
    one step length per period."""
    walk = _walk(8)
    walk = plan_steps(1.0, walk.left, walk.right, [(f.side, f.x, f.y, 0.0) for f in walk.steps])
    t = np.arange(3.0, 6.0, DT)
    p, _ = gait.walking_frame(walk, t)
    v = np.diff(p[:, 0]) / DT
    np.testing.assert_allclose(v, 0.2 / walk.params.period, rtol=1e-6)


def test_bad_arguments_raise():
    """Bad sides, timing or parameters raise ValueError."""
    with pytest.raises(ValueError):
        Footprint("x", 0, 0, 0, 0, 0)
    with pytest.raises(ValueError):
        Footprint("l", 0, 0, 0, 1.0, 0.5)
    with pytest.raises(ValueError):
        GaitParams(double_support_ratio=1.5)
    left, right = standing_footprint("l", 0, 0.09, 0), standing_footprint("r", 0, -0.09, 0)
    with pytest.raises(ValueError):
        StepPlan(1.0, right, left, ())
    with pytest.raises(ValueError):
        StepPlan(1.0, left, right, (Footprint("r", 0.2, -0.09, 0.0, 0.5, 0.9),))
    assert math.isclose(float(gait.wrap_angle(3 * math.pi)), math.pi)


def _stance(targets, foot_y=0.09):
    """Footprints after each step, in the frame of the foot that stood:
    (lateral distance between the feet, yaw difference) per step."""
    feet = {"l": (0.0, foot_y, 0.0), "r": (0.0, -foot_y, 0.0)}
    out = []
    for side, x, y, yaw in targets:
        feet[side] = (x, y, yaw)
        (xl, yl, al), (xr, yr, ar) = feet["l"], feet["r"]
        # The left foot as seen from the right one, along its y axis.
        c, s = math.cos(ar), math.sin(ar)
        out.append((-s * (xl - xr) + c * (yl - yr), al - ar))
    return np.array(out)


@pytest.mark.parametrize("lateral,first", [(0.1, "l"), (0.1, "r"), (-0.1, "r"), (-0.15, "l")])
def test_side_steps_never_narrow_the_stance(lateral, first):
    """Side steps: each foot moves |lateral| sideways (or stays, on the
    trailing foot's first step), the stance alternates between 2 foot_y and
    2 foot_y + |lateral| and never narrows, and after an even number of steps
    the feet's middle has moved by lateral · steps / 2 (half a step less
    when the trailing foot starts, its first step in place)."""
    n, fy = 10, 0.09
    targets = gait.walk_targets(n, 0.0, 0.0, first, foot_y=fy, lateral_step=lateral)
    widths = _stance(targets, fy)[:, 0]
    assert widths.min() >= 2 * fy - 1e-12
    assert widths.max() <= 2 * fy + abs(lateral) + 1e-12
    prev = {"l": fy, "r": -fy}
    for side, x, y, yaw in targets:
        assert abs(x) < 1e-12 and yaw == 0.0
        assert abs(y - prev[side]) in (pytest.approx(abs(lateral)), pytest.approx(0.0))
        prev[side] = y
    leads = first == ("l" if lateral > 0 else "r")
    expected = lateral * n / 2 if leads else lateral * (n - 1) / 2
    assert 0.5 * (prev["l"] + prev["r"]) == pytest.approx(expected)


def test_walk_targets_cover_forward_backward_and_turning_strides():
    """The walking frame advances step_length per step along its heading
    and turns by turn per step: forward and backward strides put each foot
    2·step_length ahead of its last footprint (the first step 1·), turning
    steps rotate every footprint by the turn, and the stance width stays
    2 foot_y in the frame of the standing foot."""
    fy = 0.09
    for length in (0.25, -0.15):
        targets = gait.walk_targets(6, length, 0.0, "r", foot_y=fy)
        xs = {"l": 0.0, "r": 0.0}
        for k, (side, x, y, yaw) in enumerate(targets):
            assert x - xs[side] == pytest.approx(length * (1 if k == 0 else 2))
            assert y == pytest.approx(fy if side == "l" else -fy)
            xs[side] = x
    turn = math.radians(20.0)
    targets = gait.walk_targets(8, 0.1, turn, "l", foot_y=fy)
    np.testing.assert_allclose([t[3] for t in targets], turn * np.arange(1, 9), atol=1e-12)
    stance = _stance(targets, fy)
    np.testing.assert_allclose(np.abs(stance[1:, 1]), turn, atol=1e-12)  # the feet differ by one turn
    assert stance[:, 0].min() > 2 * fy - 0.1 * abs(math.sin(turn))
    with pytest.raises(ValueError, match="lateral_step"):
        gait.walk_targets(2, 0.1, lateral_step=float("nan"))


# ---------------------------------------------------------------------------
# A step re-planned in flight
# ---------------------------------------------------------------------------


def _derivatives(p, t):
    """Velocity and acceleration of samples ``p`` at times ``t`` by central
    differences."""
    v = np.gradient(p, t, axis=0)
    return v, np.gradient(v, t, axis=0)


@pytest.mark.parametrize("seed", range(6))
def test_a_swing_shift_keeps_the_foot_path_smooth_and_lands_on_the_moved_footprint(seed):
    """A landing moved in the air by (dx, dy) from t_from: the foot's path
    is the unshifted one up to t_from, its position, velocity and
    acceleration stay continuous there (the shift's smoothstep starts with
    zero velocity, acceleration and jerk), it lands on the moved footprint
    at rest, and the height profile is untouched. Seeded random shifts,
    one or two per swing."""
    rng = np.random.default_rng(seed)
    walk = _walk()
    f = walk.steps[0]
    t = np.arange(f.t_lift - 0.05, f.t_touchdown + 0.05, 1e-4)
    times = np.sort(rng.uniform(f.t_lift + 0.02, f.t_touchdown - 0.05, rng.integers(1, 3)))
    moved = f
    for t_from in times:
        # Each shift against the path with the shifts before it.
        before_shift = dataclasses.replace(walk, steps=(moved,) + walk.steps[1:])
        moved = moved.shifted_in_swing(float(t_from), *rng.uniform(-0.1, 0.1, 2).tolist())
        plan = dataclasses.replace(walk, steps=(moved,) + walk.steps[1:])
        p0, _, _ = gait.foot_trajectory(before_shift, "r", t)
        p, _, _ = gait.foot_trajectory(plan, "r", t)
        until = t < t_from
        np.testing.assert_allclose(p[until], p0[until], atol=1e-12)
        np.testing.assert_array_equal(p[:, 2], p0[:, 2])
        v, a = _derivatives(p, t)
        v0, a0 = _derivatives(p0, t)
        # At the shift's start the derivatives differ from the path without
        # it only by what central differences make of the smoothstep's
        # quartic start c (t − t_from)⁴, c = 35 |d| / T⁴, seen from the
        # sample nearest t_from (within h/2): the velocity's stencil reaches
        # 1.5 h past it, c (1.5 h)⁴ / 2h < 2.6 c h³; the acceleration's
        # 2.5 h, c (2.5 h)⁴ / 4h² < 9.8 c h².
        h, T, d = t[1] - t[0], moved.t_touchdown - t_from, np.abs(moved.swing_shifts[-1][1:]).max()
        c = 35.0 * d / T**4
        k = int(np.argmin(np.abs(t - t_from)))
        # (plus rounding: 16 ε |p| / h for the velocity, / h² for the acceleration)
        assert np.abs(v[k] - v0[k]).max() <= 2.6 * c * h**3 + 1e-10
        assert np.abs(a[k] - a0[k]).max() <= 9.8 * c * h**2 + 1e-7
    at = int(np.argmin(np.abs(t - moved.t_touchdown)))
    np.testing.assert_allclose(p[at], moved.p_W, atol=1e-12)
    assert np.abs(v[at]).max() < 1e-6  # lands at rest
    after = t > moved.t_touchdown
    np.testing.assert_allclose(p[after], np.broadcast_to(moved.p_W, p[after].shape), atol=1e-12)


def test_a_plan_in_flight_keeps_the_support_phase_and_the_zmp_on_the_support_foot():
    """A plan that starts inside its first step's swing: the support phase
    is that swing's from its start, and the desired ZMP stays on the support
    foot until the touchdown, then moves on as in the plan it re-plans."""
    walk = _walk()
    f = walk.steps[0]
    t_now = 0.5 * (f.t_lift + f.t_touchdown)
    moved = f.shifted_in_swing(t_now, 0.05, -0.02)
    plan = dataclasses.replace(walk, t_start=t_now, steps=(moved,) + walk.steps[1:])
    assert plan.in_flight and not walk.in_flight
    phase, index = gait.support_phase(plan, [t_now, t_now + 0.01, f.t_touchdown - 0.01])
    assert (phase == int(Phase.LEFT)).all() and (index == 0).all()
    support = walk.left.zmp_point(walk.params)
    p_zmp = gait.desired_zmp(plan, np.linspace(t_now, f.t_touchdown, 9), p_zmp_start=support)
    np.testing.assert_allclose(p_zmp, np.broadcast_to(support, p_zmp.shape), atol=1e-12)
    as_planned = dataclasses.replace(walk, steps=(dataclasses.replace(moved, swing_shifts=()),) + walk.steps[1:])
    later = np.linspace(f.t_touchdown, walk.t_end, 50)
    np.testing.assert_allclose(gait.desired_zmp(plan, later, support), gait.desired_zmp(as_planned, later),
                               atol=1e-12)


def test_continued_swing_follows_the_swing_under_way():
    """continued_swing: the new plan's foot moves exactly as the current
    plan's until the new plan starts, then into the new landing; the plan is
    passed as it is when it is not in flight or re-plans another step."""
    walk = _walk()
    f = walk.steps[0]
    t_a = f.t_lift + 0.1
    current = dataclasses.replace(walk, t_start=t_a, steps=(f.shifted_in_swing(t_a, 0.04, 0.0),) + walk.steps[1:])
    t_b = t_a + 0.15
    landing = dataclasses.replace(f, x=f.x + 0.04 + 0.03, y=f.y - 0.02)  # a plain footprint, as a planner sends it
    incoming = dataclasses.replace(walk, t_start=t_b, steps=(landing,) + walk.steps[1:])
    plan = gait.continued_swing(incoming, current)
    t = np.arange(f.t_lift, f.t_touchdown + 0.05, 1e-3)
    p_new, _, _ = gait.foot_trajectory(plan, "r", t)
    p_cur, _, _ = gait.foot_trajectory(current, "r", t)
    until = t <= t_b
    np.testing.assert_allclose(p_new[until], p_cur[until], atol=1e-12)
    assert plan.steps[0].x == pytest.approx(landing.x) and plan.steps[0].y == pytest.approx(landing.y)
    assert plan.steps[0].swing_shifts[-1][0] == t_b
    assert gait.continued_swing(walk, current) is walk  # not in flight
    other = dataclasses.replace(incoming, steps=(dataclasses.replace(landing, t_touchdown=f.t_touchdown + 0.1),)
                                + walk.steps[1:])
    assert gait.continued_swing(other, current) is other  # not the swing under way


def test_on_stance_leaves_a_foot_in_flight_where_it_lifted_from():
    walk = _walk()
    f = walk.steps[0]
    plan = dataclasses.replace(walk, t_start=f.t_lift + 0.1)
    mid_air = (0.1, -0.09, 0.04, 0.05)  # where the reference's swing foot is
    left = (walk.left.x, walk.left.y, walk.left.z, walk.left.yaw)
    assert gait.on_stance(plan, left, mid_air) is plan


def test_bad_swing_shifts_are_rejected():
    f = _walk().steps[0]
    with pytest.raises(ValueError):
        f.shifted_in_swing(f.t_lift - 0.01, 0.01, 0.0)  # before the lift-off
    with pytest.raises(ValueError):
        f.shifted_in_swing(f.t_touchdown, 0.01, 0.0)  # at the touchdown
    with pytest.raises(ValueError):
        f.shifted_in_swing(f.t_lift + 0.1, float("nan"), 0.0)
    later = f.shifted_in_swing(f.t_lift + 0.2, 0.01, 0.0)
    with pytest.raises(ValueError):
        later.shifted_in_swing(f.t_lift + 0.1, 0.01, 0.0)  # out of order
    with pytest.raises(ValueError):
        Footprint("r", 0.0, 0.0, 0.0, 1.0, 2.0, swing_shifts=((1.5, 0.1),))
