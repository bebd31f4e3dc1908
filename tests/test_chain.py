"""The compiled coordinate-axis chain kernel is the chains' forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from handwalk.kinematics import chain


@pytest.mark.parametrize("make", [chain.arm_chain, chain.leg_chain])
@pytest.mark.parametrize("side", ["l", "r"])
def test_the_axis_chain_kernel_is_the_chains_forward_kinematics_and_jacobian(make, side):
    """axis_chain_frames gives the chain's tip pose (Chain.forward, the
    product of rigid transforms) and, from its joint axes and origins, the
    geometric Jacobian (Chain.jacobian), to rounding, on seeded random
    angles over ±3 rad."""
    c = make(side)
    a = chain.AxisChain.of(c)
    rng = np.random.default_rng(11)
    for q in rng.uniform(-3.0, 3.0, (50, a.size)):
        R9, p, axes, origins = a.frames(q)
        R_ref, p_ref, J_ref = c.jacobian(q)
        np.testing.assert_allclose(R9.reshape(3, 3), R_ref, atol=1e-12)
        np.testing.assert_allclose(p, p_ref, atol=1e-12)
        np.testing.assert_allclose(axes.T, J_ref[:3], atol=1e-12)
        np.testing.assert_allclose(np.cross(axes, p - origins).T, J_ref[3:], atol=1e-12)


@pytest.mark.parametrize("side", ["l", "r"])
def test_arm_chain_is_drakes_forward_kinematics_to_1e_9(side):
    """The numpy arm chain gives Drake's X_T,{side}_hand_tcp (the torso to
    the hand's tool centre point, from the nominal MultibodyPlant) to 1e-9 m
    and 1e-9 in every rotation entry, over seeded random postures spanning
    each joint's whole range: both compute the same product of rigid
    transforms in double precision, so they differ by rounding alone
    (about 1e-16 per factor)."""
    from handwalk.model import robot, spec
    from handwalk.model.plant import make_nominal_model

    nominal = make_nominal_model()
    plant, model = nominal.plant, nominal.model
    ctx = plant.CreateDefaultContext()
    torso = plant.GetFrameByName(spec.ROOT_LINK, model)
    tcp = plant.GetFrameByName(f"{side}_hand_tcp", model)
    joints = [spec.JOINT_BY_NAME[f"{side}_{j}"] for j in spec.ARM_JOINTS]
    lower = np.array([j.lower for j in joints])
    upper = np.array([j.upper for j in joints])
    rng = np.random.default_rng(2024 if side == "l" else 2025)
    Q = rng.uniform(lower, upper, (200, len(joints)))
    R, p = chain.arm_chain(side).forward(Q)
    for k, q_arm in enumerate(Q):
        q = plant.GetPositions(ctx)
        q[nominal.index.q_joint[robot.ARM[side]]] = q_arm
        plant.SetPositions(ctx, q)
        X = plant.CalcRelativeTransform(ctx, torso, tcp)
        np.testing.assert_allclose(p[k], X.translation(), rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(R[k], X.rotation().matrix(), rtol=0.0, atol=1e-9)


@pytest.mark.parametrize("side", ["l", "r"])
def test_hand_marker_in_torso_is_drakes_forward_kinematics_to_1e_9(side):
    """p_TM of the hand marker (vision.head_geometry, through the arm's
    compiled chain) is Drake's X_T,{side}_hand · P_HM on the nominal
    MultibodyPlant to 1e-9 m, over seeded random whole-body postures (the
    other joints must not matter): the same product of rigid transforms,
    apart by rounding alone."""
    from handwalk.model import robot, spec
    from handwalk.model.plant import make_nominal_model
    from handwalk.vision.head_geometry import P_HM, hand_marker_in_torso

    nominal = make_nominal_model()
    plant, model = nominal.plant, nominal.model
    ctx = plant.CreateDefaultContext()
    torso = plant.GetFrameByName(spec.ROOT_LINK, model)
    hand = plant.GetFrameByName(f"{side}_hand", model)
    rng = np.random.default_rng(77 if side == "l" else 78)
    lower = np.array([j.lower for j in (spec.JOINT_BY_NAME[n] for n in spec.ACTUATED_JOINTS)])
    upper = np.array([j.upper for j in (spec.JOINT_BY_NAME[n] for n in spec.ACTUATED_JOINTS)])
    for _ in range(50):
        joints = rng.uniform(lower, upper)
        q = plant.GetPositions(ctx)
        q[nominal.index.q_joint] = joints
        plant.SetPositions(ctx, q)
        expected = plant.CalcRelativeTransform(ctx, torso, hand) @ P_HM
        np.testing.assert_allclose(hand_marker_in_torso(joints, side), expected, rtol=0.0, atol=1e-9)
