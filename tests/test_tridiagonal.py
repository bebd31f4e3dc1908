"""Tests of the O(N) Eq. 5/6 solver."""

from __future__ import annotations

import numpy as np
import pytest

from handwalk.walking.tridiagonal import eq5_matrix, solve_tridiagonal, solve_zmp_correction, start_mode

DT = 0.005


def _dense(lo, d, up):
    return np.diag(d) + np.diag(lo[1:], -1) + np.diag(up[:-1], 1)


def test_thomas_matches_dense_solve():
    """The Thomas solver matches numpy's dense solve on random diagonally
    dominant systems, for one and for several right-hand sides."""
    rng = np.random.default_rng(0)
    for n in (1, 2, 7, 300):
        lo, up = rng.normal(size=n), rng.normal(size=n)
        d = np.abs(lo) + np.abs(up) + rng.uniform(0.5, 2.0, n)
        A = _dense(lo, d, up)
        b = rng.normal(size=n)
        B = rng.normal(size=(n, 3))
        np.testing.assert_allclose(solve_tridiagonal(lo, d, up, b), np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(solve_tridiagonal(lo, d, up, B), np.linalg.solve(A, B), rtol=1e-10, atol=1e-12)


def test_zmp_correction_matches_dense_eq5():
    """solve_zmp_correction solves Eq. 5 discretized by Eq. 6 exactly, with
    x^e = 0 at both ends, for x and y at once, as a dense solve does."""
    rng = np.random.default_rng(1)
    m1 = 400
    a = 0.074 + 0.005 * np.sin(np.linspace(0, 20, m1))  # time-varying z/(z̈+g)
    e = rng.normal(scale=1e-3, size=(m1, 2))
    x = solve_zmp_correction(a, e, DT)
    assert np.all(x[0] == 0.0) and np.all(x[-1] == 0.0)
    # Residual of Eq. 5/6 at every interior sample.
    acc = (x[2:] - 2 * x[1:-1] + x[:-2]) / DT**2
    np.testing.assert_allclose(-a[1:-1, None] * acc + x[1:-1], e[1:-1], atol=1e-12)
    lo, d, up = eq5_matrix(a, DT)
    np.testing.assert_allclose(x[1:-1], np.linalg.solve(_dense(lo, d, up), e[1:-1]), atol=1e-13)


def test_hold_initial_velocity_is_constrained_least_squares():
    """With hold_initial_velocity, x^e_0 = x^e_1 = x^e_m = 0 and the ZMP
    residual is the least-squares one (dense lstsq over the free unknowns);
    the residual decays from the start, so the rest of the horizon is met."""
    rng = np.random.default_rng(2)
    m1 = 500
    a = np.full(m1, 0.074)
    e = rng.normal(scale=1e-3, size=m1)
    x = solve_zmp_correction(a, e, DT, hold_initial_velocity=True)
    assert x[0] == 0.0 and x[1] == 0.0 and x[-1] == 0.0
    lo, d, up = eq5_matrix(a, DT)
    T = _dense(lo, d, up)
    y, *_ = np.linalg.lstsq(T[:, 1:], e[1:-1], rcond=None)
    np.testing.assert_allclose(x[2:-1], y, atol=1e-12)
    residual = e[1:-1] - T @ x[1:-1]
    # It decays like exp(−t/√a), the LIPM's stable mode: 2.5 % after 1 s.
    ratio = residual[200] / residual[0]
    assert abs(ratio - np.exp(-200 * DT / np.sqrt(0.074))) < 0.1 * ratio


def test_start_mode_is_the_least_squares_residual():
    """start_mode is exactly the ZMP residual that the correction holding the
    initial state leaves, for x and y at once, with either end condition; and
    the rest of the error is removed completely by that correction."""
    rng = np.random.default_rng(3)
    m1 = 300
    a = 0.074 + 0.004 * np.cos(np.linspace(0, 9, m1))
    e = rng.normal(scale=1e-3, size=(m1, 2))
    for rest_at_end in (False, True):
        x = solve_zmp_correction(a, e, DT, hold_initial_velocity=True, rest_at_end=rest_at_end)
        acc = (x[2:] - 2 * x[1:-1] + x[:-2]) / DT**2
        residual = e[1:-1] - (-a[1:-1, None] * acc + x[1:-1])
        r = start_mode(a, e, DT, rest_at_end=rest_at_end)
        assert np.all(r[0] == 0.0) and np.all(r[-1] == 0.0)
        np.testing.assert_allclose(r[1:-1], residual, atol=1e-12)
        x_rest = solve_zmp_correction(a, e - r, DT, hold_initial_velocity=True, rest_at_end=rest_at_end)
        acc = (x_rest[2:] - 2 * x_rest[1:-1] + x_rest[:-2]) / DT**2
        np.testing.assert_allclose(-a[1:-1, None] * acc + x_rest[1:-1], (e - r)[1:-1], atol=1e-12)


def test_bad_arguments_raise():
    """Wrong shapes and a non-positive coefficient raise ValueError."""
    with pytest.raises(ValueError):
        solve_tridiagonal(np.ones(3), np.ones(4), np.ones(4), np.ones(4))
    with pytest.raises(ValueError):
        solve_zmp_correction(np.full(5, -1.0), np.zeros(5), DT)
    with pytest.raises(ValueError):
        solve_zmp_correction(np.full(5, 0.07), np.zeros(6), DT)
