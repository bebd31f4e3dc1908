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

import numpy as np

from handwalk.constants import GRAVITY
from handwalk.kinematics.chain import Tree, robot_tree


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
        self.bodies = tuple(out)
        self.num_bodies = len(out)
        self.mass = np.array([b.mass for b in out])
        self.total_mass = float(self.mass.sum())
        self._com = np.array([b.com for b in out])  # (B, 3)
        self._I = np.array([b.inertia for b in out])  # (B, 3, 3)
        self._roots = np.array([b.root for b in out])

    # -- kinematics ---------------------------------------------------------

    def link_poses(self, R_WT: np.ndarray, p_WT: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World poses of the body frames, time last.

        R_WT ``(N, 3, 3)``, p_WT ``(N, 3)``: torso pose; joints ``(N, 30)``
        in actuator order. Returns ``R (B, 3, 3, N)`` and ``p (B, 3, N)``.
        """
        joints = np.asarray(joints, dtype=float)
        N = joints.shape[0]
        B = self.num_bodies
        R = np.empty((B, 3, 3, N))
        p = np.empty((B, 3, N))
        R[0] = np.moveaxis(np.asarray(R_WT, dtype=float), 0, -1)
        p[0] = np.asarray(p_WT, dtype=float).T
        q = np.ascontiguousarray(joints.T)
        for b in range(1, B):
            body = self.bodies[b]
            Ra = R[body.parent]
            pb = p[b]
            pb[...] = p[body.parent]
            for j in range(3):
                o = body.offset[j]
                if o != 0.0:
                    pb += o * Ra[:, j]
            Rb = R[b]
            ax = body.axis
            if ax < 0:
                Rb[...] = Ra
                continue
            if ax == 3:  # prismatic: same rotation, slide along the axis
                Rb[...] = Ra
                for j in range(3):
                    if body.prismatic[j] != 0.0:
                        pb += (body.prismatic[j] * q[body.joint_col]) * Ra[:, j]
                continue
            c = np.cos(q[body.joint_col])
            s = np.sin(q[body.joint_col])
            # Columns i, k rotate about column `ax`: R Rot(ax) keeps column ax.
            i, k = (ax + 1) % 3, (ax + 2) % 3
            Rb[:, ax] = Ra[:, ax]
            Rb[:, i] = c * Ra[:, i] + s * Ra[:, k]
            Rb[:, k] = c * Ra[:, k] - s * Ra[:, i]
        return R, p

    def body_of_link(self, link: str) -> tuple[int, np.ndarray, np.ndarray]:
        """The body carrying ``link`` and the link frame's pose in the body
        frame: ``(index, R_BL (3, 3), p_BL (3,))``."""
        i = self.tree.names.index(link)
        return int(self._link_body[i]), self._R_BL[i].copy(), self._p_BL[i].copy()

    def body_of_joint(self, joint_col: int) -> tuple[int, int]:
        """The body moved by the actuated joint in column ``joint_col``
        (actuator order) and its axis index (0/1/2 for x/y/z, 3 prismatic)."""
        for b, body in enumerate(self.bodies):
            if body.joint_col == joint_col:
                return b, body.axis
        raise ValueError(f"no body is moved by joint column {joint_col}")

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
        m, M = self.mass, self.total_mass
        s = self._com
        # Body CoMs c = p + R s, (B, 3, N).
        c = p + R[:, :, 0] * s[:, 0, None, None] + R[:, :, 1] * s[:, 1, None, None] + R[:, :, 2] * s[:, 2, None, None]
        com = np.tensordot(m, c, axes=(0, 0)) / M  # (3, N)

        # Translational angular momentum at half steps: Σ m c_k × c_{k+1} / dt.
        a, b = c[:, :, :-1], c[:, :, 1:]
        cross = np.stack(
            [a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2], a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]],
            axis=1,
        )
        H = np.tensordot(m, cross, axes=(0, 0))  # (3, N−1), times dt

        # Rotational part. Over a half step the body turns by R_kᵀ R_{k+1} =
        # exp([ω_B Δt]), whose axis is the same in both end frames, so
        # ½ (I_W(k) + I_W(k+1)) ω_W = ½ (R_k + R_{k+1}) I ω_B. The vee of the
        # antisymmetric part of R_kᵀ R_{k+1} is sin θ · axis, with entries
        # r_a(k) · r_b(k+1) of the columns r; θ/sin θ ≈ 1 + sin²θ/6 + 3 sin⁴θ/40
        # (rotations between samples are small).
        R0, R1 = R[..., :-1], R[..., 1:]

        def dot(a, b):  # column a of R_k · column b of R_{k+1}, (B, N−1)
            return R0[:, 0, a] * R1[:, 0, b] + R0[:, 1, a] * R1[:, 1, b] + R0[:, 2, a] * R1[:, 2, b]

        wx = 0.5 * (dot(2, 1) - dot(1, 2))
        wy = 0.5 * (dot(0, 2) - dot(2, 0))
        wz = 0.5 * (dot(1, 0) - dot(0, 1))
        s2 = wx * wx + wy * wy + wz * wz
        ratio = 1.0 + s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0))
        wx *= ratio
        wy *= ratio
        wz *= ratio
        I = self._I
        h = [I[:, a, 0, None] * wx + I[:, a, 1, None] * wy + I[:, a, 2, None] * wz for a in range(3)]
        Rs = R0 + R1
        for i in range(3):
            H[i] += 0.5 * (Rs[:, i, 0] * h[0] + Rs[:, i, 1] * h[1] + Rs[:, i, 2] * h[2]).sum(axis=0)
        H /= dt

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
