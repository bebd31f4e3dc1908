"""Dead reckoning from the support foot (handwalk.kinematics.dead_reckoning)."""

import dataclasses

import numpy as np
import pytest

from handwalk.kinematics.chain import leg_axis_chain
from handwalk.kinematics.dead_reckoning import (
    LegFloats,
    footprint_of,
    sole_in_torso,
    sole_in_torso_scalar,
    support_after,
    torso_from_support,
)
from handwalk.kinematics.rotations import rot_z
from handwalk.model import robot


def test_closed_form_leg_kinematics_matches_the_chain():
    """The estimator's closed-form sole pose equals the serial chain's (the
    array forward kinematics checked against Drake), to rounding, over the
    joint range and beyond, for both legs; negative axis signs are honoured."""
    rng = np.random.default_rng(12)
    for side in robot.LEG:
        for _ in range(200):
            q = rng.uniform(-2.0, 2.0, 6)
            R_TS, p_TS = sole_in_torso(side, q)
            R9, p = sole_in_torso_scalar(side, q.tolist())
            np.testing.assert_allclose(np.reshape(R9, (3, 3)), R_TS, rtol=0, atol=1e-14)
            np.testing.assert_allclose(p, p_TS, rtol=0, atol=1e-14)
    chain = leg_axis_chain("l")
    flipped = dataclasses.replace(chain, axis_sign=(-1.0, 1.0, -1.0, -1.0, -1.0, 1.0))
    q = rng.uniform(-1.0, 1.0, 6).tolist()
    for closed_form, chained in zip(LegFloats.of(flipped).forward(q), flipped.forward_floats(q)):
        np.testing.assert_allclose(closed_form, chained, rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="not a yaw-roll-pitch hip"):
        LegFloats.of(dataclasses.replace(chain, axis=(2, 0, 1, 1, 0, 1)))


def test_torso_pose_round_trips_through_the_support_footprint():
    """A torso placed anywhere over a flat support foot is recovered exactly
    from the footprint, the IMU orientation and the leg encoders."""
    rng = np.random.default_rng(11)
    q = robot.nominal_joint_angles()
    for _ in range(50):
        legs = q[robot.LEG["l"]] + rng.uniform(-0.1, 0.1, 6)
        R_TS, p_TS = sole_in_torso("l", legs)
        # Choose the torso orientation so that the sole is flat (R_WS = Rz).
        yaw = rng.uniform(-np.pi, np.pi)
        R_WT = rot_z(yaw) @ R_TS.T
        p_WS = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), 0.0])
        p_WT = p_WS - R_WT @ p_TS
        fp = footprint_of(R_WT, p_WT, R_TS, p_TS)
        np.testing.assert_allclose(fp, [p_WS[0], p_WS[1], yaw], atol=1e-12)
        np.testing.assert_allclose(torso_from_support(R_WT, fp, p_TS), p_WT, atol=1e-12)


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
