"""Dead reckoning from the support foot (handwalk.kinematics.dead_reckoning)."""

import math

import numpy as np
import pytest

from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RollPitchYaw, RotationMatrix

from handwalk.kinematics.dead_reckoning import (
    footprint_of_pose,
    mean_pose,
    place_feet,
    sole_in_torso,
    sole_in_world,
    support_after,
    torso_from_sole,
)
from handwalk.model import robot
from handwalk.model.spec import sole_contact_box


def test_the_estimators_leg_kinematics_is_the_chains():
    """The estimator's sole pose (the compiled axis-chain kernel, which its
    tick runs) equals the serial chain's product of rigid transforms
    (checked against Drake in test_chain), to rounding, over the joint range
    and beyond, for both legs."""
    from handwalk.kinematics.chain import leg_chain

    rng = np.random.default_rng(12)
    for side in robot.LEG:
        for _ in range(200):
            q = rng.uniform(-2.0, 2.0, 6)
            R_TS, p_TS = leg_chain(side).forward(q)
            R, p = sole_in_torso(side, q)
            np.testing.assert_allclose(R, R_TS, rtol=0, atol=1e-14)
            np.testing.assert_allclose(p, p_TS, rtol=0, atol=1e-14)


def test_torso_pose_round_trips_through_a_tilted_support_sole():
    """A torso anywhere over a support sole of any pose (tilted, raised) is
    recovered exactly from the sole pose, the attitude and the leg encoders,
    and the sole pose is what the chain puts there (numpy matrix products as
    the reference)."""
    rng = np.random.default_rng(11)
    q = robot.nominal_joint_angles()
    for _ in range(50):
        legs = q[robot.LEG["l"]] + rng.uniform(-0.1, 0.1, 6)
        R_TS, p_TS = sole_in_torso("l", legs)
        R_WT = RollPitchYaw(*rng.uniform(-0.2, 0.2, 2), rng.uniform(-np.pi, np.pi)).ToRotationMatrix().matrix()
        p_WT = rng.uniform(-2, 2, 3)
        R_WS, p_WS = sole_in_world(R_WT.ravel().tolist(), p_WT.tolist(), R_TS.ravel().tolist(), p_TS.tolist())
        np.testing.assert_allclose(np.reshape(R_WS, (3, 3)), R_WT @ R_TS, atol=1e-14)
        np.testing.assert_allclose(p_WS, p_WT + R_WT @ p_TS, atol=1e-14)
        np.testing.assert_allclose(torso_from_sole(R_WT.ravel().tolist(), p_WS, p_TS.tolist()), p_WT, atol=1e-12)
        R = R_WT @ R_TS
        assert footprint_of_pose(R.ravel().tolist(), p_WS) == pytest.approx(
            (p_WS[0], p_WS[1], math.atan2(R[1, 0], R[0, 0])))


def test_mean_pose_is_the_mean_position_and_the_nearest_rotation():
    """The mean of poses scattered by 1 mrad about a tilted sole: the
    position is the arithmetic mean; the rotation is orthonormal to 1e-15 and
    within O(δ²) of the rotation of the mean rotation vector."""
    rng = np.random.default_rng(13)
    R0 = RollPitchYaw(0.05, -0.05, 1.0).ToRotationMatrix()
    total, rotations, positions = [0.0] * 12, [], []
    for _ in range(200):
        R = R0 @ RotationMatrix(RollPitchYaw(*rng.normal(0.0, 1e-3, 3)))
        p = rng.normal(0.0, 1e-3, 3) + [0.1, 0.2, 0.01]
        rotations.append(R), positions.append(p)
        total = [a + b for a, b in zip(total, [*R.matrix().ravel(), *p])]
    R_mean, p_mean = mean_pose(total, 200.0)
    np.testing.assert_allclose(p_mean, np.mean(positions, axis=0), atol=1e-15)
    R_mean = np.reshape(R_mean, (3, 3))
    np.testing.assert_allclose(R_mean @ R_mean.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(R_mean) == pytest.approx(1.0, abs=1e-15)
    vectors = [R0.inverse().multiply(R).ToAngleAxis() for R in rotations]
    mean_vector = np.mean([v.axis() * v.angle() for v in vectors], axis=0)
    expected = R0.matrix() @ RotationMatrix(AngleAxis(np.linalg.norm(mean_vector),
                                                      mean_vector / np.linalg.norm(mean_vector))).matrix()
    assert np.abs(R_mean - expected).max() < 1e-5  # δ² = 1e-6 per sample, a few of them
    with pytest.raises(ValueError, match="at least one"):
        mean_pose(total, 0.0)


def _pose(x: float, y: float, z: float = 0.0) -> list[float]:
    return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, x, y, z]


def test_a_landed_foot_is_averaged_over_double_support_then_frozen():
    """The torso over the left foot; the right lands at a pose the chain
    reports with alternating errors of ±1 mm: while the left stands, the
    torso is placed from the left and the right's pose is the mean of the
    chain's estimates so far; when the left lifts, the right is frozen at
    that mean and places the torso."""
    R_WT = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    I9 = R_WT
    left_in_T = (I9, (0.0, 0.09, -0.68))
    poses = [_pose(0.0, 0.09), _pose(0.1, -0.09, 0.0)]
    fixed, sums, counts = [True, False], [[0.0] * 12, [0.0] * 12], [0.0, 0.0]
    contact = (True, False)
    offsets = []
    for k in range(10):
        e = 1e-3 if k % 2 == 0 else -1e-3
        offsets.append(e)
        right_in_T = (I9, (0.2 + e, -0.09, -0.68))
        now = (True, True)
        p_WT, poses, fixed, sums, counts, anchor = place_feet(
            R_WT, (left_in_T, right_in_T), contact, now, 1, poses, fixed, sums, counts)
        contact = now
        np.testing.assert_allclose(p_WT, (0.0, 0.0, 0.68), atol=1e-15)  # from the standing left foot
        assert poses[1][9] == pytest.approx(0.2 + np.mean(offsets), abs=1e-15)
        assert not fixed[1] and counts[1] == k + 1
    # The left lifts: the right is frozen at its mean and places the torso.
    right_in_T = (I9, (0.2, -0.09, -0.68))
    p_WT, poses, fixed, sums, counts, anchor = place_feet(
        R_WT, (left_in_T, right_in_T), contact, (False, True), 1, poses, fixed, sums, counts)
    assert fixed == [False, True] and anchor == 1
    assert poses[1][9] == pytest.approx(0.2, abs=1e-15)  # the ±1 mm averaged out
    np.testing.assert_allclose(p_WT, (0.0, 0.0, 0.68), atol=1e-15)
    # The lifted left foot now follows the chain every tick.
    assert poses[0][9:12] == pytest.approx([0.0, 0.09, 0.0])


def test_support_switches_at_touchdown_with_hysteresis():
    """With thresholds of 150 N (down) and 30 N (up), the support moves to
    the other foot when it touches down, and only then."""
    on, off = 150.0, 30.0
    both = (True, True)
    # Double support with the load shared: no switch, however it shifts.
    assert support_after("l", both, 300.0, 250.0, on, off) == ("l", both, False)
    assert support_after("l", both, 200.0, 350.0, on, off) == ("l", both, False)
    # The support (left) foot lifts while the right stands: support moves.
    assert support_after("l", both, 10.0, 540.0, on, off) == ("r", (False, True), False)
    # The right foot lifts: left keeps the support.
    assert support_after("l", both, 540.0, 10.0, on, off) == ("l", (True, False), False)
    # In swing, a light touch (100 N) is not yet a touchdown ...
    assert support_after("l", (True, False), 440.0, 100.0, on, off) == ("l", (True, False), False)
    # ... a loaded one is.
    assert support_after("l", (True, False), 300.0, 240.0, on, off) == ("r", (True, True), True)
    # Both feet coming down together from no contact is no step.
    assert support_after("l", (False, False), 300.0, 240.0, on, off) == ("l", (True, True), False)
    # A foot landing again before it has swung (a bounce) is no step either,
    # and the support stays where it is.
    assert support_after("l", (True, False), 300.0, 240.0, on, off, swung=(True, False)) == ("l", both, False)


def test_feet_laid_onto_a_ground_plane_stand_flat_on_it():
    """On level ground a planned foot is its own pose; on a tilted plane the
    sole's z axis is the plane's normal, its origin on the plane at the
    planned x, y (plus the lift along world z), its x axis heading within
    the plane as planned (to first order); the plane of a sole is recovered;
    the mean of nearly equal planes is their common plane."""
    from handwalk.kinematics.ground import (
        LEVEL_GROUND, check_ground_plane, foot_on_ground, ground_height, ground_plane_of_sole, lay_on_plane,
        level_within, mean_plane, tilt_to_normal)

    R, p = foot_on_ground(LEVEL_GROUND, 0.3, -0.1, 0.02, 0.4)
    np.testing.assert_allclose(np.reshape(R, (3, 3)), RollPitchYaw(0, 0, 0.4).ToRotationMatrix().matrix(), atol=1e-15)
    assert p == pytest.approx((0.3, -0.1, 0.02))
    rng = np.random.default_rng(14)
    for _ in range(50):
        R_WG = RollPitchYaw(*rng.uniform(-0.1, 0.1, 2), 0.0).ToRotationMatrix().matrix()
        n = R_WG[:, 2]
        d = rng.uniform(-0.05, 0.05)
        plane = check_ground_plane((*n, d))
        T = np.reshape(tilt_to_normal(n), (3, 3))
        np.testing.assert_allclose(T @ T.T, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(T[:, 2], n, atol=1e-15)
        x, y, yaw = *rng.uniform(-0.5, 0.5, 2), rng.uniform(-1, 1)
        R, p = foot_on_ground(plane, x, y, 0.0, yaw)
        R = np.reshape(R, (3, 3))
        np.testing.assert_allclose(R[:, 2], n, atol=1e-14)
        assert n @ np.asarray(p) == pytest.approx(d, abs=1e-14) and p[:2] == pytest.approx((x, y))
        assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(yaw, abs=0.01)
        np.testing.assert_allclose(ground_plane_of_sole(R.ravel().tolist(), p), (*n, d), atol=1e-14)
        lifted = foot_on_ground(plane, x, y, 0.04, yaw)[1]
        assert lifted[2] - ground_height(plane, x, y) == pytest.approx(0.04)
        np.testing.assert_allclose(mean_plane([3 * v for v in plane], 3.0), plane, atol=1e-15)
        # A pose already flat on the plane stays; a tilted one is laid flat
        # with its heading (x axis in the plane) and its x, y kept.
        R_flat, p_flat = lay_on_plane(plane, R.ravel().tolist(), p)
        np.testing.assert_allclose(np.reshape(R_flat, (3, 3)), R, atol=1e-14)
        assert p_flat == pytest.approx(p, abs=1e-14)
        tilted = R @ RollPitchYaw(*rng.normal(0.0, 0.01, 3)).ToRotationMatrix().matrix()
        R_flat, p_flat = lay_on_plane(plane, tilted.ravel().tolist(), (x, y, 0.3))
        R_flat = np.reshape(R_flat, (3, 3))
        np.testing.assert_allclose(R_flat @ R_flat.T, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(R_flat[:, 2], n, atol=1e-14)
        x_axis = tilted[:, 0] - (tilted[:, 0] @ n) * n
        np.testing.assert_allclose(R_flat[:, 0], x_axis / np.linalg.norm(x_axis), atol=1e-14)
        assert n @ np.asarray(p_flat) == pytest.approx(d, abs=1e-14) and p_flat[:2] == pytest.approx((x, y))
    with pytest.raises(ValueError, match="point up"):
        check_ground_plane((1.0, 0.0, 0.0, 0.0))
    # Within the angle a plane is taken as level, at its height over the origin.
    n = (0.0, math.sin(0.01), math.cos(0.01))
    assert level_within((*n, 0.02), 0.017) == pytest.approx((0.0, 0.0, 1.0, 0.02 / n[2]))
    assert level_within((*n, 0.02), 0.005) == (*n, 0.02)


def test_torso_position_noise_is_the_encoder_noise_through_the_leg_chain():
    """Seeded Monte Carlo: the sole position in the torso frame, computed by
    the leg chain at the nominal posture with 0.2 mrad of white noise on
    each of the six joints, spreads along each torso axis with σ_q ‖J_i‖;
    the largest of the three is torso_position_noise (20000 samples: the
    standard deviation's own relative error is 1/√(2N) = 0.5 %)."""
    from handwalk.kinematics.chain import leg_chain
    from handwalk.kinematics.dead_reckoning import torso_position_noise
    from handwalk.model import robot as robot_model

    q0 = robot_model.nominal_joint_angles()[robot_model.LEG["l"]]
    rng = np.random.default_rng(17)
    sigma_q = 2e-4
    q = q0 + rng.normal(0.0, sigma_q, (20000, 6))
    _, p = leg_chain("l").forward(q)
    spread = p.std(axis=0)
    assert torso_position_noise(sigma_q, q0) == pytest.approx(spread.max(), rel=0.03)
    assert torso_position_noise(0.0, q0) == 0.0
    with pytest.raises(ValueError, match="encoder_sigma"):
        torso_position_noise(-1.0, q0)


#: The soles' contact area in the sole frame (m), which the estimator clamps the CoPs into.
_BOX = sole_contact_box()


def _rolling_foot(rng, pivot_S, ticks):
    """A left sole, level at a random place and heading, then rocking onto
    and spinning about the point ``pivot_S`` of its sole (m, sole frame):
    pitch to 5°, roll to 2° and yaw to 4° over ``ticks`` ticks, while the
    torso sways and turns above it. Yields (R_WT, p_WT, R_WS, p_WS) per
    tick, the ground truth."""
    R0 = RotationMatrix.MakeZRotation(rng.uniform(-np.pi, np.pi)).matrix()
    p0 = np.array([*rng.uniform(-1.0, 1.0, 2), 0.0])
    c_W = p0 + R0 @ np.array([*pivot_S, 0.0])  # the contact point: it never moves
    for k in range(ticks + 1):
        s = k / ticks
        turn = RollPitchYaw(math.radians(2.0) * s, math.radians(5.0) * s, math.radians(4.0) * s).ToRotationMatrix()
        R_WS = turn.matrix() @ R0
        p_WS = c_W - R_WS @ np.array([*pivot_S, 0.0])
        R_WT = RollPitchYaw(*(0.05 * np.sin(np.array([3.0, 5.0, 2.0]) * s))).ToRotationMatrix().matrix() @ R0
        p_WT = p_WS + np.array([0.02 * np.sin(4.0 * s), 0.09 + 0.01 * s, 0.68])
        yield R_WT, p_WT, R_WS, p_WS


@pytest.mark.parametrize("pivot", [(_BOX[1], 0.0), (_BOX[1], _BOX[2]), (_BOX[0], 0.03), (0.06, _BOX[3])],
                         ids=["toe", "toe_corner", "heel", "outer_edge"])
def test_a_foot_rolling_about_its_cop_keeps_the_torso_exact(pivot):
    """A standing foot rocks onto its toe, heel or edge and spins about it
    (:func:`_rolling_foot`), the F/T reading the CoP at that point (pushed
    1 cm outside the sole by noise, which the clamp removes): the torso
    placed about the CoP is the true one to rounding at every tick, and the
    sole pose is the true one; the flat-foot rule, which keeps the landed
    pose, is centimetres off by the end."""
    rng = np.random.default_rng(17)
    truth = list(_rolling_foot(rng, pivot, 200))
    R_WT, p_WT, R_WS, p_WS = truth[0]
    start = [[*R_WS.ravel(), *p_WS], _pose(0.0, -0.09)]
    right_in_T = (tuple(np.eye(3).ravel()), (0.0, -0.18, -0.6))  # in the air
    # The reading: a coordinate on the sole's edge read 1 cm beyond it.
    beyond = [(v + 0.01 if v == _BOX[2 * i + 1] else v - 0.01 if v == _BOX[2 * i] else v) for i, v in enumerate(pivot)]
    measured = tuple(beyond)
    for cops in ((measured, (0.0, 0.0)), None):
        poses, fixed, sums, counts = [list(p) for p in start], [True, False], [[0.0] * 12] * 2, [0.0, 0.0]
        for R_WT, p_WT, R_WS, p_WS in truth:
            R_TS, p_TS = R_WT.T @ R_WS, R_WT.T @ (p_WS - p_WT)
            p_est, poses, fixed, sums, counts, anchor = place_feet(
                R_WT.ravel().tolist(), ((tuple(R_TS.ravel()), tuple(p_TS)), right_in_T), (True, False),
                (True, False), 0, poses, fixed, sums, counts, cops=cops, contact_box=_BOX, edge_margin=0.01)
            assert anchor == 0
            if cops is not None:
                np.testing.assert_allclose(p_est, p_WT, rtol=0, atol=1e-12)
                np.testing.assert_allclose(poses[0][:9], R_WS.ravel(), rtol=0, atol=1e-14)
                np.testing.assert_allclose(poses[0][9:], p_WS, rtol=0, atol=1e-12)
        if cops is None:
            assert np.linalg.norm(np.subtract(p_est, p_WT)) > 5e-3


@pytest.mark.parametrize("cop, rolls", [((_BOX[1] - 0.005, -0.03), True), ((0.08, -0.03), False)],
                         ids=["cop_near_the_toe", "cop_inside"])
def test_a_standing_foot_under_a_noisy_attitude_keeps_its_contact_point(cop, rolls):
    """A foot that stands still under a fixed CoP while the attitude
    estimate carries 2 mrad of white noise a tick. With the CoP 5 mm from
    the toe edge (within the 1 cm margin) the foot rolls: each tick its pose
    turns to the noisy orientation about the CoP, so the contact point stays
    where it was to rounding over 5000 ticks and the sole origin moves by no
    more than the rotation's error times the CoP's offset: no random walk.
    With the CoP further in the foot stands flat and keeps its pose
    exactly."""
    rng = np.random.default_rng(23)
    pose = _pose(0.3, 0.09)
    c_W = np.array(pose[9:]) + np.reshape(pose[:9], (3, 3)) @ np.array([*cop, 0.0])
    p_TS = np.array([0.0, 0.09, -0.68])  # the torso straight above, upright
    poses, fixed, sums, counts = [pose, _pose(0.3, -0.09)], [True, False], [[0.0] * 12] * 2, [0.0, 0.0]
    air = (tuple(np.eye(3).ravel()), (0.0, -0.18, -0.6))
    largest = 0.0
    for _ in range(5000):
        theta = rng.normal(0.0, 2e-3, 3)
        R_err = RotationMatrix(AngleAxis(np.linalg.norm(theta), theta / np.linalg.norm(theta))).matrix()
        _, poses, fixed, sums, counts, _ = place_feet(
            R_err.ravel().tolist(), ((tuple(np.eye(3).ravel()), tuple(p_TS)), air), (True, False), (True, False),
            0, poses, fixed, sums, counts, cops=(cop, (0.0, 0.0)), contact_box=_BOX, edge_margin=0.01)
        if not rolls:
            assert poses[0] == pose
            continue
        R_WS = np.reshape(poses[0][:9], (3, 3))
        np.testing.assert_allclose(np.array(poses[0][9:]) + R_WS @ np.array([*cop, 0.0]), c_W, rtol=0, atol=1e-12)
        largest = max(largest, float(np.linalg.norm(np.array(poses[0][9:]) - pose[9:])))
    # |(I − R_err) c| ≤ |θ| |c|: 5000 draws of |θ| stay under 6σ√3.
    assert largest < 6.0 * 2e-3 * math.sqrt(3.0) * math.hypot(*cop)
    assert largest > 0.0 or not rolls
