"""Tests of the arm's reach ellipsoid and its projection."""

from __future__ import annotations

import numpy as np
import pytest

from handwalk.kinematics import arm_reach
from handwalk.kinematics.arm_ik import ArmIkParams, solve_arm_ik_batch
from handwalk.kinematics.chain import arm_chain
from handwalk.model import robot

SEMI = np.asarray(arm_reach.REACH_SEMI_AXES_M)


def _rho(p, centre):
    return np.linalg.norm((p - centre) / SEMI, axis=-1)


def test_points_inside_are_unchanged_and_outside_land_on_the_surface_along_their_ray():
    rng = np.random.default_rng(3)
    centre = arm_reach.nominal_reach_centre_T("r")
    p = centre + rng.uniform(-0.5, 0.5, size=(2000, 3))
    q, moved = arm_reach.clamp_to_reach(p, centre)
    rho = _rho(p, centre)
    np.testing.assert_array_equal(moved, rho > 1.0)
    np.testing.assert_array_equal(q[~moved], p[~moved])
    np.testing.assert_allclose(_rho(q[moved], centre), 1.0, atol=1e-12)
    # Same direction from the centre in the scaled coordinates.
    u_p = (p[moved] - centre) / SEMI
    u_q = (q[moved] - centre) / SEMI
    np.testing.assert_allclose(u_q * rho[moved, None], u_p, atol=1e-12)


def test_the_projection_is_continuous_along_a_path():
    """A path sampled every 1 mm crossing the surface stays a path: no step
    of the projected one is longer than the scaled coordinates allow
    (|Δq| ≤ max(D)/min(D) |Δp|)."""
    centre = arm_reach.nominal_reach_centre_T("l")
    s = np.linspace(0.0, 1.0, 1001)[:, None]
    p = centre + (1 - s) * np.array([-0.4, 0.3, -0.2]) + s * np.array([0.3, -0.1, 0.4])
    q, moved = arm_reach.clamp_to_reach(p, centre)
    assert moved.any() and not moved.all()
    steps_p = np.linalg.norm(np.diff(p, axis=0), axis=1)
    steps_q = np.linalg.norm(np.diff(q, axis=0), axis=1)
    assert np.all(steps_q <= SEMI.max() / SEMI.min() * steps_p + 1e-12)


@pytest.mark.parametrize("side", ["l", "r"])
def test_the_arm_ik_reaches_the_whole_surface_at_the_nominal_orientation(side):
    """The ellipsoid is inside what the Eq. 7 arm IK reaches: directions
    spread over the sphere, mapped to the surface, are solved by continuation
    from the nominal point to within the IK's tolerance."""
    rng = np.random.default_rng(11)
    centre = arm_reach.nominal_reach_centre_T(side)
    q_nom = robot.nominal_joint_angles()[robot.ARM[side]]
    R_TH, p_TH = arm_chain(side).forward(q_nom)
    d = rng.normal(size=(40, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    targets = centre + d * SEMI
    params = ArmIkParams(max_iterations=50, position_tolerance=1e-5, rotation_tolerance=1e-4)
    for target in targets:
        q = np.tile(q_nom, (1, 1))
        for a in np.linspace(0.0, 1.0, 11)[1:]:
            sol = solve_arm_ik_batch(side, R_TH[None], (p_TH + a * (target - p_TH))[None], q, params)
            q = sol.q
        assert sol.ok[0], target
        assert sol.position_error[0] < 1e-4


def test_bad_semi_axes_are_refused():
    with pytest.raises(ValueError, match="semi_axes_m"):
        arm_reach.clamp_to_reach(np.zeros(3), np.zeros(3), (0.1, 0.0, 0.1))
    with pytest.raises(ValueError, match="side"):
        arm_reach.nominal_reach_centre_T("x")


def test_rotations_beyond_the_angle_turn_back_to_it_about_the_same_axis():
    from handwalk.kinematics.rotations import exp_so3, log_so3, rotation_angle

    rng = np.random.default_rng(5)
    R_TN = arm_reach.nominal_hand_rotation_T("r")
    w = rng.normal(size=(500, 3))
    w *= rng.uniform(0.0, 3.0, size=(500, 1)) / np.linalg.norm(w, axis=1, keepdims=True)
    R = np.einsum("ij,njk->nik", R_TN, exp_so3(w))
    out, turned = arm_reach.clamp_rotation(R, R_TN)
    angle = np.linalg.norm(w, axis=1)
    limit = arm_reach.REACH_ANGLE_RAD
    np.testing.assert_array_equal(turned, angle > limit)
    np.testing.assert_array_equal(out[~turned], R[~turned])
    relative = np.einsum("ji,njk->nik", R_TN, out[turned])
    np.testing.assert_allclose(rotation_angle(relative), limit, atol=1e-9)
    axis = log_so3(relative) / limit
    np.testing.assert_allclose(axis, w[turned] / angle[turned, None], atol=1e-9)
    with pytest.raises(ValueError, match="max_angle"):
        arm_reach.clamp_rotation(R, R_TN, 0.0)


def test_the_wrist_centre_is_where_the_three_wrist_axes_meet():
    """wrist_centre_T of the FK hand pose is the chain's wrist joint origin,
    at random arm angles (seeded), and the shoulder centre is its first
    joint's: the two points the arm's length is measured between."""
    rng = np.random.default_rng(7)
    for side in ("l", "r"):
        c = arm_chain(side)
        for q in rng.uniform(-1.0, 1.0, (20, 7)):
            R, p = c.forward(q)
            _, joints = c.joint_frames(q)
            np.testing.assert_allclose(arm_reach.wrist_centre_T(np.asarray(R), np.asarray(p)), joints[4], atol=1e-12)
            np.testing.assert_allclose(arm_reach.shoulder_centre_T(side), joints[0], atol=1e-12)


def test_the_lowering_brings_the_wrist_onto_the_reach_and_no_further():
    """For random wrist points (seeded) below and beside the shoulder, Δ =
    lowering_into_reach(d) is the least lowering: |d + Δẑ| = reach when Δ > 0
    (up to rounding), a point already within reach needs none, and a point
    beyond reach horizontally, or above the shoulder, gets none (lowering
    cannot help it)."""
    rng = np.random.default_rng(11)
    reach = arm_reach.WRIST_REACH_M
    d = rng.uniform([-0.5, -0.5, -0.6], [0.5, 0.5, 0.1], (2000, 3))
    delta = arm_reach.lowering_into_reach(d)
    lowered = d + delta[:, None] * np.array([0.0, 0.0, 1.0])
    horizontal = np.hypot(d[:, 0], d[:, 1])
    helped = delta > 0.0
    assert helped.any() and (~helped).any()
    np.testing.assert_allclose(np.linalg.norm(lowered[helped], axis=1), reach, atol=1e-12)
    assert np.all(d[helped, 2] < 0.0) and np.all(horizontal[helped] <= reach)
    within = np.linalg.norm(d, axis=1) <= reach
    assert np.all(delta[within] == 0.0)
    assert np.all(delta[horizontal > reach] == 0.0)
    # The least: a little less lowering leaves the wrist out of reach.
    short = d[helped] + (delta[helped] - 1e-6)[:, None] * np.array([0.0, 0.0, 1.0])
    assert np.all(np.linalg.norm(short, axis=1) > reach)
    with pytest.raises(ValueError):
        arm_reach.lowering_into_reach(d, reach=0.0)
