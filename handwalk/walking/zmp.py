"""Multibody ZMP (paper Eq. 1) of a sampled whole-body trajectory.

For link i with mass m_i, centre of mass c_i (world), rotational inertia I_i
about c_i and angular velocity ω_i, the total momenta about the world origin
are

    P = Σ m_i ċ_i,          L = Σ (c_i × m_i ċ_i + I_i ω_i).

The ground reaction (force f at the ZMP p = (p_x, p_y, 0), plus a moment
about the vertical only) balances them with gravity g = (0, 0, −g):

    Ṗ = f + M g,            L̇ = p × f + τ_z e_z + c × M g,

where c is the whole-body CoM. The x and y rows give

    p_x = (M g c_x − L̇_y) / f_z,     p_y = (M g c_y + L̇_x) / f_z,
    f_z = Ṗ_z + M g.

Expanding L̇_y = Σ m_i (z_i ẍ_i − x_i z̈_i) + (I ω̇)_y gives Eq. 1, except
for the sign of the inertia term: the correct x row is

    p_x = [Σ m_i (z̈_i + g) x_i − Σ m_i z_i ẍ_i − (0, 1, 0) Σ I_i ω̇_i] / Σ m_i (z̈_i + g),

i.e. the paper's bracket {m_i(z̈_i + g)x_i + (0, 1, 0)ᵀ I_i ω̇_i} must read
{m_i(z̈_i + g)x_i − (0, 1, 0)ᵀ I_i ω̇_i} with its negative denominator, and
the y row carries +(1, 0, 0) Σ I_i ω̇_i. Working from the momenta avoids the
question, and also keeps the gyroscopic term ω × Iω that Eq. 1 drops.

Discretization. Momenta are computed at half steps from consecutive samples
(ċ_{k+½} = (c_{k+1} − c_k)/Δt) and differenced once more, so the ZMP at
sample k uses the same three-point stencil as Eq. 6. For the translational
part this is exact algebra: (c_k × c_{k+1} − c_{k−1} × c_k)/Δt² =
c_k × (c_{k+1} − 2c_k + c_{k−1})/Δt². A wide central difference would
disagree with the Eq. 6 model and with inverse dynamics by millimetres at
touchdowns (DESIGN.md).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from handwalk.constants import GRAVITY
from handwalk.kinematics.chain import Tree, robot_tree
from handwalk.util.jit import c_array, kernel


@dataclasses.dataclass(frozen=True)
class ZmpResult:
    """Multibody ZMP of a trajectory sampled every ``dt`` seconds.

    p_zmp: ``(N, 2)`` ZMP on the ground z = 0 in world (m). The two end
        samples, which have no three-point stencil, copy their neighbours.
    com: ``(N, 3)`` whole-body CoM p_WCm (m).
    eq5_coefficient: ``(N,)`` Σ m_i z_i / Σ m_i (z̈_i + g) = c_z / (c̈_z + g)
        (s²), the coefficient of ẍ^e in Eq. 5 (ends copy their neighbours).
    f_z: ``(N,)`` vertical ground reaction (N).
    """

    p_zmp: np.ndarray
    com: np.ndarray
    eq5_coefficient: np.ndarray
    f_z: np.ndarray


@dataclasses.dataclass(frozen=True)
class _Body:
    """A rigid group of links welded together (fixed joints), moving as one.

    ``root`` is the link whose frame is the body frame B; ``parent`` the index
    of the parent body (−1 for the torso); ``offset`` the joint origin in the
    parent body's frame; ``axis`` 0/1/2 for a revolute joint about x/y/z,
    −1 for none, or 3 for prismatic along ``prismatic``.
    """

    root: int
    parent: int
    joint_col: int
    axis: int
    offset: np.ndarray
    prismatic: np.ndarray
    mass: float
    com: np.ndarray  # in B
    inertia: np.ndarray  # about the body CoM, in B (3, 3)


class WholeBody:
    """Forward kinematics and multibody ZMP of whole-body trajectories, fast.

    The time axis is last, so that each numpy operation works on a long
    contiguous block: poses are ``R (B, 3, 3, N)`` and ``p (B, 3, N)`` for
    the B rigid bodies of the robot (links welded by fixed joints are lumped
    into one body with their combined mass properties, 40 links → 31 bodies),
    and every revolute axis is a coordinate axis, so a joint rotation updates
    two columns. :meth:`link_poses` equals :meth:`Tree.link_poses` on the body
    frames (tested); this is the inner loop of the fast generation method.
    """

    def __init__(self, tree: Tree | None = None):
        tree = tree or robot_tree()
        self.tree = tree
        L = len(tree.names)
        # Body of each link and its pose in the body frame.
        body_of = np.empty(L, dtype=int)
        R_BL = np.empty((L, 3, 3))
        p_BL = np.empty((L, 3))
        bodies: list[dict] = []
        for i in range(L):
            a = tree.parent[i]
            col = tree.joint_col[i]
            if a >= 0 and col < 0:  # welded to its parent: same body
                body_of[i] = body_of[a]
                R_BL[i] = R_BL[a]
                p_BL[i] = p_BL[a] + R_BL[a] @ tree.offset[i]
                continue
            body_of[i] = len(bodies)
            R_BL[i] = np.eye(3)
            p_BL[i] = 0.0
            if a < 0:
                axis, parent, offset = -1, -1, np.zeros(3)
            else:
                parent = body_of[a]
                offset = p_BL[a] + R_BL[a] @ tree.offset[i]
                if not np.allclose(R_BL[a], np.eye(3)):
                    raise ValueError("welds with rotation are not supported")
                if tree.prismatic_axis[i].any():
                    axis = 3
                else:
                    w = np.array([tree.K[i][2, 1], tree.K[i][0, 2], tree.K[i][1, 0]])
                    axis = int(np.argmax(np.abs(w)))
                    if not np.allclose(w, np.eye(3)[axis]):
                        raise ValueError(f"joint axis {w} of {tree.names[i]!r} is not +x, +y or +z")
            bodies.append(dict(root=i, parent=parent, joint_col=int(col), axis=axis, offset=offset,
                               prismatic=tree.prismatic_axis[i].copy()))
        self._link_body = body_of
        self._R_BL = R_BL
        self._p_BL = p_BL
        out = []
        for b, d in enumerate(bodies):
            links = np.flatnonzero(body_of == b)
            m = tree.mass[links]
            c_links = p_BL[links] + np.einsum("lij,lj->li", R_BL[links], tree.com[links])
            M = m.sum()
            com = (m[:, None] * c_links).sum(axis=0) / M
            inertia = np.zeros((3, 3))
            for k, link in enumerate(links):
                I_L = R_BL[link] @ tree.inertia[link] @ R_BL[link].T
                r = c_links[k] - com
                inertia += I_L + m[k] * (r @ r * np.eye(3) - np.outer(r, r))
            out.append(_Body(mass=float(M), com=com, inertia=inertia, **d))
        self.num_bodies = len(out)
        self.mass = np.array([b.mass for b in out])
        self.total_mass = float(self.mass.sum())
        self._com = np.array([b.com for b in out])  # (B, 3)
        self._I = np.array([b.inertia for b in out])  # (B, 3, 3)
        self._roots = np.array([b.root for b in out])
        # The tree as arrays, for the kernels.
        self._parent = np.array([b.parent for b in out], dtype=np.int64)
        self._joint_col = np.array([b.joint_col for b in out], dtype=np.int64)
        self._axis = np.array([b.axis for b in out], dtype=np.int64)
        self._offset = np.array([b.offset for b in out], dtype=float)
        self._prismatic = np.array([b.prismatic for b in out], dtype=float)

    # -- kinematics ---------------------------------------------------------

    def link_poses(self, R_WT: np.ndarray, p_WT: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World poses of the body frames, time last.

        R_WT ``(N, 3, 3)``, p_WT ``(N, 3)``: torso pose; joints ``(N, 30)``
        in actuator order. Returns ``R (B, 3, 3, N)`` and ``p (B, 3, N)``.
        """
        joints = np.asarray(joints, dtype=float)
        N = joints.shape[0]
        R = np.empty((self.num_bodies, 3, 3, N))
        p = np.empty((self.num_bodies, 3, N))
        R[0] = np.moveaxis(np.asarray(R_WT, dtype=float), 0, -1)
        p[0] = np.asarray(p_WT, dtype=float).T
        _body_poses(self._parent, self._joint_col, self._axis, self._offset, self._prismatic,
                    c_array(joints.T), R, p)
        return R, p

    def body_of_link(self, link: str) -> tuple[int, np.ndarray, np.ndarray]:
        """The body carrying ``link`` and the link frame's pose in the body
        frame: ``(index, R_BL (3, 3), p_BL (3,))``."""
        i = self.tree.names.index(link)
        return int(self._link_body[i]), self._R_BL[i].copy(), self._p_BL[i].copy()

    def bodies_from_links(self, R_WL: np.ndarray, p_WL: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body-frame poses, time last, from link poses ``(N, L, 3, 3)``,
        ``(N, L, 3)`` in :class:`Tree` order."""
        R = np.moveaxis(R_WL[:, self._roots], 0, -1)
        p = np.moveaxis(p_WL[:, self._roots], 0, -1)
        return np.ascontiguousarray(R), np.ascontiguousarray(p)

    # -- dynamics -----------------------------------------------------------

    def zmp(self, R: np.ndarray, p: np.ndarray, dt: float, gravity: float = GRAVITY) -> ZmpResult:
        """Multibody ZMP from body poses ``R (B, 3, 3, N)``, ``p (B, 3, N)``
        (see the module docstring for the equations)."""
        if R.ndim != 4 or R.shape[:3] != (self.num_bodies, 3, 3) or p.shape != (self.num_bodies, 3, R.shape[-1]):
            raise ValueError(f"expected R (B, 3, 3, N) and p (B, 3, N) with B = {self.num_bodies}, got {R.shape}, {p.shape}")
        N = R.shape[-1]
        if N < 3:
            raise ValueError(f"need at least 3 samples for the ZMP, got {N}")
        if not dt > 0.0:
            raise ValueError(f"dt must be positive, got {dt}")
        M = self.total_mass
        R = c_array(R)
        p = c_array(p)
        com = np.empty((3, N))
        H = np.empty((3, N - 1))
        _momenta(self.mass, self._com, self._I, R, p, dt, com, H)
        P = M * np.diff(com, axis=1) / dt
        P_dot = np.diff(P, axis=1) / dt  # at samples 1..N−2
        L_dot = np.diff(H, axis=1) / dt
        ci = com[:, 1:-1]
        f_z = P_dot[2] + M * gravity
        if np.any(f_z <= 0.0):
            raise ValueError("the trajectory leaves the ground (vertical reaction ≤ 0)")
        p_zmp = np.empty((N, 2))
        p_zmp[1:-1, 0] = (M * gravity * ci[0] - L_dot[1]) / f_z
        p_zmp[1:-1, 1] = (M * gravity * ci[1] + L_dot[0]) / f_z
        p_zmp[0], p_zmp[-1] = p_zmp[1], p_zmp[-2]
        a5 = np.empty(N)
        a5[1:-1] = ci[2] * M / f_z
        a5[0], a5[-1] = a5[1], a5[-2]
        fz = np.empty(N)
        fz[1:-1] = f_z
        fz[0], fz[-1] = fz[1], fz[-2]
        return ZmpResult(p_zmp=p_zmp, com=com.T.copy(), eq5_coefficient=a5, f_z=fz)


@kernel
def _body_poses(parent, joint_col, axis, offset, prismatic, q, R, p):
    """The world poses of bodies 1..B−1 into ``R (B, 3, 3, N)`` and
    ``p (B, 3, N)``, from the torso's (body 0, already there) and the joint
    angles ``q (30, N)``: each body is its parent's pose, moved by the joint
    origin ``offset`` and turned about the coordinate ``axis`` (0, 1, 2;
    −1 welded, 3 prismatic along ``prismatic``)."""
    for b in range(1, parent.shape[0]):
        a = parent[b]
        ax = axis[b]
        for n in range(q.shape[1]):
            for r in range(3):
                p[b, r, n] = p[a, r, n] + R[a, r, 0, n] * offset[b, 0] + R[a, r, 1, n] * offset[b, 1] \
                    + R[a, r, 2, n] * offset[b, 2]
            if ax < 0 or ax == 3:
                for r in range(3):
                    for k in range(3):
                        R[b, r, k, n] = R[a, r, k, n]
                if ax == 3:  # prismatic: same rotation, slide along the axis
                    x = q[joint_col[b], n]
                    for r in range(3):
                        p[b, r, n] += x * (R[a, r, 0, n] * prismatic[b, 0] + R[a, r, 1, n] * prismatic[b, 1]
                                           + R[a, r, 2, n] * prismatic[b, 2])
                continue
            c, s = math.cos(q[joint_col[b], n]), math.sin(q[joint_col[b], n])
            # Columns i, k rotate about column `ax`: R Rot(ax) keeps column ax.
            i, k = (ax + 1) % 3, (ax + 2) % 3
            for r in range(3):
                R[b, r, ax, n] = R[a, r, ax, n]
                R[b, r, i, n] = c * R[a, r, i, n] + s * R[a, r, k, n]
                R[b, r, k, n] = c * R[a, r, k, n] - s * R[a, r, i, n]


@kernel
def _momenta(mass, com_B, inertia, R, p, dt, com, H):
    """The whole-body CoM ``com (3, N)`` and the angular momentum about the
    world origin at half steps ``H (3, N − 1)`` (times nothing: already
    divided by dt), from body poses ``R (B, 3, 3, N)``, ``p (B, 3, N)``.

    Translational part: Σ m c_k × c_{k+1} / dt. Rotational part: over a half
    step the body turns by R_kᵀ R_{k+1} = exp([ω_B Δt]), whose axis is the
    same in both end frames, so ½ (I_W(k) + I_W(k+1)) ω_W = ½ (R_k + R_{k+1})
    I ω_B. The vee of the antisymmetric part of R_kᵀ R_{k+1} is sin θ ·
    axis; θ / sin θ ≈ 1 + sin²θ/6 + 3 sin⁴θ/40 (rotations between samples
    are small)."""
    B, N = R.shape[0], R.shape[3]
    M = 0.0
    for b in range(B):
        M += mass[b]
    com[:, :] = 0.0
    H[:, :] = 0.0
    c0 = np.empty(3)
    c1 = np.empty(3)
    for b in range(B):
        m = mass[b]
        sx, sy, sz = com_B[b, 0], com_B[b, 1], com_B[b, 2]
        for r in range(3):
            c0[r] = p[b, r, 0] + R[b, r, 0, 0] * sx + R[b, r, 1, 0] * sy + R[b, r, 2, 0] * sz
        for r in range(3):
            com[r, 0] += m * c0[r]
        for n in range(N - 1):
            for r in range(3):
                c1[r] = p[b, r, n + 1] + R[b, r, 0, n + 1] * sx + R[b, r, 1, n + 1] * sy + R[b, r, 2, n + 1] * sz
                com[r, n + 1] += m * c1[r]
            hx = m * (c0[1] * c1[2] - c0[2] * c1[1])
            hy = m * (c0[2] * c1[0] - c0[0] * c1[2])
            hz = m * (c0[0] * c1[1] - c0[1] * c1[0])
            # Column u of R_k · column v of R_{k+1}.
            d21 = R[b, 0, 2, n] * R[b, 0, 1, n + 1] + R[b, 1, 2, n] * R[b, 1, 1, n + 1] + R[b, 2, 2, n] * R[b, 2, 1, n + 1]
            d12 = R[b, 0, 1, n] * R[b, 0, 2, n + 1] + R[b, 1, 1, n] * R[b, 1, 2, n + 1] + R[b, 2, 1, n] * R[b, 2, 2, n + 1]
            d02 = R[b, 0, 0, n] * R[b, 0, 2, n + 1] + R[b, 1, 0, n] * R[b, 1, 2, n + 1] + R[b, 2, 0, n] * R[b, 2, 2, n + 1]
            d20 = R[b, 0, 2, n] * R[b, 0, 0, n + 1] + R[b, 1, 2, n] * R[b, 1, 0, n + 1] + R[b, 2, 2, n] * R[b, 2, 0, n + 1]
            d10 = R[b, 0, 1, n] * R[b, 0, 0, n + 1] + R[b, 1, 1, n] * R[b, 1, 0, n + 1] + R[b, 2, 1, n] * R[b, 2, 0, n + 1]
            d01 = R[b, 0, 0, n] * R[b, 0, 1, n + 1] + R[b, 1, 0, n] * R[b, 1, 1, n + 1] + R[b, 2, 0, n] * R[b, 2, 1, n + 1]
            wx, wy, wz = 0.5 * (d21 - d12), 0.5 * (d02 - d20), 0.5 * (d10 - d01)
            s2 = wx * wx + wy * wy + wz * wz
            ratio = 1.0 + s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0))
            wx, wy, wz = wx * ratio, wy * ratio, wz * ratio
            h0 = inertia[b, 0, 0] * wx + inertia[b, 0, 1] * wy + inertia[b, 0, 2] * wz
            h1 = inertia[b, 1, 0] * wx + inertia[b, 1, 1] * wy + inertia[b, 1, 2] * wz
            h2 = inertia[b, 2, 0] * wx + inertia[b, 2, 1] * wy + inertia[b, 2, 2] * wz
            H[0, n] += hx + 0.5 * ((R[b, 0, 0, n] + R[b, 0, 0, n + 1]) * h0 + (R[b, 0, 1, n] + R[b, 0, 1, n + 1]) * h1
                                   + (R[b, 0, 2, n] + R[b, 0, 2, n + 1]) * h2)
            H[1, n] += hy + 0.5 * ((R[b, 1, 0, n] + R[b, 1, 0, n + 1]) * h0 + (R[b, 1, 1, n] + R[b, 1, 1, n + 1]) * h1
                                   + (R[b, 1, 2, n] + R[b, 1, 2, n + 1]) * h2)
            H[2, n] += hz + 0.5 * ((R[b, 2, 0, n] + R[b, 2, 0, n + 1]) * h0 + (R[b, 2, 1, n] + R[b, 2, 1, n + 1]) * h1
                                   + (R[b, 2, 2, n] + R[b, 2, 2, n + 1]) * h2)
            c0[0], c0[1], c0[2] = c1[0], c1[1], c1[2]
    for r in range(3):
        for n in range(N):
            com[r, n] /= M
        for n in range(N - 1):
            H[r, n] /= dt


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    from handwalk.model import robot

    q = np.repeat(robot.nominal_joint_angles()[None], 3, axis=0)
    whole_body_zmp(np.repeat(np.eye(3)[None], 3, axis=0), np.array([[0.0, 0.0, 0.7]] * 3), q, 0.005)


@functools.cache
def whole_body() -> WholeBody:
    """The :class:`WholeBody` of the nominal robot (built once)."""
    return WholeBody()


def multibody_zmp(R_WL: np.ndarray, p_WL: np.ndarray, dt: float, gravity: float = GRAVITY) -> ZmpResult:
    """The multibody ZMP of a whole-body trajectory given as link poses.

    R_WL: ``(N, L, 3, 3)`` world orientation of every link, L in
        ``robot_tree().names`` order (as :meth:`Tree.link_poses` returns it).
    p_WL: ``(N, L, 3)`` world position of every link frame (m).
    dt: sample period (s). N ≥ 3.
    """
    wb = whole_body()
    R_WL = np.asarray(R_WL, dtype=float)
    p_WL = np.asarray(p_WL, dtype=float)
    if R_WL.ndim != 4 or R_WL.shape[-2:] != (3, 3) or p_WL.shape != R_WL.shape[:-1]:
        raise ValueError(f"expected R_WL (N, L, 3, 3) and p_WL (N, L, 3), got {R_WL.shape} and {p_WL.shape}")
    if R_WL.shape[1] != len(wb.tree.names):
        raise ValueError(f"trajectory has {R_WL.shape[1]} links, the robot {len(wb.tree.names)}")
    R, p = wb.bodies_from_links(R_WL, p_WL)
    return wb.zmp(R, p, dt, gravity)


def whole_body_zmp(R_WT: np.ndarray, p_WT: np.ndarray, joints: np.ndarray, dt: float) -> ZmpResult:
    """:func:`multibody_zmp` of a trajectory given by the torso pose
    ``R_WT (N, 3, 3)``, ``p_WT (N, 3)`` (m) and the joint angles ``(N, 30)``
    in actuator order."""
    wb = whole_body()
    R, p = wb.link_poses(R_WT, p_WT, joints)
    return wb.zmp(R, p, dt)
