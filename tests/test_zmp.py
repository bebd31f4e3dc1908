"""Tests of the multibody ZMP (Eq. 1) against Drake's inverse dynamics."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import MultibodyForces

from handwalk.model import robot
from handwalk.model.plant import make_nominal_model
from handwalk.walking.zmp import GRAVITY, multibody_zmp, whole_body_zmp

DT = 0.005


def _dynamic_trajectory(t: np.ndarray, seed: int = 7):
    """A whole-body motion with analytic derivatives: the torso sways,
    bobs and yaws, every joint oscillates about the nominal posture, and the
    arms swing widely. Returns (yaw, p_WT, q) with first and second time
    derivatives, each as (value, d/dt, d²/dt²)."""
    rng = np.random.default_rng(seed)
    n = robot.NUM_JOINTS
    amp = rng.uniform(0.05, 0.25, n)
    for s in "lr":
        amp[robot.ARM[s][:4]] = rng.uniform(0.4, 0.7, 4)  # arm swing
    amp[robot.GRIPPER["l"]] = amp[robot.GRIPPER["r"]] = 0.01
    freq = rng.uniform(0.6, 1.6, n) * 2 * np.pi
    phase = rng.uniform(0, 2 * np.pi, n)
    q0 = robot.nominal_joint_angles()
    arg = freq * t[:, None] + phase
    q = q0 + amp * np.sin(arg)
    qd = amp * freq * np.cos(arg)
    qdd = -amp * freq**2 * np.sin(arg)

    # Torso: sway in x, y, bob in z, and yaw.
    A = np.array([0.05, 0.06, 0.02])
    W = np.array([1.1, 0.9, 2.3]) * 2 * np.pi
    p = np.array([0.0, 0.0, robot.NOMINAL_TORSO_HEIGHT]) + A * np.sin(W * t[:, None])
    pd = A * W * np.cos(W * t[:, None])
    pdd = -A * W**2 * np.sin(W * t[:, None])
    ya, yw = 0.3, 1.3 * 2 * np.pi
    yaw = ya * np.sin(yw * t)
    yawd = ya * yw * np.cos(yw * t)
    yawdd = -ya * yw**2 * np.sin(yw * t)
    return (yaw, yawd, yawdd), (p, pd, pdd), (q, qd, qdd)


def _rz(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros(yaw.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _inverse_dynamics_cop(t, yaw, p, q):
    """CoP of the ground reaction from Drake: the floating-base generalized
    force of M v̇ + C v − τ_g is the wrench the ground must apply at the torso
    origin, [torque; force] in world; its CoP on z = 0 follows."""
    model = make_nominal_model()
    plant, idx = model.plant, model.index
    ctx = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    out = np.empty((len(t), 2))
    for k in range(len(t)):
        X = RigidTransform(RotationMatrix.MakeZRotation(yaw[0][k]), p[0][k])
        plant.SetPositions(ctx, idx.positions(X, q[0][k]))
        v = np.zeros(idx.num_v)
        v[idx.v_base[:3]] = [0.0, 0.0, yaw[1][k]]
        v[idx.v_base[3:]] = p[1][k]
        v[idx.v_joint] = q[1][k]
        vd = np.zeros(idx.num_v)
        vd[idx.v_base[:3]] = [0.0, 0.0, yaw[2][k]]
        vd[idx.v_base[3:]] = p[2][k]
        vd[idx.v_joint] = q[2][k]
        plant.SetVelocities(ctx, v)
        tau = plant.CalcInverseDynamics(ctx, vd, forces) - plant.CalcGravityGeneralizedForces(ctx)
        tq, f = tau[idx.v_base[:3]], tau[idx.v_base[3:]]
        B = p[0][k]
        out[k, 0] = B[0] - (tq[1] + B[2] * f[0]) / f[2]
        out[k, 1] = B[1] + (tq[0] - B[2] * f[1]) / f[2]
    return out


def test_zmp_matches_inverse_dynamics_cop():
    """The multibody ZMP of a dynamic whole-body trajectory with arm swing
    (torso sway, bob and yaw; every joint oscillating) agrees within 0.5 mm
    with the centre of pressure of the ground reaction wrench that Drake's
    inverse dynamics gives on the floating-base model."""
    t = np.arange(0.0, 2.0, DT)
    yaw, p, q = _dynamic_trajectory(t)
    zmp = whole_body_zmp(_rz(yaw[0]), p[0], q[0], DT)
    cop = _inverse_dynamics_cop(t, yaw, p, q)
    err = np.abs(zmp.p_zmp[1:-1] - cop[1:-1])
    # The motion is violent enough that the ZMP swings by decimetres.
    assert np.ptp(cop[:, 0]) > 0.1
    assert err.max() < 5e-4, err.max()


def test_static_zmp_is_com():
    """Standing still, the ZMP is the ground projection of the CoM and the
    Eq. 5 coefficient is the CoM height over g."""
    N = 5
    X = robot.nominal_torso_pose(0.1, -0.2, 0.3)
    R = np.broadcast_to(X.rotation().matrix(), (N, 3, 3))
    pT = np.broadcast_to(X.translation(), (N, 3))
    q = np.broadcast_to(robot.nominal_joint_angles(), (N, robot.NUM_JOINTS))
    res = whole_body_zmp(R, pT, q, DT)
    np.testing.assert_allclose(res.p_zmp, res.com[:, :2], atol=1e-12)
    np.testing.assert_allclose(res.eq5_coefficient, res.com[:, 2] / GRAVITY, rtol=1e-12)


def test_bad_shapes_raise():
    """Mismatched arrays raise a ValueError, not an assertion."""
    with pytest.raises(ValueError):
        multibody_zmp(np.zeros((4, 3, 3, 3)), np.zeros((4, 2, 3)), DT)
    with pytest.raises(ValueError):
        multibody_zmp(np.zeros((2, 40, 3, 3)), np.zeros((2, 40, 3)), DT)
