"""The Eq. 5/6 correction as a tridiagonal system, solved in O(N).

Eq. 5 (one horizontal axis; the same for y),

    −a(t) ẍ^e + x^e = x_p^e,       a = Σ m_i z_i / Σ m_i (z̈_i + g),

discretized on samples t_0..t_m with Eq. 6,
ẍ^e_i = (x^e_{i+1} − 2x^e_i + x^e_{i−1}) / Δt², gives for i = 1..m−1

    −(a_i/Δt²) x^e_{i−1} + (1 + 2a_i/Δt²) x^e_i − (a_i/Δt²) x^e_{i+1} = x_p^e,i

with x^e_0 = x^e_m = 0 (the paper's boundary conditions). The matrix is
strictly diagonally dominant (a_i > 0), so the Thomas algorithm (Gaussian
elimination without pivoting) is stable.

Online, a regenerated trajectory must also leave the torso velocity at its
first sample unchanged. With x^e_0 = x^e_1 = 0 and x^e_m = 0 the m−1
equations have only m−2 unknowns, so one ZMP equation must give. We take the
least-squares solution: its ZMP residual is proportional to the adjoint
Green's function of the first equation, which decays like e^{−t/√a} from the
start (the LIPM's stable time constant, about 0.27 s). In other words the
inevitable mismatch between the current state and the new plan is absorbed
by a small ZMP deviation right at the start, the way a divergent-component
controller would absorb it. It costs three tridiagonal solves.
"""

from __future__ import annotations

import numpy as np

from handwalk.util.jit import c_array, kernel


def solve_tridiagonal(lower, diag, upper, rhs) -> np.ndarray:
    """Solve the tridiagonal system A x = rhs by the Thomas algorithm, O(n).

    lower: ``(n,)`` sub-diagonal, ``lower[i] = A[i, i−1]`` (``lower[0]`` unused).
    diag: ``(n,)`` diagonal.
    upper: ``(n,)`` super-diagonal, ``upper[i] = A[i, i+1]`` (``upper[n−1]`` unused).
    rhs: ``(n,)`` or ``(n, k)`` right-hand side(s).

    No pivoting: A must be diagonally dominant (or otherwise safe for plain
    elimination), as the Eq. 5 matrix is.
    """
    lower = np.asarray(lower, dtype=float)
    diag = np.asarray(diag, dtype=float)
    upper = np.asarray(upper, dtype=float)
    rhs = np.asarray(rhs, dtype=float)
    n = diag.shape[0]
    if diag.ndim != 1 or lower.shape != (n,) or upper.shape != (n,) or rhs.shape[:1] != (n,) or rhs.ndim > 2:
        raise ValueError(
            f"expected lower, diag, upper (n,) and rhs (n,) or (n, k); got {lower.shape}, {diag.shape}, "
            f"{upper.shape}, {rhs.shape}"
        )
    if n == 0:
        return rhs.copy()
    x = np.array(rhs.reshape(n, -1), dtype=float, order="C")
    if not _thomas(c_array(lower), c_array(diag), c_array(upper), x):
        raise ZeroDivisionError("zero pivot in the tridiagonal solve")
    return x[:, 0] if rhs.ndim == 1 else x


@kernel
def _thomas(a, b, c, x):
    """The Thomas algorithm in place on the columns of ``x (n, k)``;
    False at a zero pivot."""
    n = b.shape[0]
    cp = np.empty(n)
    inv = np.empty(n)
    if b[0] == 0.0:
        return False
    inv[0] = 1.0 / b[0]
    cp[0] = c[0] * inv[0]
    for i in range(1, n):
        denom = b[i] - a[i] * cp[i - 1]
        if denom == 0.0:
            return False
        inv[i] = 1.0 / denom
        cp[i] = c[i] * inv[i]
    for j in range(x.shape[1]):
        x[0, j] = x[0, j] * inv[0]
        for i in range(1, n):
            x[i, j] = (x[i, j] - a[i] * x[i - 1, j]) * inv[i]
        for i in range(n - 2, -1, -1):
            x[i, j] -= cp[i] * x[i + 1, j]
    return True


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    solve_tridiagonal(np.zeros(3), np.ones(3), np.zeros(3), np.ones(3))


def eq5_matrix(a: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three diagonals (lower, diag, upper) of the Eq. 5/6 system on the
    interior samples 1..m−1, from the coefficient ``a (m+1,)`` at every sample (s²)."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 1 or a.shape[0] < 3:
        raise ValueError(f"need the Eq. 5 coefficient on at least 3 samples, got shape {a.shape}")
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, got {dt}")
    if np.any(~np.isfinite(a)) or np.any(a <= 0.0):
        raise ValueError("the Eq. 5 coefficient must be positive and finite")
    k = a[1:-1] / dt**2
    return -k, 1.0 + 2.0 * k, -k.copy()


def _system(a, dt: float, rest_at_end: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The diagonals of T, the Eq. 5/6 matrix on the interior samples, with
    the end row of ``rest_at_end`` (see :func:`solve_zmp_correction`)."""
    lo, d, up = eq5_matrix(a, dt)
    if rest_at_end:
        # Row m−1 with x_m = x_{m−1}: −k x_{m−2} + (1 + k) x_{m−1}.
        d = d.copy()
        d[-1] = 1.0 - lo[-1]
    return lo, d, up


def _adjoint_of_first_row(lo: np.ndarray, d: np.ndarray, up: np.ndarray) -> np.ndarray:
    """u = T⁻ᵀ δ₁ on the interior samples: the one ZMP-error pattern that no
    x^e with x^e_1 = 0 produces (T x ⟂ u for every such x, since uᵀT x = x^e_1)."""
    unit = np.zeros(d.shape[0])
    unit[0] = 1.0
    # Tᵀ has the sub- and super-diagonals swapped (shifted by one).
    lo_t = np.concatenate([[0.0], up[:-1]])
    up_t = np.concatenate([lo[1:], [0.0]])
    return solve_tridiagonal(lo_t, d, up_t, unit)


def _interior(a, zmp_error, dt: float, rest_at_end: bool):
    """The checked ZMP error (m), the diagonals of T (with the end row of
    ``rest_at_end``) and the error at the interior samples, where the
    equations are."""
    e = np.asarray(zmp_error, dtype=float)
    lo, d, up = _system(a, dt, rest_at_end)
    n = d.shape[0]
    if e.shape[0] != n + 2 or e.ndim > 2:
        raise ValueError(f"zmp_error must have {n + 2} samples like a, got shape {e.shape}")
    return e, (lo, d, up), e[1:-1]


def _on_samples(e: np.ndarray, interior: np.ndarray, rest_at_end: bool = False) -> np.ndarray:
    """``interior`` (the samples 1..m−1) on all samples, with the shape of
    ``e``: zero at the first, and at the last zero or, ``rest_at_end``, the
    value before it."""
    out = np.zeros_like(e)
    out[1:-1] = interior
    if rest_at_end:
        out[-1] = out[-2]
    return out


def _held_start(T, rhs) -> tuple[np.ndarray, np.ndarray]:
    """The interior x^e of the least-squares correction with x^e_1 = 0 (as
    well as x^e_0 = 0), and the ZMP residual it leaves, the start mode β u:
    x = T⁻¹(e − β u) with u = T⁻ᵀ δ₁, and β chosen so that x₁ = 0, which is
    β = uᵀe / uᵀu, the projection of e on u."""
    lo, d, up = T
    if d.shape[0] < 2:
        raise ValueError("holding the initial velocity needs at least 4 samples")
    u = _adjoint_of_first_row(lo, d, up)
    cols = rhs if rhs.ndim == 2 else rhs[:, None]
    both = solve_tridiagonal(lo, d, up, np.column_stack([cols, u]))
    x_free, w = both[:, :-1], both[:, -1]
    beta = x_free[0] / w[0]
    x = x_free - np.outer(w, beta)
    x[0] = 0.0  # exactly, not to rounding
    mode = np.outer(u, beta)
    if rhs.ndim == 1:
        x, mode = x[:, 0], mode[:, 0]
    return x, mode


def correction_holding_start(a, zmp_error, dt: float, rest_at_end: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """:func:`solve_zmp_correction` with ``hold_initial_velocity``, and the
    start mode it leaves (:func:`start_mode`), from one factorization: the
    pair an online regeneration needs at every pass. Both have the shape of
    ``zmp_error`` (m)."""
    e, T, rhs = _interior(a, zmp_error, dt, rest_at_end)
    x, mode = _held_start(T, rhs)
    return _on_samples(e, x, rest_at_end), _on_samples(e, mode)


def start_mode(a, zmp_error, dt: float, rest_at_end: bool = False) -> np.ndarray:
    """The part of a ZMP error that a correction holding the initial state
    (``hold_initial_velocity``) cannot remove, by Eq. 5/6.

    With x^e_0 = x^e_1 = 0 every correction changes the ZMP by T x^e, which
    is orthogonal to u = T⁻ᵀ δ₁. The least-squares correction therefore
    leaves exactly the projection of the error on u (in this linear model;
    on the multibody model the start mode drifts by about a millimetre from
    pass to pass), a pattern that decays like e^{−t/√a} from the window
    start (see the module docstring): the ZMP excursion the current state
    needs to enter the new plan. The rest of the error,
    ``zmp_error − start_mode(...)``, is what the correction can remove.

    a, zmp_error, dt, rest_at_end: as for :func:`solve_zmp_correction`.
    Returns the projection with the shape of ``zmp_error`` (m), zero at both
    end samples (which carry no equation).
    """
    return correction_holding_start(a, zmp_error, dt, rest_at_end)[1]


def solve_zmp_correction(
    a, zmp_error, dt: float, hold_initial_velocity: bool = False, rest_at_end: bool = False
) -> np.ndarray:
    """The torso shift x^e that removes a ZMP error, by Eq. 5 and Eq. 6.

    a: ``(m+1,)`` Eq. 5 coefficient Σ m z / Σ m (z̈ + g) at every sample (s²).
    zmp_error: ``(m+1,)`` or ``(m+1, 2)`` x_p^e = desired − actual ZMP (m);
        the end samples are not used.
    dt: sample period (s).
    hold_initial_velocity: also keep x^e_1 = 0, so that the first sample's
        position and velocity are unchanged (least squares, see the module
        docstring).
    rest_at_end: replace x^e_m = 0 by x^e_m = x^e_{m−1} (zero velocity
        change at the end, position free). A horizon that ends standing
        still needs this: the torso's final rest position depends on the
        posture (the hands), which the initial trajectory only guesses, and
        pinning it would bend the last fraction of a second into a boundary
        layer.

    Returns x^e with the shape of ``zmp_error`` (m), zero at both ends.
    """
    if hold_initial_velocity:
        return correction_holding_start(a, zmp_error, dt, rest_at_end)[0]
    e, (lo, d, up), rhs = _interior(a, zmp_error, dt, rest_at_end)
    return _on_samples(e, solve_tridiagonal(lo, d, up, rhs), rest_at_end)
