"""Hand command sources: the desired hand poses in world, at 1 kHz.

Every source outputs the 24-vector of :mod:`handwalk.systems.hand_pose_vector`
(both hands, world frame) from discrete state updated every millisecond, so
downstream systems see a sampled command exactly as from a real operator
station.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from handwalk.constants import CONTROL_PERIOD_S
from handwalk.kinematics.rotations import is_rotation
from handwalk.systems.bundled import BundledOutputs, bundle_size, part_slices
from handwalk.systems.hand_pose_vector import HAND_COMMAND_SIZE, HAND_SLOT
from handwalk.walking import hand_filter as hf
from handwalk.walking.gait import StepPlan, walking_frame


def circle_offset(t: float, radius_m: float, period_s: float) -> np.ndarray:
    """Offset (m, world) along a circle in the y–z plane that starts at its
    lowest point at t = 0 and moves at constant speed 2πr/T."""
    return np.array(_circle_floats(t, radius_m, period_s))


def _circle_floats(t: float, radius_m: float, period_s: float) -> tuple[float, float, float]:
    """:func:`circle_offset` as three plain floats."""
    phase = 2.0 * math.pi * t / period_s
    return 0.0, radius_m * math.sin(phase), radius_m * (1.0 - math.cos(phase))


def linear_offset(t: float, velocity, t_start: float, duration: float, ramp_s: float = 0.5) -> np.ndarray:
    """Offset (m, world) of a translation at ``velocity`` (m/s) from
    ``t_start`` for ``duration`` seconds, the speed ramping up and down
    linearly over ``ramp_s`` at each end (so the hand never jerks); the total
    displacement is velocity · (duration − ramp_s)."""
    if duration <= 0.0 or t <= t_start:
        return np.zeros(3)
    return np.asarray(velocity, dtype=float) * _linear_distance(t, t_start, duration, ramp_s)


def _linear_distance(t: float, t_start: float, duration: float, ramp_s: float = 0.5) -> float:
    """The distance factor s of :func:`linear_offset` (offset = velocity · s,
    s in full-speed seconds), 0 before the start."""
    ramp = min(ramp_s, 0.5 * duration)
    if duration <= 0.0 or t <= t_start:
        return 0.0
    tau = min(t - t_start, duration)
    # Distance covered, in units of full-speed seconds: the integral of the
    # trapezoidal speed profile.
    if tau < ramp:
        s = 0.5 * tau * tau / ramp
    elif tau < duration - ramp:
        s = tau - 0.5 * ramp
    else:
        r = duration - tau
        s = (duration - ramp) - 0.5 * r * r / ramp
    return s


def moved_start_poses(start_hand_poses: np.ndarray, moving, offset_m, yaw_rad: float = 0.0) -> np.ndarray:
    """The 24-vector of start poses with the ``moving`` hands displaced by
    ``offset_m`` (m, world) and turned by ``yaw_rad`` about the world z axis
    through the hand point (R_WH ← Rz(yaw) R_WH)."""
    out = np.array(start_hand_poses, dtype=float)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    for side in moving:
        slot = out[HAND_SLOT[side]]
        slot[9:12] += np.asarray(offset_m, dtype=float)
        slot[:9] = (Rz @ slot[:9].reshape(3, 3)).reshape(9)
    return out


class ProfileHandCommand(LeafSystem):
    """Hands held at their start poses, the ``moving`` ones optionally
    following a circle (the ``stand`` and ``fixed_hand`` scenarios), or a
    linear move (hands carried along a straight walk).

    Output ``desired_hand_poses``: [R_WHl, p_WHl, R_WHr, p_WHr] (24).
    """

    def __init__(
        self,
        start_hand_poses: np.ndarray,
        moving: list[str],
        offset_m: np.ndarray,
        radius_m: float = 0.0,
        period_s: float = 1.0,
        velocity_m_s=(0.0, 0.0, 0.0),
        move_start_s: float = 0.0,
        move_duration_s: float = 0.0,
        yaw_rad: float = 0.0,
    ):
        super().__init__()
        self.set_name("hand_command")
        self._start = moved_start_poses(start_hand_poses, moving, offset_m, yaw_rad)
        self._position_slots = [HAND_SLOT[s].start + 9 for s in moving]
        self._radius = float(radius_m)
        self._period = float(period_s)
        self._linear = (np.asarray(velocity_m_s, dtype=float), float(move_start_s), float(move_duration_s))
        # The same as plain floats for the 1 kHz update.
        self._start_list = self._start.tolist()
        self._velocity = [float(v) for v in self._linear[0]]
        state = self.DeclareDiscreteState(BasicVector(self._start))
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)
        self.DeclareStateOutputPort("desired_hand_poses", state)

    def _update(self, context, discrete_state):
        # The value at the next tick, so that the sample held over
        # [t + Δt, t + 2Δt) is the profile at t + Δt. On plain floats: the
        # numpy version spent most of its time creating 3-vectors.
        t = context.get_time() + CONTROL_PERIOD_S
        out = self._start_list[:]
        d = [0.0, 0.0, 0.0]
        _, move_start, move_duration = self._linear
        if move_duration > 0.0:
            s = _linear_distance(t, move_start, move_duration)
            d = [0.0 + v * s for v in self._velocity]
        if self._radius > 0.0:
            d = [a + b for a, b in zip(d, _circle_floats(t, self._radius, self._period))]
        if any(d):
            for k in self._position_slots:
                out[k : k + 3] = [x + dx for x, dx in zip(out[k : k + 3], d)]
        discrete_state.get_mutable_value(0)[:] = out


class WalkingFrameHandCommand(LeafSystem):
    """Hands carried along a walk: both hands keep the pose they have at
    t = 0 relative to the walk's walking frame B (:func:`gait.walking_frame`,
    the feet's mean pose averaged over one step period, so it moves at the
    body's pace and turns with it): X_WH(t) = X_WB(t) X_BH, with
    X_BH = X_WB(0)⁻¹ X_WH(0). B is on the ground, z up.

    Output ``desired_hand_poses``: [R_WHl, p_WHl, R_WHr, p_WHr] (24).
    """

    def __init__(self, start_hand_poses: np.ndarray, walk: StepPlan, duration_s: float):
        super().__init__()
        self.set_name("hand_command")
        start = np.asarray(start_hand_poses, dtype=float)
        if start.shape != (HAND_COMMAND_SIZE,):
            raise ValueError(f"start_hand_poses must be a {HAND_COMMAND_SIZE}-vector, got shape {start.shape}")
        if not (math.isfinite(duration_s) and duration_s > 0.0):
            raise ValueError(f"duration_s must be positive, got {duration_s}")
        # The frame tabulated at the control rate over the run (and a tick).
        t = np.arange(int(math.ceil(duration_s / CONTROL_PERIOD_S)) + 2) * CONTROL_PERIOD_S
        p_B, yaw = walking_frame(walk, t, dt=CONTROL_PERIOD_S)
        self._p_B = p_B.tolist()
        self._cos = np.cos(yaw).tolist()
        self._sin = np.sin(yaw).tolist()
        # X_BH of each hand from the pose at t = 0.
        c0, s0 = self._cos[0], self._sin[0]
        R_BW = np.array([[c0, s0, 0.0], [-s0, c0, 0.0], [0.0, 0.0, 1.0]])
        self._hands_B = []
        for side in ("l", "r"):
            slot = start[HAND_SLOT[side]]
            R_BH = R_BW @ slot[:9].reshape(3, 3)
            p_BH = R_BW @ (slot[9:12] - np.array([p_B[0, 0], p_B[0, 1], 0.0]))
            self._hands_B.append((R_BH.tolist(), p_BH.tolist()))
        state = self.DeclareDiscreteState(BasicVector(start))
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)
        self.DeclareStateOutputPort("desired_hand_poses", state)

    def poses_at(self, t: float) -> list[float]:
        """The 24-vector command at time t (s), the frame held after the table."""
        k = min(max(int(round(t / CONTROL_PERIOD_S)), 0), len(self._cos) - 1)
        c, s = self._cos[k], self._sin[k]
        x, y = self._p_B[k]
        out = []
        for R_BH, p_BH in self._hands_B:
            for row in ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)):
                out += [row[0] * R_BH[0][j] + row[1] * R_BH[1][j] + row[2] * R_BH[2][j] for j in range(3)]
            out += [x + c * p_BH[0] - s * p_BH[1], y + s * p_BH[0] + c * p_BH[1], p_BH[2]]
        return out

    def _update(self, context, discrete_state):
        # The value at the next tick, as ProfileHandCommand does.
        discrete_state.get_mutable_value(0)[:] = self.poses_at(context.get_time() + CONTROL_PERIOD_S)


#: Per-hand state layout of the jump filter (:class:`JumpFilterTick`): R_cmd
#: (9), p_cmd (3), d, ḋ, φ, φ̇ (3 each).
_FILTER_HAND_SIZE = 24


#: The parts of :class:`JumpFilterTick`'s ``step`` port, in order, and the
#: output ports of :class:`HandCommandFilter`: (name, size); the state after
#: the tick, which only the update reads, is no port.
FILTER_LAYOUT = (("desired_hand_poses", HAND_COMMAND_SIZE), ("position_deficit", 12),
                 (None, 2 * _FILTER_HAND_SIZE))
_NEXT_STATE = part_slices(FILTER_LAYOUT)[2]


class JumpFilterTick(LeafSystem):
    """The jump filter's tick as one LeafSystem with one vector output,
    ``step`` (:data:`FILTER_LAYOUT`): this tick's output, its position
    deficit and the state after the tick, which the update stores;
    :class:`HandCommandFilter` is the system to use, and documents it."""

    def __init__(self, initial_hand_poses: np.ndarray, params: hf.JumpFilterParams):
        super().__init__()
        self.set_name("hand_command_filter_tick")
        v = np.asarray(initial_hand_poses, dtype=float)
        if v.shape != (HAND_COMMAND_SIZE,) or not np.isfinite(v).all():
            raise ValueError(f"initial_hand_poses must be a finite {HAND_COMMAND_SIZE}-vector")
        self._params = params
        x0 = np.zeros(2 * _FILTER_HAND_SIZE)
        for k, side in enumerate(("l", "r")):
            x0[k * _FILTER_HAND_SIZE:k * _FILTER_HAND_SIZE + 12] = v[HAND_SLOT[side]]
        self._state = self.DeclareDiscreteState(BasicVector(x0))
        self._input = self.DeclareVectorInputPort("raw_hand_poses", HAND_COMMAND_SIZE)
        self._step_port = self.DeclareVectorOutputPort(
            "step", bundle_size(FILTER_LAYOUT), self._calc_step,
            prerequisites_of_calc={self.xd_ticket(), self._input.ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)

    @property
    def params(self) -> hf.JumpFilterParams:
        """The jump filter's parameters."""
        return self._params

    def _step(self, context) -> tuple[list[float] | None, list[float]]:
        """This tick's new state (None to keep it) and output."""
        raw = self._input.Eval(context).tolist()
        x = context.get_discrete_state(self._state).get_value().tolist()
        if x[:12] + x[24:36] == raw[:24] and not any(x[12:24]) and not any(x[36:48]):
            return None, raw  # at rest on an unchanged command
        if not (all(map(math.isfinite, raw)) and is_rotation(raw[0:9]) and is_rotation(raw[12:21])):
            return None, raw
        for k in range(2):
            p_last = x[k * _FILTER_HAND_SIZE + 9:k * _FILTER_HAND_SIZE + 12]
            if math.dist(raw[12 * k + 9:12 * k + 12], p_last) > self._params.max_jump:
                return None, raw  # a fault, not a jump (JumpFilterParams.max_jump)
        new_x, out = [], []
        for k in range(2):
            h = x[k * _FILTER_HAND_SIZE:(k + 1) * _FILTER_HAND_SIZE]
            state = hf.HandFilterState(h[0:9], h[9:12], h[12:15], h[15:18], h[18:21], h[21:24])
            r = raw[12 * k:12 * (k + 1)]
            state, R_out, p_out = hf.filter_hand_tick(state, r[:9], r[9:12], self._params, CONTROL_PERIOD_S)
            new_x += state.R_cmd + state.p_cmd + state.d + state.d_rate + state.phi + state.phi_rate
            out += R_out + p_out
        return new_x, out

    def _calc_step(self, context, output):
        new_x, out = self._step(context)
        x = context.get_discrete_state(self._state).get_value().tolist() if new_x is None else new_x
        n = _FILTER_HAND_SIZE
        output.SetFromVector(out + x[12:18] + x[n + 12:n + 18] + x)

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_value(self._state)[:] = self._step_port.Eval(context)[_NEXT_STATE]


class HandCommandFilter(BundledOutputs):
    """The jump filter (:mod:`handwalk.walking.hand_filter`) between a hand
    command source and the controllers that read it.

    A change the hands can follow (up to ``params.max_speed`` and
    ``max_angular_speed``) passes on the very tick it arrives: the output is
    computed from the input (direct feedthrough), so the paper's rule that a
    change reaches the arm joints on the next tick holds through this system.
    A larger change, a jump, is reached smoothly instead, a critically damped
    approach of natural frequency ``params.omega`` (within 5 % after
    4.74/ω s, 1 % after 6.64/ω s, peak speed |Δ|ω/e).

    A command that is not finite or whose orientation is not a rotation is
    passed through untouched (the compensator rejects and counts it) and
    leaves the filter's state as it was.

    Input ``raw_hand_poses`` (24), output ``desired_hand_poses`` (24), both
    [R_WHl, p_WHl, R_WHr, p_WHr], world.
    Output ``position_deficit`` (12): per hand, l then r, the part of the
    command's position not passed yet, d = p_raw − p_out (m, world), and its
    rate ḋ (m/s), after this tick: what the pattern generator needs to
    predict where the output goes while the command holds
    (:class:`handwalk.walking.fast_method.ExtrapolatedHands`).
    State (discrete, 48): per hand the last raw command and the position and
    rotation deficits with their rates, starting from ``initial_hand_poses``
    (where the robot's hands are at t = 0) and zero deficits.

    A Diagram of the :class:`JumpFilterTick` that computes the tick once and
    the C++ Demultiplexer that splits it into these ports.
    """

    def __init__(self, initial_hand_poses: np.ndarray, params: hf.JumpFilterParams = hf.JumpFilterParams()):
        super().__init__(JumpFilterTick(initial_hand_poses, params), "step", FILTER_LAYOUT, "hand_command_filter")

    @property
    def params(self) -> hf.JumpFilterParams:
        """The jump filter's parameters."""
        return self.leaf.params
