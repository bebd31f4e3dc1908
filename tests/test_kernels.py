"""The compiled kernels compute what their source says.

Each kernel is also run as the plain Python function it is compiled from
(numba's ``py_func``, the reference implementation; the kernels it calls
stay compiled) on seeded random inputs, and the two must agree to rounding:
the compiler keeps IEEE arithmetic (no fastmath), so the only differences
are the last bits of the library's transcendental functions, which an
iteration can carry along but not grow beyond its own conditioning. The
tolerance, 1e-12 of the results' scale (some thousands of ulps), leaves
room for that and no more.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from handwalk.kinematics import arm_ik, chain, leg_ik
from handwalk.kinematics.dead_reckoning import place_feet_kernel
from handwalk.kinematics.rotations import exp_so3, log_so3_rowmajor
from handwalk.model import robot
from handwalk.walking import zmp
from handwalk.walking.foot_zmp import zmp_of_feet
from handwalk.walking.balance import BALANCE_STATE_SIZE, BalanceGains, balance_kernel
from handwalk.walking.tridiagonal import _thomas

#: Agreement between a compiled kernel and its interpreted source (rad, m, N).
RTOL = 1e-12


def test_log_so3_compiled_is_its_source_over_both_branches():
    """log on SO(3), small and large angles alike (up to π)."""
    rng = np.random.default_rng(31)
    w = rng.normal(size=(200, 3))
    w *= (rng.uniform(0.0, np.pi, 200) / np.linalg.norm(w, axis=1))[:, None]
    for R in exp_so3(w):
        r = np.ascontiguousarray(R.ravel())
        a, b = np.empty(3), np.empty(3)
        log_so3_rowmajor(r, a)
        log_so3_rowmajor.py_func(r, b)
        np.testing.assert_allclose(a, b, rtol=0, atol=RTOL)


@pytest.mark.parametrize("side", ["l", "r"])
def test_arm_ik_solve_compiled_is_its_source(side):
    """The Eq. 7 iteration from the nominal arm to seeded random targets
    within 10 cm and 0.3 rad of the nominal hand pose: the same angles,
    status, steps and errors, with and without a stored J#."""
    m = arm_ik._arm_model(side)
    model = arm_ik._kernel_model(m)
    prm = arm_ik._parameter_vector(arm_ik.ArmIkParams())
    q0 = robot.nominal_joint_angles()[robot.ARM[side]]
    R0, p0 = m.chain.forward_one(q0)
    rng = np.random.default_rng(32)
    for k in range(40):
        Rd = np.ascontiguousarray((exp_so3(rng.uniform(-0.3, 0.3, 3)) @ R0).ravel())
        pd = p0 + rng.uniform(-0.1, 0.1, 3)
        tracked = k % 2 == 1
        results = []
        for solve in (arm_ik._solve, arm_ik._solve.py_func):
            q, lin = q0.copy(), np.zeros(arm_ik.LINEARIZATION_SIZE)
            out = solve(*model, Rd, pd, q, prm, lin, tracked)
            results.append((q, lin, out))
        (qa, la, oa), (qb, lb, ob) = results
        np.testing.assert_allclose(qa, qb, rtol=0, atol=RTOL)
        np.testing.assert_allclose(la, lb, rtol=0, atol=RTOL * 1e2)  # J# entries reach tens
        assert oa[0] == ob[0] and oa[1] == ob[1] and oa[4] == ob[4] and oa[6:] == ob[6:]
        assert oa[2:4] == pytest.approx(ob[2:4], abs=RTOL)


@pytest.mark.parametrize("side", ["l", "r"])
def test_leg_ik_and_axis_chain_compiled_are_their_source(side):
    """The closed-form leg IK and the chain kinematics on seeded random
    sole poses and joint angles."""
    rng = np.random.default_rng(33)
    c = chain.leg_axis_chain(side)
    y_hip = leg_ik.hip_centre(side)[1]
    for _ in range(50):
        q = rng.uniform(-1.0, 1.0, 6)
        outs = []
        for frames in (chain.axis_chain_frames, chain.axis_chain_frames.py_func):
            R, p, axes, origins = np.empty(9), np.empty(3), np.empty((6, 3)), np.empty((6, 3))
            frames(c.axis, c.axis_sign, c.offsets, c.p_tip, q, R, p, axes, origins)
            outs.append(np.concatenate([R, p, axes.ravel(), origins.ravel()]))
        np.testing.assert_allclose(outs[0], outs[1], rtol=0, atol=RTOL)
        R9 = outs[0][:9].copy()
        p3 = outs[0][9:12].copy()
        qa, qb = np.empty(6), np.empty(6)
        ca = leg_ik._leg_angles(y_hip, R9, p3, qa)
        cb = leg_ik._leg_angles.py_func(y_hip, R9, p3, qb)
        np.testing.assert_allclose(qa, qb, rtol=0, atol=RTOL)
        assert ca == pytest.approx(cb, abs=RTOL)


def test_multibody_zmp_kernels_compiled_are_their_source():
    """Body poses and momenta of a seeded random whole-body trajectory."""
    wb = zmp.whole_body()
    rng = np.random.default_rng(34)
    N = 40
    t = np.arange(N) * 0.005
    q = robot.nominal_joint_angles()[None] + 0.2 * np.sin(t[:, None] * rng.uniform(1.0, 5.0, robot.NUM_JOINTS))
    R_WT = exp_so3(0.1 * np.sin(t[:, None] * np.array([1.0, 2.0, 3.0])))
    p_WT = np.c_[0.1 * t, 0.02 * np.sin(3.0 * t), 0.7 + 0.01 * np.cos(t)]
    outs = []
    for poses, momenta in ((zmp._body_poses, zmp._momenta), (zmp._body_poses.py_func, zmp._momenta.py_func)):
        R = np.empty((wb.num_bodies, 3, 3, N))
        p = np.empty((wb.num_bodies, 3, N))
        R[0] = np.moveaxis(R_WT, 0, -1)
        p[0] = p_WT.T
        poses(wb._parent, wb._joint_col, wb._axis, wb._offset, wb._prismatic, np.ascontiguousarray(q.T), R, p)
        com, H = np.empty((3, N)), np.empty((3, N - 1))
        momenta(wb.mass, wb._com, wb._I, R, p, 0.005, com, H)
        outs.append((R, p, com, H))
    for a, b in zip(*outs):
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL)


def test_thomas_compiled_is_its_source():
    """The tridiagonal solve of a seeded random diagonally dominant system."""
    rng = np.random.default_rng(35)
    n = 300
    lower, upper = rng.uniform(-1.0, 0.0, n), rng.uniform(-1.0, 0.0, n)
    diag = 2.5 + rng.uniform(0.0, 1.0, n)
    x = rng.normal(size=(n, 2))
    a, b = x.copy(), x.copy()
    assert _thomas(lower, diag, upper, a) and _thomas.py_func(lower, diag, upper, b)
    np.testing.assert_allclose(a, b, rtol=0, atol=RTOL)


@pytest.mark.parametrize("loaded", [True, False])
def test_foot_zmp_compiled_is_its_source(loaded):
    """The ZMP of two feet's seeded random readings on random tilted soles,
    both loaded, or in the air (the midpoint branch)."""
    from pydrake.math import RollPitchYaw

    rng = np.random.default_rng(38)
    for _ in range(20):
        readings = rng.normal(0.0, 5.0, (2, 6))
        readings[:, 5] = rng.uniform(100.0, 400.0, 2) if loaded else rng.uniform(-2.0, 2.0, 2)
        poses = np.zeros((2, 12))
        for k in range(2):
            poses[k, :9] = RollPitchYaw(rng.uniform(-0.1, 0.1, 3)).ToRotationMatrix().matrix().ravel()
            poses[k, 9:] = rng.uniform(-0.2, 0.2, 3)
        geometry = np.column_stack([rng.uniform(0.03, 0.1, 2), rng.uniform(0.2, 1.0, 2), rng.normal(0.0, 0.02, (2, 3))])
        out = [(np.empty(3), np.empty(2), np.empty((2, 2))) for _ in range(2)]
        totals = [f(readings, poses, geometry, 10.0, *o) for f, o in zip((zmp_of_feet, zmp_of_feet.py_func), out)]
        assert totals[0] == pytest.approx(totals[1], rel=RTOL)
        np.testing.assert_allclose(out[0][0], out[1][0], rtol=0, atol=RTOL)
        np.testing.assert_allclose(out[0][1], out[1][1], rtol=RTOL)
        np.testing.assert_allclose(out[0][2], out[1][2], rtol=0, atol=RTOL)


def test_balance_law_compiled_is_its_source():
    """3000 ticks of the balance law on seeded random errors, the state
    carried along by both."""
    rng = np.random.default_rng(36)
    g = BalanceGains().vector()
    sa, sb = np.zeros(BALANCE_STATE_SIZE), np.zeros(BALANCE_STATE_SIZE)
    for k in range(3000):
        e = rng.normal(0.0, 0.01, 6)
        oa = balance_kernel(sa, *e, 0.68, 1e-3, g, k == 0)
        ob = balance_kernel.py_func(sb, *e, 0.68, 1e-3, g, k == 0)
        assert oa == pytest.approx(ob, abs=RTOL)
    np.testing.assert_allclose(sa, sb, rtol=0, atol=RTOL)


@pytest.mark.parametrize("rolls", [False, True], ids=["flat_feet", "rolling_contact"])
def test_sole_placing_compiled_is_its_source(rolls):
    """The estimator's sole bookkeeping over a seeded random sequence of
    contacts, both averaging and fixing feet, laid on a tilted floor; with
    ``rolls``, the standing feet roll about random CoPs near the sole's edge
    or beyond it (clamped), and keep their pose for those further in."""
    rng = np.random.default_rng(37)
    box = (-0.085, 0.125, -0.055, 0.055)
    eye = np.eye(3).ravel()
    n = np.array([0.03, -0.02, 1.0])
    n /= np.linalg.norm(n)
    floor = (n[0], n[1], n[2], 0.01)
    states = [[np.tile(np.r_[eye, 0.0, 0.1, 0.0], (2, 1)), np.ones(2), np.zeros((2, 12)), np.zeros(2)]
              for _ in range(2)]
    contact = (True, True)
    for _ in range(200):
        R_WT = tuple(exp_so3(rng.normal(0.0, 0.02, 3)).ravel().tolist())
        soles_R = np.stack([exp_so3(rng.normal(0.0, 0.02, 3)).ravel() for _ in range(2)])
        soles_p = np.array([[0.0, 0.1, -0.6], [0.0, -0.1, -0.6]]) + rng.normal(0.0, 1e-3, (2, 3))
        new = (bool(rng.random() < 0.8), bool(rng.random() < 0.8))
        support = int(rng.integers(2))
        cops = rng.uniform(-0.15, 0.15, (2, 2))
        outs = []
        for placing, (poses, fixed, sums, counts) in zip((place_feet_kernel, place_feet_kernel.py_func), states):
            outs.append(placing(R_WT, soles_R, soles_p, *contact, *new, support, poses, fixed, sums, counts, floor,
                                True, cops, box, 0.01, rolls))
        contact = new
        assert outs[0][1] == outs[1][1]
        assert outs[0][0] == pytest.approx(outs[1][0], abs=RTOL)
        for a, b in zip(*states):
            np.testing.assert_allclose(a, b, rtol=0, atol=RTOL)
    assert math.isfinite(states[0][0].sum())
