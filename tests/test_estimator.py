"""The dead-reckoning estimator system (handwalk.systems.estimator)."""

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix, RollPitchYaw

from handwalk.kinematics.dead_reckoning import (
    footprint_of,
    quaternion_rotation,
    sole_in_torso,
    support_after,
    torso_from_support,
)
from handwalk.model import robot
from handwalk.scenarios.posture import initial_posture
from handwalk.systems.estimator import CODE_SIDE, LIFTOFF_N, TOUCHDOWN_N, DeadReckoningEstimator
from handwalk.systems.hand_pose_vector import pack_pose


def _reference_update(q, wxyz, forces, support, footprints, contact=(True, True)):
    """The estimator's update written out with the array functions and
    Drake's quaternion."""
    R_WT = Quaternion(wxyz / np.linalg.norm(wxyz)).rotation()
    footprints = footprints.copy()
    soles = {s: sole_in_torso(s, q[robot.LEG[s]]) for s in CODE_SIDE}
    new, contact, _ = support_after(support, contact, forces[0], forces[1], TOUCHDOWN_N, LIFTOFF_N)
    if new != support:
        p_WT = torso_from_support(R_WT, footprints[CODE_SIDE.index(support)], soles[support][1])
        footprints[CODE_SIDE.index(new)] = footprint_of(R_WT, p_WT, *soles[new])
    k = CODE_SIDE.index(new)
    p_WT = torso_from_support(R_WT, footprints[k], soles[new][1])
    footprints[1 - k] = footprint_of(R_WT, p_WT, *soles[CODE_SIDE[1 - k]])
    return pack_pose(R_WT, p_WT), new, footprints, contact


def test_quaternion_rotation_matches_drake_for_unnormalized_readings():
    rng = np.random.default_rng(21)
    for _ in range(200):
        wxyz = rng.normal(size=4) * rng.uniform(0.5, 2.0)
        expected = Quaternion(wxyz / np.linalg.norm(wxyz)).rotation()
        np.testing.assert_allclose(np.reshape(quaternion_rotation(wxyz.tolist()), (3, 3)), expected, atol=1e-14)
    assert np.isnan(quaternion_rotation([0.0, 0.0, 0.0, 0.0])).all()


def test_updates_follow_the_dead_reckoning_functions_through_touchdowns():
    """Tick by tick, with random leg angles, IMU attitudes and foot forces
    that switch the support foot now and then, the estimator's state is what
    the array functions of handwalk.kinematics.dead_reckoning give."""
    posture = initial_posture()
    X = posture.X_WT
    est = DeadReckoningEstimator(posture.footprints, pack_pose(X.rotation().matrix(), X.translation()))
    context = est.CreateDefaultContext()
    rng = np.random.default_rng(22)
    support, footprints = "l", posture.footprints.copy()
    switches = 0
    contact = (True, True)
    for tick in range(300):
        q = posture.joints + rng.normal(0.0, 0.05, robot.NUM_JOINTS)
        R = RotationMatrix(RollPitchYaw(rng.normal(0.0, 0.05, 3))).multiply(X.rotation())
        wxyz = R.ToQuaternion().wxyz() * rng.uniform(0.99, 1.01)
        forces = rng.uniform(0.0, 500.0, 2)
        est.GetInputPort("joint_positions").FixValue(context, q)
        est.GetInputPort("imu_orientation").FixValue(context, wxyz)
        est.GetInputPort("foot_forces").FixValue(context, forces)
        context.SetTime(0.2 * tick)  # ticks far apart: every lifted foot has swung (MIN_SWING_S)
        context.SetDiscreteState(est.EvalUniquePeriodicDiscreteUpdate(context))
        pose, new, footprints, contact = _reference_update(q, wxyz, forces, support, footprints, contact)
        switches += new != support
        support = new
        np.testing.assert_allclose(est.GetOutputPort("torso_pose").Eval(context), pose, atol=1e-12)
        assert CODE_SIDE[int(est.GetOutputPort("support").Eval(context)[0])] == support
        np.testing.assert_allclose(est.GetOutputPort("footprints").Eval(context), footprints.reshape(6), atol=1e-12)
    assert switches > 10


def test_a_landing_bounce_is_not_a_step():
    """Standing on the left, the right foot leaves the ground and lands: a
    swing of 0.3 s counts one touchdown; the same foot lifting for 30 ms
    right after (a bounce) and landing again counts none; a swing of 0.12 s
    counts again."""
    posture = initial_posture()
    X = posture.X_WT
    est = DeadReckoningEstimator(posture.footprints, pack_pose(X.rotation().matrix(), X.translation()))
    context = est.CreateDefaultContext()
    est.GetInputPort("joint_positions").FixValue(context, posture.joints)
    est.GetInputPort("imu_orientation").FixValue(context, X.rotation().ToQuaternion().wxyz())
    dt = 1e-3

    def run(t0, t1, right_n):
        est.GetInputPort("foot_forces").FixValue(context, [550.0 - right_n, right_n])
        for tick in range(round(t0 / dt), round(t1 / dt)):
            context.SetTime(tick * dt)
            context.SetDiscreteState(est.EvalUniquePeriodicDiscreteUpdate(context))
        return int(est.GetOutputPort("touchdowns").Eval(context)[0])

    assert run(0.0, 0.1, 275.0) == 0  # double support
    assert run(0.1, 0.4, 0.0) == 0  # the right foot swings for 0.3 s ...
    assert run(0.4, 0.5, 275.0) == 1  # ... and lands: one step
    assert run(0.5, 0.53, 0.0) == 1  # a 30 ms bounce ...
    assert run(0.53, 0.6, 275.0) == 1  # ... and its landing: no step
    # The support went to the left foot, which stood through the bounce.
    assert CODE_SIDE[int(est.GetOutputPort("support").Eval(context)[0])] == "l"
    assert run(0.6, 0.72, 0.0) == 1  # a swing just over MIN_SWING_S (0.1 s) ...
    assert run(0.72, 0.8, 275.0) == 2  # ... is a step again
