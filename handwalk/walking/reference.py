"""The whole-body reference trajectory passed from the pattern generator to
the balance compensator.

A :class:`WalkingReference` is immutable: its arrays are read-only and it
copies as itself, which makes it safe (and free) to keep in Drake abstract
state, where Drake clones state values on every event. It is sampled every
``dt`` seconds (5 ms) from ``t0`` and interpolated linearly in between by
:meth:`WalkingReference.sample` (every channel, as arrays) and by
:meth:`WalkingReference.balance_sample` (the 15 entries of :class:`REF`, as
floats), which the 1 kHz compensator calls every tick. All continuous
channels are packed into one ``(N, D)`` array at construction, so a sample is
one blend of two rows.

Frames (monogram notation): W world, T torso, F a sole frame
``{side}_sole``, H a hand's tool centre point ``{side}_hand_tcp``. Arrays
indexed by side use the order of :data:`SIDES`, ``("l", "r")``.
"""

from __future__ import annotations

import bisect
import dataclasses
import math

import numpy as np

from handwalk.kinematics.rotations import quaternion_to_matrix, rot_z
from handwalk.model import robot
from handwalk.walking.gait import Phase
from handwalk.util.immutable import CopiesAsItself

NUM_JOINTS = robot.NUM_JOINTS


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) ``(..., 4)`` of rotation matrices
    ``(..., 3, 3)``, with w ≥ 0, by the largest-pivot method."""
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    t = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], axis=-1)
    k = np.argmax(t, axis=-1)
    s = 0.5 / np.sqrt(np.take_along_axis(t, k[..., None], axis=-1)[..., 0])
    d21, d12 = R[..., 2, 1], R[..., 1, 2]
    d02, d20 = R[..., 0, 2], R[..., 2, 0]
    d10, d01 = R[..., 1, 0], R[..., 0, 1]
    cand = [
        np.stack([0.25 / s, (d21 - d12) * s, (d02 - d20) * s, (d10 - d01) * s], axis=-1),
        np.stack([(d21 - d12) * s, 0.25 / s, (d01 + d10) * s, (d02 + d20) * s], axis=-1),
        np.stack([(d02 - d20) * s, (d01 + d10) * s, 0.25 / s, (d12 + d21) * s], axis=-1),
        np.stack([(d10 - d01) * s, (d02 + d20) * s, (d12 + d21) * s, 0.25 / s], axis=-1),
    ]
    q = cand[0]
    for i in range(1, 4):
        q = np.where((k == i)[..., None], cand[i], q)
    q = q * np.where(q[..., :1] < 0.0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


class ReferenceSample:
    """The reference at one time ``t`` (s). Arrays are fresh copies.

    p_WT (3,) m, v_WT (3,) m/s: torso position and velocity in world.
    yaw_T (rad): torso heading; the torso is kept upright, so R_WT = Rz(yaw_T).
    p_WF (2, 3) m, yaw_F (2,) rad: sole poses (soles are flat), l then r.
    p_WH (2, 3) m, quat_WH (2, 4) (w, x, y, z): hand TCP poses, l then r.
    q (30,) rad (m for grippers), v (30,) rad/s: joint angles and velocities
        in actuator order (:data:`spec.ACTUATED_JOINTS`).
    p_zmp (2,) m: desired ZMP in world.
    phase (:class:`Phase`), step_index (int): support phase and the walk-wide
        index of the step being executed.
    Derived on access: R_WT (3, 3), R_WF (2, 3, 3), R_WH (2, 3, 3).
    """

    __slots__ = ("t", "p_WT", "v_WT", "yaw_T", "p_WF", "yaw_F", "p_WH", "quat_WH", "q", "v", "p_zmp", "phase", "step_index")

    def __init__(self, t, row, phase, step_index, layout):
        self.t = t
        self.p_WT = row[layout["p_WT"]]
        self.v_WT = row[layout["v_WT"]]
        self.yaw_T = float(row[layout["yaw_T"]])
        self.p_WF = row[layout["p_WF"]].reshape(2, 3)
        self.yaw_F = row[layout["yaw_F"]]
        self.p_WH = row[layout["p_WH"]].reshape(2, 3)
        quat = row[layout["quat_WH"]].reshape(2, 4)
        self.quat_WH = quat / np.sqrt((quat * quat).sum(axis=1, keepdims=True))
        self.q = row[layout["q"]]
        self.v = row[layout["v"]]
        self.p_zmp = row[layout["p_zmp"]]
        self.phase = phase
        self.step_index = step_index

    @property
    def R_WT(self) -> np.ndarray:
        return rot_z(self.yaw_T)

    @property
    def R_WF(self) -> np.ndarray:
        return np.array([rot_z(float(y)) for y in self.yaw_F])

    @property
    def R_WH(self) -> np.ndarray:
        return quaternion_to_matrix(self.quat_WH)

    def __repr__(self) -> str:
        return f"ReferenceSample(t={self.t:.3f}, phase={Phase(self.phase).name}, step={self.step_index})"


def _layout() -> dict[str, slice]:
    sizes = [("p_WT", 3), ("v_WT", 3), ("yaw_T", 1), ("p_WF", 6), ("yaw_F", 2), ("p_WH", 6),
             ("quat_WH", 8), ("q", NUM_JOINTS), ("v", NUM_JOINTS), ("p_zmp", 2)]
    out, i = {}, 0
    for name, n in sizes:
        out[name] = slice(i, i + n) if n > 1 else i
        i += n
    out["_width"] = i
    return out


_LAYOUT = _layout()


# ---------------------------------------------------------------------------
# The balance sample: what the 1 kHz compensator tracks, as a flat vector.
# ---------------------------------------------------------------------------

#: Support codes of the balance sample: the values of :class:`Phase`.
SUPPORT_DOUBLE, SUPPORT_LEFT, SUPPORT_RIGHT = float(Phase.DOUBLE), float(Phase.LEFT), float(Phase.RIGHT)


class REF:
    """Slices of the balance sample vector: torso position p_WT (m) and yaw
    (rad), each sole's position p_WF (m) and yaw (rad) on level ground, the
    desired ZMP (x, y) (m), all in world, and the support code (SUPPORT_*)."""

    torso_p = slice(0, 3)
    torso_yaw = 3
    foot_p = (slice(4, 7), slice(8, 11))  # left, right
    foot_yaw = (7, 11)
    zmp = slice(12, 14)
    support = 14
    size = 15


def pack_reference(p_WT, yaw_T, p_WFl, yaw_l, p_WFr, yaw_r, zmp_xy, support) -> np.ndarray:
    """The :class:`REF` vector: torso position p_WT (m) and yaw (rad), the
    left and right sole positions p_WF (m) and yaws (rad), the desired ZMP
    (x, y) (m), all in world, and the support code (SUPPORT_*)."""
    v = np.zeros(REF.size)
    v[REF.torso_p] = p_WT
    v[REF.torso_yaw] = yaw_T
    v[REF.foot_p[0]] = p_WFl
    v[REF.foot_yaw[0]] = yaw_l
    v[REF.foot_p[1]] = p_WFr
    v[REF.foot_yaw[1]] = yaw_r
    v[REF.zmp] = zmp_xy
    v[REF.support] = support
    return v


class ConstantBalanceReference(CopiesAsItself):
    """A reference that stands still: :meth:`balance_sample` gives the same
    :class:`REF` vector at every time. What the compensator tracks while
    the robot only stands (a :class:`WalkingReference` is the other kind:
    both offer ``balance_sample(t)``)."""

    def __init__(self, ref):
        row = [float(x) for x in np.ravel(ref)]
        if len(row) != REF.size:
            raise ValueError(f"a balance reference is {REF.size} numbers, got {len(row)}")
        if not all(map(math.isfinite, row)):
            raise ValueError("a balance reference must be finite")
        self._row = row

    def balance_sample(self, t: float) -> list[float]:
        """The :class:`REF` vector (a fresh list), whatever ``t`` (s)."""
        return self._row[:]


def _balance_columns() -> list[int]:
    """Columns of the packed row that make a :class:`REF` vector, in order
    (the support code, which is not interpolated, excepted)."""
    L = _LAYOUT
    p_WT, p_WF, yaw_F, zmp = (range(L[k].start, L[k].stop) for k in ("p_WT", "p_WF", "yaw_F", "p_zmp"))
    p_WF, yaw_F = list(p_WF), list(yaw_F)
    return [*p_WT, L["yaw_T"], *p_WF[0:3], yaw_F[0], *p_WF[3:6], yaw_F[1], *zmp]


def _frozen(a, shape=None) -> np.ndarray:
    a = np.array(a, dtype=float)
    if shape is not None and a.shape != shape:
        raise ValueError(f"expected shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError("reference arrays must be finite")
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True, eq=False)
class WalkingReference(CopiesAsItself):
    """A whole-body reference trajectory on a uniform time grid.

    Samples k = 0..N−1 at times t0 + k·dt (s). Per sample:

    p_WT ``(N, 3)`` m, v_WT ``(N, 3)`` m/s: torso position and velocity.
    yaw_T ``(N,)`` rad: torso heading (R_WT = Rz(yaw_T), the torso is upright).
    p_WF ``(2, N, 3)`` m, yaw_F ``(2, N)`` rad: sole poses, l then r.
    p_WH ``(2, N, 3)`` m, R_WH ``(2, N, 3, 3)``: hand TCP poses, l then r.
    q ``(N, 30)``, v ``(N, 30)``: joint angles (rad, m) and velocities in
        actuator order.
    p_zmp_desired ``(N, 2)`` m: the desired ZMP.
    p_zmp ``(N, 2)`` m: the multibody ZMP of this trajectory (Eq. 1), for
        diagnostics.
    com_lipm ``(N, 2)`` m, comd_lipm ``(N, 2)`` m/s: the LIPM solution that
        seeded the generation; the next regeneration starts its LIPM from
        here, so consecutive LIPM plans join smoothly.
    phase_times ``(P,)`` s, phase_values ``(P,)``, phase_steps ``(P,)``: the
        support phase (:class:`Phase`) and step index from each time on.
    plan: the StepPlan this reference realizes (or None for standing).
    """

    t0: float
    dt: float
    p_WT: np.ndarray
    v_WT: np.ndarray
    yaw_T: np.ndarray
    p_WF: np.ndarray
    yaw_F: np.ndarray
    p_WH: np.ndarray
    R_WH: np.ndarray
    q: np.ndarray
    v: np.ndarray
    p_zmp_desired: np.ndarray
    p_zmp: np.ndarray
    com_lipm: np.ndarray
    comd_lipm: np.ndarray
    phase_times: np.ndarray
    phase_values: np.ndarray
    phase_steps: np.ndarray
    plan: object = None

    def __post_init__(self):
        if not (math.isfinite(self.t0) and self.dt > 0.0):
            raise ValueError(f"need a finite t0 and a positive dt, got {self.t0}, {self.dt}")
        N = np.shape(self.p_WT)[0]
        if N < 2:
            raise ValueError("a reference needs at least two samples")
        J = NUM_JOINTS
        shapes = dict(
            p_WT=(N, 3), v_WT=(N, 3), yaw_T=(N,), p_WF=(2, N, 3), yaw_F=(2, N), p_WH=(2, N, 3),
            R_WH=(2, N, 3, 3), q=(N, J), v=(N, J), p_zmp_desired=(N, 2), p_zmp=(N, 2),
            com_lipm=(N, 2), comd_lipm=(N, 2),
        )
        for name, shape in shapes.items():
            object.__setattr__(self, name, _frozen(getattr(self, name), shape))
        pt = np.array(self.phase_times, dtype=float)
        pv = np.array(self.phase_values, dtype=int)
        ps = np.array(self.phase_steps, dtype=int)
        if pt.ndim != 1 or pv.shape != pt.shape or ps.shape != pt.shape or pt.size == 0:
            raise ValueError("phase_times, phase_values and phase_steps must be equal-length, non-empty")
        for a in (pt, pv, ps):
            a.setflags(write=False)
        object.__setattr__(self, "phase_times", pt)
        object.__setattr__(self, "phase_values", pv)
        object.__setattr__(self, "phase_steps", ps)
        # Precomputed for sample(): one packed row per sample, and plain lists.
        L = _LAYOUT
        packed = np.empty((N, L["_width"]))
        packed[:, L["p_WT"]] = self.p_WT
        packed[:, L["v_WT"]] = self.v_WT
        packed[:, L["yaw_T"]] = np.unwrap(self.yaw_T)
        packed[:, L["p_WF"]] = np.swapaxes(self.p_WF, 0, 1).reshape(N, 6)
        packed[:, L["yaw_F"]] = np.unwrap(self.yaw_F, axis=1).T
        packed[:, L["p_WH"]] = np.swapaxes(self.p_WH, 0, 1).reshape(N, 6)
        quat = matrix_to_quat(self.R_WH)  # (2, N, 4)
        # Keep consecutive quaternions in one hemisphere so that blending works.
        for s in range(2):
            flip = np.cumprod(np.where((quat[s, 1:] * quat[s, :-1]).sum(axis=1) < 0.0, -1.0, 1.0))
            quat[s, 1:] *= flip[:, None]
        packed[:, L["quat_WH"]] = np.swapaxes(quat, 0, 1).reshape(N, 8)
        packed[:, L["q"]] = self.q
        packed[:, L["v"]] = self.v
        packed[:, L["p_zmp"]] = self.p_zmp_desired
        packed.setflags(write=False)
        object.__setattr__(self, "_packed", packed)
        # The balance sample's columns as Python floats: interpolating 14
        # floats costs less than one numpy call on the whole row.
        object.__setattr__(self, "_balance_rows", packed[:, _balance_columns()].tolist())
        object.__setattr__(self, "_phase_list", pt.tolist())
        object.__setattr__(self, "_phase_values_list", [Phase(int(v)) for v in pv])
        object.__setattr__(self, "_phase_steps_list", ps.tolist())

    @property
    def num_samples(self) -> int:
        return self.p_WT.shape[0]

    @property
    def t_end(self) -> float:
        """Time of the last sample (s); sample() holds it afterwards."""
        return self.t0 + (self.num_samples - 1) * self.dt

    @property
    def times(self) -> np.ndarray:
        return self.t0 + self.dt * np.arange(self.num_samples)

    @property
    def R_WT(self) -> np.ndarray:
        """``(N, 3, 3)`` torso orientations, Rz(yaw_T)."""
        return rot_z(self.yaw_T)

    def index_at(self, t: float) -> int:
        """The sample at or just before ``t``, clamped to the grid."""
        k = int(math.floor((t - self.t0) / self.dt + 1e-9))
        return min(max(k, 0), self.num_samples - 1)

    def _phase_index(self, t: float) -> int:
        """Which support phase holds at time ``t`` (s): the last to start at
        or before t, the first before the first. Phase changes within 1 ns
        count as reached (step times are sums of floats and fall on control
        ticks)."""
        return max(bisect.bisect_right(self._phase_list, t + 1e-9) - 1, 0)

    def balance_sample(self, t: float) -> list[float]:
        """The :class:`REF` vector at time ``t`` (s) as plain floats: exactly
        the entries of :meth:`sample` (same blend, same clamping) that the
        balance compensator tracks, for its 1 kHz tick."""
        rows = self._balance_rows
        x = (t - self.t0) / self.dt
        last = len(rows) - 1
        if x <= 0.0:
            row = rows[0][:]
        elif x >= last:
            row = rows[last][:]
        else:
            k = int(x)
            w = x - k
            u = 1.0 - w
            row = [a * u + b * w for a, b in zip(rows[k], rows[k + 1])]
        row.append(float(self._phase_values_list[self._phase_index(t)]))
        return row

    def sample(self, t: float) -> ReferenceSample:
        """The reference at time ``t`` (s), linearly interpolated between the
        5 ms samples and held constant outside [t0, t_end]. Hand orientations
        are blended as quaternions and renormalized. Cost: a few µs."""
        x = (t - self.t0) / self.dt
        N = self.num_samples
        if x <= 0.0:
            row = self._packed[0].copy()
        elif x >= N - 1:
            row = self._packed[N - 1].copy()
        else:
            k = int(x)
            w = x - k
            row = self._packed[k] * (1.0 - w) + self._packed[k + 1] * w
        if x >= N - 1:
            # At rest past the end of the trajectory: velocities are zero.
            row[_LAYOUT["v_WT"]] = 0.0
            row[_LAYOUT["v"]] = 0.0
        i = self._phase_index(t)
        return ReferenceSample(t, row, self._phase_values_list[i], self._phase_steps_list[i], _LAYOUT)
