"""Closed-form leg IK: it inverts the leg's forward kinematics, Drake's included."""

from __future__ import annotations

import numpy as np
import pytest

from handwalk.kinematics import chain
from handwalk.kinematics.leg_ik import hip_centre, solve_leg_ik
from handwalk.kinematics.rotations import rot_x, rot_y, rot_z
from handwalk.model import robot, spec
from handwalk.model.plant import make_nominal_model

SIDES = spec.SIDES
TOL = 1e-9  # m and rad


def _limits(side):
    joints = [spec.JOINT_BY_NAME[f"{side}_{j}"] for j in spec.LEG_JOINTS]
    return np.array([j.lower for j in joints]), np.array([j.upper for j in joints])


def _random_leg_angles(side, n, seed):
    """Angles uniform inside the joint limits, knee at least 0.1 rad from straight."""
    rng = np.random.default_rng(seed)
    lo, hi = _limits(side)
    q = rng.uniform(lo, hi, (n, 6))
    q[:, 3] = rng.uniform(0.1, hi[3], n)
    return q


def _rotation_error(R_a, R_b):
    """Angle of R_a R_bᵀ (rad), accurate for tiny angles: ‖R_a − R_b‖_F / √2."""
    return np.linalg.norm(R_a - R_b, axis=(-2, -1)) / np.sqrt(2.0)


@pytest.fixture(scope="module")
def nominal():
    return make_nominal_model()


@pytest.mark.parametrize("side", SIDES)
def test_round_trip_through_chain_fk(side):
    """For 2000 random joint configurations, IK of the FK sole pose gives a
    configuration whose FK is the same pose to 1e-9 m and 1e-9 rad, and it is
    the configuration we started from (knee forward, rolls within ±π/2 is the
    unique branch containing the joint ranges)."""
    q = _random_leg_angles(side, 2000, seed=11)
    leg = chain.leg_chain(side)
    R_TF, p_TF = leg.forward(q)
    sol = solve_leg_ik(side, R_TF, p_TF)
    assert sol.q.shape == (2000, 6) and sol.reachable.shape == (2000,)
    assert sol.reachable.all()
    R2, p2 = leg.forward(sol.q)
    assert np.abs(p2 - p_TF).max() < TOL
    assert _rotation_error(R2, R_TF).max() < TOL
    assert np.abs(sol.q - q).max() < 1e-7


@pytest.mark.parametrize("side", SIDES)
def test_round_trip_through_drake_fk(side, nominal):
    """On the nominal MultibodyPlant, X_TF computed by Drake for random joint
    angles is reproduced by Drake from the IK solution, to 1e-9 m and rad."""
    plant, model, index = nominal.plant, nominal.model, nominal.index
    ctx = plant.CreateDefaultContext()
    torso = plant.GetFrameByName(spec.ROOT_LINK, model)
    sole = plant.GetFrameByName(f"{side}_sole", model)
    columns = index.q_joint[robot.LEG[side]]

    def drake_X_TF(q_leg):
        q = plant.GetPositions(ctx)
        q[columns] = q_leg
        plant.SetPositions(ctx, q)
        X = plant.CalcRelativeTransform(ctx, torso, sole)
        return X.rotation().matrix(), X.translation()

    for q_true in _random_leg_angles(side, 300, seed=12):
        R_TF, p_TF = drake_X_TF(q_true)
        sol = solve_leg_ik(side, R_TF, p_TF)
        assert sol.reachable
        R2, p2 = drake_X_TF(sol.q)
        assert np.abs(p2 - p_TF).max() < TOL
        assert _rotation_error(R2, R_TF) < TOL


@pytest.mark.parametrize("side", SIDES)
def test_nominal_standing_posture(side):
    """The sole straight under the hip at the nominal torso height gives the
    nominal standing leg angles of handwalk.model.robot."""
    drop = robot.NOMINAL_TORSO_HEIGHT
    p_TF = np.array([0.0, hip_centre(side)[1], -drop])
    sol = solve_leg_ik(side, np.eye(3), p_TF)
    assert sol.reachable
    np.testing.assert_allclose(sol.q, robot.nominal_joint_angles()[robot.LEG[side]], atol=1e-12)


@pytest.mark.parametrize("side", SIDES)
def test_single_sample_matches_batch(side):
    """The plain-float path for one sample and the array path agree, and a
    batch of any shape solves each sample independently."""
    q = _random_leg_angles(side, 60, seed=13)
    R_TF, p_TF = chain.leg_chain(side).forward(q)
    batch = solve_leg_ik(side, R_TF.reshape(3, 20, 3, 3), p_TF.reshape(3, 20, 3))
    assert batch.q.shape == (3, 20, 6)
    for i in range(60):
        one = solve_leg_ik(side, R_TF[i], p_TF[i])
        assert one.q.shape == (6,) and bool(one.reachable)
        assert np.abs(one.q - batch.q.reshape(60, 6)[i]).max() < 1e-13


@pytest.mark.parametrize("side", SIDES)
def test_unreachable_target_straightens_the_knee(side):
    """A sole beyond the leg's length is reported unreachable; the answer is
    finite, the knee straight and the leg aimed at the target (hip, ankle and
    target ankle centre are collinear); reachable samples in the same batch
    are unaffected."""
    rng = np.random.default_rng(14)
    n = 200
    direction = rng.normal(size=(n, 3))
    direction[:, 2] = -np.abs(direction[:, 2]) - 1.0  # mostly downwards
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    R_TF = rot_z(rng.uniform(-0.3, 0.3, n)) @ rot_y(rng.uniform(-0.3, 0.3, n)) @ rot_x(rng.uniform(-0.3, 0.3, n))
    distance = rng.uniform(0.61, 2.0, n)
    p_TA = hip_centre(side) + distance[:, None] * direction  # target ankle centre
    p_TF = p_TA - spec.ANKLE_TO_SOLE * R_TF[:, :, 2]
    q_ok = _random_leg_angles(side, 1, seed=15)
    R_ok, p_ok = chain.leg_chain(side).forward(q_ok)

    sol = solve_leg_ik(side, np.concatenate([R_TF, R_ok]), np.concatenate([p_TF, p_ok]))
    assert np.isfinite(sol.q).all()
    assert not sol.reachable[:n].any() and sol.reachable[n]
    assert np.abs(sol.q[:n, 3]).max() < 1e-12
    # The straight leg's ankle lies on the hip→target line, one leg length out.
    R_j, p_j = chain.leg_chain(side).joint_frames(sol.q[:n])
    p_ankle = p_j[:, 4]
    expected = hip_centre(side) + (spec.THIGH + spec.SHIN) * direction
    assert np.abs(p_ankle - expected).max() < 1e-9
    np.testing.assert_allclose(sol.q[n], q_ok[0], atol=1e-9)


def test_two_metre_target_single_sample():
    """The single-sample path is as safe: a target 2 m away is finite and
    unreachable."""
    sol = solve_leg_ik("l", np.eye(3), np.array([2.0, 0.5, -1.0]))
    assert not sol.reachable and np.isfinite(sol.q).all()


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_target_is_unreachable_and_finite(bad):
    """A NaN or infinite pose never yields NaN angles: q is zero and the
    sample is unreachable, in a batch and alone."""
    R_TF = np.broadcast_to(np.eye(3), (3, 3, 3)).copy()
    p_TF = np.array([[0.0, 0.09, -0.6], [0.0, 0.09, -0.6], [0.0, 0.09, -0.6]])
    R_TF[1, 0, 0] = bad
    p_TF[2, 2] = bad
    sol = solve_leg_ik("l", R_TF, p_TF)
    assert np.isfinite(sol.q).all()
    assert sol.reachable.tolist() == [True, False, False]
    assert (sol.q[1:] == 0.0).all()
    one = solve_leg_ik("l", R_TF[1], p_TF[1])
    assert not one.reachable and (one.q == 0.0).all()


def test_bad_arguments_raise_value_error():
    """Bad sides and shapes are caught with a one-line ValueError."""
    with pytest.raises(ValueError, match="side"):
        solve_leg_ik("left", np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="R_TF"):
        solve_leg_ik("l", np.eye(4), np.zeros(3))
    with pytest.raises(ValueError, match="broadcast"):
        solve_leg_ik("l", np.zeros((4, 3, 3)), np.zeros((5, 3)))


def test_float_leg_chain_matches_the_array_chain():
    """The axis-chain kernel that the 1 kHz ticks run equals Chain.forward."""
    from handwalk.kinematics.chain import leg_axis_chain, leg_chain

    rng = np.random.default_rng(5)
    for side in "lr":
        for _ in range(20):
            q = rng.uniform(-0.5, 0.5, 6)
            R, p = leg_axis_chain(side).forward_one(q)
            R2, p2 = leg_chain(side).forward(q)
            np.testing.assert_allclose(R, R2, atol=1e-14)
            np.testing.assert_allclose(p, p2, atol=1e-14)
