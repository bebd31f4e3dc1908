"""Forward kinematics of the humanoid in plain numpy, vectorized.

The controllers' fast kinematics: serial chains (torso to hand, torso to sole)
for the IK, and the whole tree for the multibody ZMP. Everything is computed
from :mod:`handwalk.model.spec` and checked against Drake's forward kinematics
in the tests.

Arrays broadcast over any leading batch shape ``...``: one sample, both arms,
or every time sample of a trajectory. Rotations are ``(..., 3, 3)``, points
``(..., 3)``. Jacobians are geometric, ``[angular; linear]`` rows, expressed in
the chain's base frame, for the velocity of the tip frame origin.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from handwalk.model import spec


def _skew(a: np.ndarray) -> np.ndarray:
    x, y, z = a
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_about(axis_K: np.ndarray, axis_K2: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues' formula, R = I + sin θ K + (1 − cos θ) K², for a fixed unit
    axis given by its skew matrix K and K², over a batch of angles."""
    s = np.sin(angle)[..., None, None]
    c = np.cos(angle)[..., None, None]
    return np.eye(3) + s * axis_K + (1.0 - c) * axis_K2


def rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), the URDF/Drake roll-pitch-yaw order."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


@dataclasses.dataclass(frozen=True)
class Chain:
    """A serial chain of revolute joints from ``base`` link to a tip frame.

    ``joints`` are the moving joints, base to tip; fixed joints on the way are
    folded into the offsets. ``offsets[i]`` is the origin of joint i in the
    frame of joint i−1 (the base frame for i = 0); ``p_tip`` and ``R_tip``
    place the tip frame in the last joint's frame.
    """

    base: str
    tip: str
    joints: tuple[str, ...]
    axes: np.ndarray  # (n, 3)
    offsets: np.ndarray  # (n, 3)
    p_tip: np.ndarray  # (3,)
    R_tip: np.ndarray  # (3, 3)
    K: np.ndarray  # (n, 3, 3) skew of each axis
    K2: np.ndarray  # (n, 3, 3)

    @property
    def size(self) -> int:
        return len(self.joints)

    @classmethod
    def between(cls, base: str, tip_frame: str) -> "Chain":
        """The chain from link ``base`` to the named frame (or link) ``tip_frame``."""
        if tip_frame in spec.FRAME_BY_NAME:
            f = spec.FRAME_BY_NAME[tip_frame]
            tip_link, p_LF, R_LF = f.link, np.array(f.p_LF), rpy_matrix(f.rpy_LF)
        else:
            tip_link, p_LF, R_LF = tip_frame, np.zeros(3), np.eye(3)
        parent_joint = {j.child: j for j in spec.JOINTS}
        path = []
        link = tip_link
        while link != base:
            if link not in parent_joint:
                raise ValueError(f"{tip_frame!r} is not below link {base!r}")
            j = parent_joint[link]
            path.append(j)
            link = j.parent
        path.reverse()
        names, axes, offsets = [], [], []
        pending = np.zeros(3)  # offset accumulated through fixed joints
        for j in path:
            pending = pending + np.array(j.p_PJ)
            if j.kind == "fixed":
                continue
            if j.kind != "revolute":
                raise ValueError(f"chain through non-revolute joint {j.name!r}")
            names.append(j.name)
            axes.append(np.array(j.axis, dtype=float))
            offsets.append(pending)
            pending = np.zeros(3)
        axes = np.array(axes)
        K = np.array([_skew(a) for a in axes])
        return cls(
            base=base,
            tip=tip_frame,
            joints=tuple(names),
            axes=axes,
            offsets=np.array(offsets),
            p_tip=pending + p_LF,
            R_tip=R_LF,
            K=K,
            K2=K @ K,
        )

    def joint_frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Poses of every joint frame after its rotation, in the base frame.

        Returns ``R (..., n, 3, 3)`` and ``p (..., n, 3)``.
        """
        q = np.asarray(q, dtype=float)
        batch = q.shape[:-1]
        R_all = np.empty(batch + (self.size, 3, 3))
        p_all = np.empty(batch + (self.size, 3))
        R = np.broadcast_to(np.eye(3), batch + (3, 3))
        p = np.zeros(batch + (3,))
        for i in range(self.size):
            p = p + R @ self.offsets[i]
            R = R @ rotation_about(self.K[i], self.K2[i], q[..., i])
            R_all[..., i, :, :] = R
            p_all[..., i, :] = p
        return R_all, p_all

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip pose in the base frame: ``R_BT (..., 3, 3)``, ``p_BT (..., 3)``."""
        R_j, p_j = self.joint_frames(q)
        R_last = R_j[..., -1, :, :]
        return R_last @ self.R_tip, p_j[..., -1, :] + R_last @ self.p_tip

    def jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip pose and the geometric Jacobian ``J (..., 6, n)`` in the base
        frame: rows 0–2 map q̇ to the tip's angular velocity, rows 3–5 to the
        velocity of the tip origin."""
        R_j, p_j = self.joint_frames(q)
        R_last = R_j[..., -1, :, :]
        p_tip = p_j[..., -1, :] + R_last @ self.p_tip
        w = np.einsum("...nij,nj->...ni", R_j, self.axes)  # joint axes in base
        J = np.empty(q.shape[:-1] + (6, self.size))
        J[..., :3, :] = np.swapaxes(w, -1, -2)
        J[..., 3:, :] = np.swapaxes(np.cross(w, p_tip[..., None, :] - p_j), -1, -2)
        return R_last @ self.R_tip, p_tip, J


def axis_chain_forward(axis, axis_sign, offsets, p_tip, s, c):
    """Forward kinematics of a chain whose joints all turn about ± a
    coordinate axis of their frame (``axis[i]`` in 0, 1, 2 for x, y, z, with
    ``axis_sign[i]``), with joint origins ``offsets`` and a tip at ``p_tip``
    parallel to the last joint frame.

    ``s`` and ``c`` hold sin θ_i and cos θ_i (s already times the axis sign),
    each entry a float or an array of samples. Returns the tip rotation in
    the base frame as nine entries (row-major), the tip position as three,
    and every joint's axis and origin in the base frame (for Jacobians).
    Turning about a coordinate axis only mixes two columns of R, which is
    what makes this cheap on plain floats.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    px = py = pz = 0.0
    axes, origins = [], []
    for i in range(len(axis)):
        ox, oy, oz = offsets[i]
        if ox or oy or oz:  # skipped for intersecting axes, about half the joints
            px = px + r00 * ox + r01 * oy + r02 * oz
            py = py + r10 * ox + r11 * oy + r12 * oz
            pz = pz + r20 * ox + r21 * oy + r22 * oz
        si, ci, a, g = s[i], c[i], axis[i], axis_sign[i]
        if a == 0:
            r01, r02 = ci * r01 + si * r02, ci * r02 - si * r01
            r11, r12 = ci * r11 + si * r12, ci * r12 - si * r11
            r21, r22 = ci * r21 + si * r22, ci * r22 - si * r21
            axes.append((r00, r10, r20) if g > 0.0 else (-r00, -r10, -r20))
        elif a == 1:
            r00, r02 = ci * r00 - si * r02, si * r00 + ci * r02
            r10, r12 = ci * r10 - si * r12, si * r10 + ci * r12
            r20, r22 = ci * r20 - si * r22, si * r20 + ci * r22
            axes.append((r01, r11, r21) if g > 0.0 else (-r01, -r11, -r21))
        else:
            r00, r01 = ci * r00 + si * r01, ci * r01 - si * r00
            r10, r11 = ci * r10 + si * r11, ci * r11 - si * r10
            r20, r21 = ci * r20 + si * r21, ci * r21 - si * r20
            axes.append((r02, r12, r22) if g > 0.0 else (-r02, -r12, -r22))
        origins.append((px, py, pz))
    ox, oy, oz = p_tip
    tip = (
        px + r00 * ox + r01 * oy + r02 * oz,
        py + r10 * ox + r11 * oy + r12 * oz,
        pz + r20 * ox + r21 * oy + r22 * oz,
    )
    return (r00, r01, r02, r10, r11, r12, r20, r21, r22), tip, (axes, origins)


# What turning about x, y or z does to R in R ← R · R_axis(θ) (it mixes two
# columns), and which column is then the joint axis, as source text for
# :func:`compile_axis_chain`; the same updates as :func:`axis_chain_forward`.
_TURN = {
    0: "r01, r02, r11, r12, r21, r22 = (c * r01 + s * r02, c * r02 - s * r01, "
       "c * r11 + s * r12, c * r12 - s * r11, c * r21 + s * r22, c * r22 - s * r21)",
    1: "r00, r02, r10, r12, r20, r22 = (c * r00 - s * r02, s * r00 + c * r02, "
       "c * r10 - s * r12, s * r10 + c * r12, c * r20 - s * r22, s * r20 + c * r22)",
    2: "r00, r01, r10, r11, r20, r21 = (c * r00 + s * r01, c * r01 - s * r00, "
       "c * r10 + s * r11, c * r11 - s * r10, c * r20 + s * r21, c * r21 - s * r20)",
}
_COLUMN = {0: ("r00", "r10", "r20"), 1: ("r01", "r11", "r21"), 2: ("r02", "r12", "r22")}


def _move(o) -> str:
    """Source of p ← p + R · o for a constant offset o."""
    ox, oy, oz = (repr(float(x)) for x in o)
    return (f"px, py, pz = (px + r00 * {ox} + r01 * {oy} + r02 * {oz}, "
            f"py + r10 * {ox} + r11 * {oy} + r12 * {oz}, pz + r20 * {ox} + r21 * {oy} + r22 * {oz})")


def compile_axis_chain(axis, axis_sign, offsets, p_tip):
    """:func:`axis_chain_forward` specialised to one chain, as straight-line
    Python: the loop, the branch on each joint's axis and the zero offsets
    are resolved once, here, instead of on every call.

    Returns ``forward(s, c)`` with the arguments and results of
    ``axis_chain_forward(axis, axis_sign, offsets, p_tip, s, c)``, bit for
    bit (the tests check it), for plain floats or arrays of samples.
    """
    n = len(axis)
    lines = [
        "def forward(s, c):",
        f"    {', '.join(f's{i}' for i in range(n))}, = s",
        f"    {', '.join(f'c{i}' for i in range(n))}, = c",
        "    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0",
        "    px = py = pz = 0.0",
    ]
    for i in range(n):
        if any(offsets[i]):
            lines.append("    " + _move(offsets[i]))
        lines.append(f"    s, c = s{i}, c{i}")
        lines.append("    " + _TURN[axis[i]])
        sign = "" if axis_sign[i] > 0.0 else "-"
        lines.append(f"    a{i} = ({', '.join(sign + r for r in _COLUMN[axis[i]])})")
        lines.append(f"    o{i} = (px, py, pz)")
    lines.append("    " + _move(p_tip))
    lines.append(
        "    return (r00, r01, r02, r10, r11, r12, r20, r21, r22), (px, py, pz), "
        f"([{', '.join(f'a{i}' for i in range(n))}], [{', '.join(f'o{i}' for i in range(n))}])"
    )
    namespace: dict = {}
    exec(compile("\n".join(lines), f"<axis chain of {n} joints>", "exec"), namespace)
    return namespace["forward"]


@dataclasses.dataclass(frozen=True)
class AxisChain:
    """A :class:`Chain` reduced for :func:`axis_chain_forward` (plain floats)."""

    axis: tuple[int, ...]
    axis_sign: tuple[float, ...]
    offsets: tuple[tuple[float, float, float], ...]
    p_tip: tuple[float, float, float]

    @classmethod
    def of(cls, c: Chain) -> "AxisChain":
        axis, sign = [], []
        for name, a in zip(c.joints, c.axes):
            i = int(np.argmax(np.abs(a)))
            if not np.allclose(np.abs(a), np.eye(3)[i]):
                raise ValueError(f"joint {name!r} does not turn about a coordinate axis")
            axis.append(i)
            sign.append(float(np.sign(a[i])))
        if not np.allclose(c.R_tip, np.eye(3)):
            raise ValueError(f"{c.tip!r} is not parallel to its link frame")
        return cls(tuple(axis), tuple(sign), tuple(tuple(map(float, o)) for o in c.offsets),
                   tuple(map(float, c.p_tip)))

    def forward_one(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Tip pose ``R (3, 3)``, ``p (3,)`` in the base frame for one sample
        of joint angles, on plain floats (a few µs)."""
        R9, p = self.forward_floats(q)
        return np.array(R9).reshape(3, 3), np.array(p)

    def forward_floats(self, q) -> tuple[tuple[float, ...], tuple[float, float, float]]:
        """:meth:`forward_one` as plain floats: R (nine, row-major) and p
        (three), for callers that go on computing on floats."""
        s = [g * math.sin(x) for g, x in zip(self.axis_sign, q)]
        c = [math.cos(x) for x in q]
        R9, p, _ = axis_chain_forward(self.axis, self.axis_sign, self.offsets, self.p_tip, s, c)
        return R9, p


@functools.cache
def arm_chain(side: str) -> Chain:
    """Torso to the hand's tool centre point (``{side}_hand_tcp``)."""
    return Chain.between(spec.ROOT_LINK, f"{side}_hand_tcp")


@functools.cache
def leg_chain(side: str) -> Chain:
    """Torso to the sole frame (``{side}_sole``)."""
    return Chain.between(spec.ROOT_LINK, f"{side}_sole")


@functools.cache
def leg_axis_chain(side: str) -> AxisChain:
    """:func:`leg_chain` on plain floats, for the 1 kHz estimator."""
    return AxisChain.of(leg_chain(side))


@dataclasses.dataclass(frozen=True)
class Tree:
    """The whole kinematic tree, for whole-body quantities such as the ZMP.

    Links are in :data:`spec.LINKS` order. For link i, ``parent[i]`` is its
    parent's index (−1 for the torso), ``joint_col[i]`` the column of its
    joint in an actuator-order joint vector (−1 for fixed joints), and
    ``offset[i]``/``axis[i]`` place and orient that joint. ``com`` is each
    link's centre of mass in its own frame, ``mass`` and ``inertia`` (about
    the CoM, in the link frame) its mass properties.
    """

    names: tuple[str, ...]
    parent: np.ndarray
    joint_col: np.ndarray
    offset: np.ndarray
    K: np.ndarray
    K2: np.ndarray
    prismatic_axis: np.ndarray  # (L, 3), nonzero for prismatic joints
    com: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray

    @property
    def total_mass(self) -> float:
        return float(self.mass.sum())

    def link_poses(
        self, R_WT: np.ndarray, p_WT: np.ndarray, joints: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """World poses of every link frame.

        ``R_WT (..., 3, 3)``, ``p_WT (..., 3)``: torso pose. ``joints (..., 30)``
        in actuator order. Returns ``R_WL (..., L, 3, 3)`` and ``p_WL (..., L, 3)``.
        """
        joints = np.asarray(joints, dtype=float)
        batch = joints.shape[:-1]
        L = len(self.names)
        R = np.empty(batch + (L, 3, 3))
        p = np.empty(batch + (L, 3))
        R[..., 0, :, :] = R_WT
        p[..., 0, :] = p_WT
        for i in range(1, L):
            a = self.parent[i]
            Ra = R[..., a, :, :]
            p[..., i, :] = p[..., a, :] + Ra @ self.offset[i]
            col = self.joint_col[i]
            if col < 0:
                R[..., i, :, :] = Ra
            elif self.prismatic_axis[i].any():
                R[..., i, :, :] = Ra
                p[..., i, :] += (Ra @ self.prismatic_axis[i]) * joints[..., col, None]
            else:
                R[..., i, :, :] = Ra @ rotation_about(self.K[i], self.K2[i], joints[..., col])
        return R, p

    def com_positions(self, R_WL: np.ndarray, p_WL: np.ndarray) -> np.ndarray:
        """World positions of every link's centre of mass, ``(..., L, 3)``."""
        return p_WL + np.einsum("...lij,lj->...li", R_WL, self.com)


@functools.cache
def robot_tree() -> Tree:
    """The :class:`Tree` of the nominal robot."""
    names = tuple(link.name for link in spec.LINKS)
    index = {n: i for i, n in enumerate(names)}
    parent_joint = {j.child: j for j in spec.JOINTS}
    if names[0] != spec.ROOT_LINK:
        raise ValueError("the root link must come first in spec.LINKS")
    L = len(names)
    parent = -np.ones(L, dtype=int)
    joint_col = -np.ones(L, dtype=int)
    offset = np.zeros((L, 3))
    K = np.zeros((L, 3, 3))
    prismatic = np.zeros((L, 3))
    for i, name in enumerate(names[1:], start=1):
        j = parent_joint[name]
        parent[i] = index[j.parent]
        if parent[i] >= i:
            raise ValueError("spec.LINKS must list parents before children")
        offset[i] = j.p_PJ
        if j.kind != "fixed":
            joint_col[i] = spec.ACTUATED_JOINTS.index(j.name)
            if j.kind == "prismatic":
                prismatic[i] = j.axis
            else:
                K[i] = _skew(np.array(j.axis, dtype=float))
    return Tree(
        names=names,
        parent=parent,
        joint_col=joint_col,
        offset=offset,
        K=K,
        K2=K @ K,
        prismatic_axis=prismatic,
        com=np.array([link.p_LS for link in spec.LINKS]),
        mass=np.array([link.mass for link in spec.LINKS]),
        inertia=np.array([spec.inertia_about_com(link) for link in spec.LINKS]),
    )
