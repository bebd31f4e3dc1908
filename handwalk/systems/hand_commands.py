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
from handwalk.systems.hand_pose_vector import HAND_SLOT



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


class ProfileHandCommand(LeafSystem):
    """Hands held at their start poses, the ``moving`` ones optionally
    following a circle (the ``stand`` and ``fixed_hand`` scenarios).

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
    ):
        super().__init__()
        self.set_name("hand_command")
        self._start = np.array(start_hand_poses, dtype=float)
        for side in moving:
            self._start[HAND_SLOT[side]][9:12] += offset_m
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
