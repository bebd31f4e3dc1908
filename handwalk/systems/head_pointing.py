"""Keeping the hand and the target in view: the neck's pan and tilt.

:class:`NeckPointing` aims the head between the tracked hand and target
markers (the mean of the pan and tilt angles that point at each, so that a
near hand low in the view and a far target high in it are both framed),
each taken in the torso frame where the head was when it saw them. A hand
marker gone stale (out of view, or hidden) is aimed at where the encoders
put it, p_TM through the arm chain: the robot knows where its own hand is,
so the head keeps framing it instead of turning to the target alone, which
would take the hand further out of view. Until the target is seen, and
while it is stale with no hand input, it holds its last aim. The angles
move toward the aim at most ``max_rate_rad_s``.

:class:`NeckCommand` writes those angles over the neck entries of the
compensator's desired joint state (the compensator holds the neck at its
initial posture).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from handwalk.constants import CONTROL_PERIOD_S
from handwalk.model import robot as robot_model
from handwalk.vision.head_geometry import hand_marker_in_torso
from handwalk.vision.head_pointing import neck_angles_toward, rate_limited


class NeckPointing(LeafSystem):
    """Inputs ``markers`` (8) and ``markers_in_torso`` (6) of the stereo
    tracker, and, when ``side`` is given, ``joint_positions`` (the encoders,
    :data:`robot_model.NUM_JOINTS`) for the hand on that side. Output
    ``neck`` (4): pan, tilt (rad) and their rates (rad/s). State: the
    angles, starting at ``initial_pan_tilt``."""

    def __init__(self, initial_pan_tilt, max_rate_rad_s: float = 0.8, max_marker_age_s: float = 0.5,
                 side: str | None = None):
        super().__init__()
        self._max_step = max_rate_rad_s * CONTROL_PERIOD_S
        self._max_age = max_marker_age_s
        self._side = side
        self._markers = self.DeclareVectorInputPort("markers", 8)
        self._markers_T = self.DeclareVectorInputPort("markers_in_torso", 6)
        self._joints = self.DeclareVectorInputPort("joint_positions", robot_model.NUM_JOINTS) if side else None
        self._angles = self.DeclareDiscreteState(np.array([*initial_pan_tilt, 0.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)
        self.DeclareStateOutputPort("neck", self._angles)

    def _update(self, context, state):
        x = state.get_mutable_vector(self._angles).get_mutable_value()
        ages = self._markers.Eval(context)[6:8]
        points = np.array(self._markers_T.Eval(context))
        fresh = [ages[0] <= self._max_age, ages[1] <= self._max_age]
        if not fresh[0] and self._side is not None and fresh[1]:
            points[:3] = hand_marker_in_torso(np.asarray(self._joints.Eval(context)), self._side)
            fresh[0] = True
        aims = [neck_angles_toward(points[3 * k : 3 * k + 3]) for k in (0, 1) if fresh[k]]
        if not aims:
            x[2:] = 0.0
            return
        pan = sum(a[0] for a in aims) / len(aims)
        tilt = sum(a[1] for a in aims) / len(aims)
        new_pan, new_tilt = rate_limited(x[0], pan, self._max_step), rate_limited(x[1], tilt, self._max_step)
        x[2:] = [(new_pan - x[0]) / CONTROL_PERIOD_S, (new_tilt - x[1]) / CONTROL_PERIOD_S]
        x[:2] = [new_pan, new_tilt]


class NeckCommand(LeafSystem):
    """``desired_state`` (60: q_d, v_d in actuator order) with the neck's
    entries replaced by input ``neck`` (4: pan, tilt, their rates)."""

    def __init__(self):
        super().__init__()
        n = robot_model.NUM_JOINTS
        self._q = [int(i) for i in robot_model.NECK]
        self._v = [n + i for i in self._q]
        self._state_in = self.DeclareVectorInputPort("desired_state", 2 * n)
        self._neck = self.DeclareVectorInputPort("neck", 4)
        self.DeclareVectorOutputPort("desired_state", 2 * n, self._calc)

    def _calc(self, context, output: BasicVector):
        x = np.array(self._state_in.Eval(context))
        neck = self._neck.Eval(context)
        x[self._q] = neck[:2]
        x[self._v] = neck[2:]
        output.SetFromVector(x)
