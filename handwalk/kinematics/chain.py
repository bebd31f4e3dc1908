"""Forward kinematics of the humanoid: vectorized numpy, and the compiled
axis-chain kernel (:func:`axis_chain_frames`) of the arm and leg chains.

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
from handwalk.util.jit import kernel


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


@kernel
def axis_chain_frames(axis, axis_sign, offsets, p_tip, q, R, p, axes, origins):
    """Forward kinematics of a chain whose joints all turn about ± a
    coordinate axis of their frame (``axis[i]`` in 0, 1, 2 for x, y, z, with
    ``axis_sign[i]``), with joint origins ``offsets (n, 3)`` and a tip at
    ``p_tip`` parallel to the last joint frame, at joint angles ``q (n,)``
    (rad): the one implementation, compiled.

    Writes the tip rotation in the base frame into ``R`` (nine entries,
    row-major), the tip position into ``p`` (three), and each joint's axis
    and origin in the base frame into ``axes (n, 3)`` and ``origins (n, 3)``
    (for Jacobians). Turning about a coordinate axis only mixes two columns
    of R.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    px = py = pz = 0.0
    for i in range(axis.shape[0]):
        ox, oy, oz = offsets[i, 0], offsets[i, 1], offsets[i, 2]
        px = px + r00 * ox + r01 * oy + r02 * oz
        py = py + r10 * ox + r11 * oy + r12 * oz
        pz = pz + r20 * ox + r21 * oy + r22 * oz
        g = axis_sign[i]
        si, ci = g * math.sin(q[i]), math.cos(q[i])
        a = axis[i]
        if a == 0:
            r01, r02 = ci * r01 + si * r02, ci * r02 - si * r01
            r11, r12 = ci * r11 + si * r12, ci * r12 - si * r11
            r21, r22 = ci * r21 + si * r22, ci * r22 - si * r21
            axes[i, 0], axes[i, 1], axes[i, 2] = g * r00, g * r10, g * r20
        elif a == 1:
            r00, r02 = ci * r00 - si * r02, si * r00 + ci * r02
            r10, r12 = ci * r10 - si * r12, si * r10 + ci * r12
            r20, r22 = ci * r20 - si * r22, si * r20 + ci * r22
            axes[i, 0], axes[i, 1], axes[i, 2] = g * r01, g * r11, g * r21
        else:
            r00, r01 = ci * r00 + si * r01, ci * r01 - si * r00
            r10, r11 = ci * r10 + si * r11, ci * r11 - si * r10
            r20, r21 = ci * r20 + si * r21, ci * r21 - si * r20
            axes[i, 0], axes[i, 1], axes[i, 2] = g * r02, g * r12, g * r22
        origins[i, 0], origins[i, 1], origins[i, 2] = px, py, pz
    ox, oy, oz = p_tip[0], p_tip[1], p_tip[2]
    p[0] = px + r00 * ox + r01 * oy + r02 * oz
    p[1] = py + r10 * ox + r11 * oy + r12 * oz
    p[2] = pz + r20 * ox + r21 * oy + r22 * oz
    R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8] = r00, r01, r02, r10, r11, r12, r20, r21, r22


@dataclasses.dataclass(frozen=True)
class AxisChain:
    """A :class:`Chain` reduced for :func:`axis_chain_frames`: each joint's
    coordinate axis (0, 1, 2) and its sign, the joint origins and the tip,
    as arrays."""

    axis: np.ndarray  # (n,) int
    axis_sign: np.ndarray  # (n,)
    offsets: np.ndarray  # (n, 3), m
    p_tip: np.ndarray  # (3,), m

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
        return cls(np.array(axis, dtype=np.int64), np.array(sign), np.array(c.offsets, dtype=float).reshape(-1, 3),
                   np.array(c.p_tip, dtype=float))

    @property
    def size(self) -> int:
        return int(self.axis.shape[0])

    @staticmethod
    def stacked(chains) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The axes, signs, offsets and tips of equally long ``chains``
        stacked along a first axis (one row per chain), for a kernel that
        runs them side by side."""
        return (np.stack([c.axis for c in chains]), np.stack([c.axis_sign for c in chains]),
                np.stack([c.offsets for c in chains]), np.stack([c.p_tip for c in chains]))

    def frames(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:func:`axis_chain_frames` at ``q``: R (nine, row-major), p (3,),
        the joint axes and the joint origins (n, 3), all in the base frame."""
        n = self.size
        R, p, axes, origins = np.empty(9), np.empty(3), np.empty((n, 3)), np.empty((n, 3))
        axis_chain_frames(self.axis, self.axis_sign, self.offsets, self.p_tip, np.asarray(q, dtype=float),
                          R, p, axes, origins)
        return R, p, axes, origins

    def forward_one(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Tip pose ``R (3, 3)``, ``p (3,)`` in the base frame for one sample
        of joint angles."""
        R, p, _, _ = self.frames(q)
        return R.reshape(3, 3), p


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    arm_axis_chain("l").frames(np.zeros(7))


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
    """:func:`leg_chain` for :func:`axis_chain_frames`."""
    return AxisChain.of(leg_chain(side))


@functools.cache
def arm_axis_chain(side: str) -> AxisChain:
    """:func:`arm_chain` for :func:`axis_chain_frames`."""
    return AxisChain.of(arm_chain(side))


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
