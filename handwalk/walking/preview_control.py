"""ZMP preview control of the cart-table model (Kajita et al., "Biped walking
pattern generation by using preview control of zero-moment point", ICRA 2003).

Per horizontal axis, the CoM x with jerk u as input, sampled every T:

    X_{k+1} = A X_k + B u_k,   X = (x, ẋ, ẍ),   p_k = C X_k = x_k − (z_c/g) ẍ_k,

with A = [[1, T, T²/2], [0, 1, T], [0, 0, 1]], B = (T³/6, T²/2, T). The
servo (Katayama et al. 1985) minimizes Σ Q e_k² + R Δu_k² with the tracking
error e = p − p_ref, on the system augmented with the error's integral. With
P the solution of the discrete algebraic Riccati equation of that augmented
system, the law is

    u_k = −G_i Σ_{i≤k} e_i − G_x X_k − Σ_{j=1}^{N_L} G_p(j) p_ref,k+j,

with the preview gains G_p(1) = −G_i, G_p(j) = (R + B̃ᵀPB̃)⁻¹ B̃ᵀ X_{j−1},
X_j = A_cᵀ X_{j−1}, X_0 = −A_cᵀ P Ĩ, A_c = Ã − B̃ K. The paper's values: T =
5 ms, a 1.6 s preview, Q = 1, R = 1e-6.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from scipy.linalg import solve_discrete_are

from handwalk.walking.zmp import GRAVITY


@dataclasses.dataclass(frozen=True)
class PreviewGains:
    """Gains of the preview servo: integral G_i, state G_x ``(3,)`` and the
    preview gains G_p ``(N_L,)`` for p_ref at k+1..k+N_L."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    G_i: float
    G_x: np.ndarray
    G_p: np.ndarray


@functools.lru_cache(maxsize=8)
def preview_gains(z_c: float, dt: float = 0.005, preview: float = 1.6, Q: float = 1.0, R: float = 1e-6) -> PreviewGains:
    """The gains for CoM height z_c (m), period dt (s) and preview time (s)."""
    if not (z_c > 0.0 and dt > 0.0 and preview >= dt and Q > 0.0 and R > 0.0):
        raise ValueError(f"need positive z_c, dt, Q, R and preview >= dt; got {z_c}, {dt}, {preview}, {Q}, {R}")
    T = dt
    A = np.array([[1.0, T, T * T / 2.0], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([[T**3 / 6.0], [T * T / 2.0], [T]])
    C = np.array([[1.0, 0.0, -z_c / GRAVITY]])
    # Augmented with the integral of the error: state (Σe, ΔX) in the
    # incremental form.
    At = np.block([[np.eye(1), C @ A], [np.zeros((3, 1)), A]])
    Bt = np.vstack([C @ B, B])
    It = np.array([[1.0], [0.0], [0.0], [0.0]])
    Qt = np.zeros((4, 4))
    Qt[0, 0] = Q
    P = solve_discrete_are(At, Bt, Qt, np.array([[R]]))
    S = float(R + (Bt.T @ P @ Bt)[0, 0])
    K = (Bt.T @ P @ At) / S  # (1, 4)
    G_i, G_x = float(K[0, 0]), K[0, 1:].copy()
    Ac = At - Bt @ K
    n = int(round(preview / dt))
    G_p = np.empty(n)
    G_p[0] = -G_i
    X = -Ac.T @ P @ It
    for j in range(1, n):
        G_p[j] = float((Bt.T @ X)[0, 0]) / S
        X = Ac.T @ X
    return PreviewGains(A=A, B=B[:, 0], C=C[0], G_i=G_i, G_x=G_x, G_p=G_p)


def preview_control(
    p_ref: np.ndarray,
    z_c: float,
    x0: np.ndarray,
    dt: float = 0.005,
    preview: float = 1.6,
    Q: float = 1.0,
    R: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run the preview servo over a whole reference.

    p_ref: ``(N, 2)`` desired ZMP every dt (m); held at its last value beyond
        the end for the preview.
    z_c: CoM height (m). x0: ``(2,)`` initial CoM position, at rest (m).

    Returns the CoM position ``(N, 2)`` (m), velocity ``(N, 2)`` (m/s) and the
    cart-table ZMP ``(N, 2)`` (m).
    """
    p_ref = np.asarray(p_ref, dtype=float)
    if p_ref.ndim != 2 or p_ref.shape[1] != 2:
        raise ValueError(f"p_ref must be (N, 2), got {p_ref.shape}")
    g = preview_gains(float(z_c), float(dt), float(preview), float(Q), float(R))
    N = p_ref.shape[0]
    NL = g.G_p.size
    # Preview term f_k = Σ_j G_p(j) p_ref[k+j], for every k at once.
    padded = np.vstack([p_ref, np.broadcast_to(p_ref[-1], (NL, 2))])
    f = np.empty((N, 2))
    for a in range(2):
        f[:, a] = np.correlate(padded[1:, a], g.G_p, mode="valid")[:N]
    A, B, C = g.A.tolist(), g.B.tolist(), g.C.tolist()
    gx = g.G_x.tolist()
    out_x = np.empty((N, 2))
    out_v = np.empty((N, 2))
    out_p = np.empty((N, 2))
    for a in range(2):
        x, v, acc = float(x0[a]), 0.0, 0.0
        s = 0.0
        ref = p_ref[:, a].tolist()
        fa = f[:, a].tolist()
        for k in range(N):
            p = C[0] * x + C[2] * acc
            out_x[k, a], out_v[k, a], out_p[k, a] = x, v, p
            s += p - ref[k]
            u = -g.G_i * s - (gx[0] * x + gx[1] * v + gx[2] * acc) - fa[k]
            x, v, acc = (
                A[0][0] * x + A[0][1] * v + A[0][2] * acc + B[0] * u,
                v + A[1][2] * acc + B[1] * u,
                acc + B[2] * u,
            )
    return out_x, out_v, out_p
