"""Reaching by visual servo (paper Sec. 7.4): approach, grasp, lift.

:class:`VisualServoReach` turns the stereo tracker's markers into the hand
twist that the teleop source integrates into the hand command, so the hand
leads toward the target and the walking planner brings the body after it.
Its phases:

1. *approach*: v_W from :func:`handwalk.vision.servo.servo_velocity` toward
   the pre-grasp point (the grasp position backed off along the hand's
   pointing axis), while both markers are fresh (younger than
   ``max_marker_age_s``; else the hand holds still);
2. *final*: once a camera frame puts the hand marker within
   ``pre_grasp_radius_m`` of the pre-grasp point, the servo aims at the
   grasp position itself, slower (``final_speed_m_s``), so the hand comes
   onto the object straight along its pointing axis;
3. *closing*: once the hand marker has been within ``grasp_radius_m`` of
   its grasp position in ``grasp_frames`` consecutive camera frames (the
   paper: "grasps the object if it is settled in a certain distance from
   the hand"), the grasp output turns on and the hand holds still for
   ``close_s`` while the fingers close;
4. *lift*: the hand rises by ``lift_height_m`` at ``lift_speed_m_s``.

In every phase the commanded velocity is bounded to the arm's reach
(:func:`handwalk.kinematics.arm_reach.reach_bounded_velocity`): the hand command,
taken in the believed torso frame, stays inside an ellipsoid about the
nominal hand point (inside the arm's workspace), so the hand leads the body
only as far as the arm IK can follow.

The servo velocity is computed at each new camera frame (the measurement
changes only then) and held; the reach bound is applied at every tick, as
the hand command moves.

State (discrete, 1 kHz): the phase, the consecutive frames within the grasp
radius, the time stamp of the last frame used, when the current phase
began, the grasp time, the held servo velocity; and the twist.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from handwalk.constants import CONTROL_PERIOD_S
from handwalk.systems.hand_pose_vector import HAND_COMMAND_SIZE, unpack_hand
from handwalk.vision.head_geometry import camera_poses_in_torso
from handwalk.kinematics.arm_reach import reach_bounded_velocity
from handwalk.vision.servo import servo_error_m, servo_velocity

APPROACH, FINAL, CLOSING, LIFTING, DONE = 0, 1, 2, 3, 4
_PHASE, _FRAMES_WITHIN, _LAST_FRAME, _PHASE_START, _GRASP_TIME = range(5)
_VELOCITY = slice(5, 8)
_NO_FRAME = -1e9


@dataclasses.dataclass(frozen=True)
class ReachParams:
    """The reach's parameters.

    side: the reaching hand. gain_per_s, max_speed_m_s: the servo law
    toward the pre-grasp point; final_speed_m_s: its speed limit on the
    final approach. grasp_offset_W, pre_grasp_offset_W: where the hand
    marker must sit relative to the target marker for the grasp, and before
    the final approach (m, world). pre_grasp_radius_m: how close to the
    pre-grasp point starts the final approach (m). grasp_radius_m,
    grasp_frames: when to grasp (m, camera frames). close_s: how long the
    hand holds still while the fingers close (s). lift_height_m,
    lift_speed_m_s: the lift. max_marker_age_s: older marker estimates stop
    the hand. reach_centre_T, reach_semi_axes_m: the reach bound, an
    ellipsoid for the commanded hand point in the torso frame: its centre
    and semi-axes (m).
    """

    side: str = "r"
    gain_per_s: float = 1.0
    max_speed_m_s: float = 0.12
    final_speed_m_s: float = 0.04
    grasp_offset_W: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pre_grasp_offset_W: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pre_grasp_radius_m: float = 0.03
    grasp_radius_m: float = 0.015
    grasp_frames: int = 4
    close_s: float = 0.3
    lift_height_m: float = 0.10
    lift_speed_m_s: float = 0.05
    max_marker_age_s: float = 0.25
    reach_centre_T: tuple[float, float, float] = (0.31, -0.24, 0.14)
    reach_semi_axes_m: tuple[float, float, float] = (0.14, 0.18, 0.2)


class VisualServoReach(LeafSystem):
    """Inputs: ``markers`` (8, :class:`StereoMarkerTracker`), ``torso_pose``
    (12, the estimator's X_WT), ``joint_positions`` (30, encoders),
    ``hand_command`` (24, the command the servo's twist integrates into).
    Outputs: ``twist_W`` (6, [ω; v] world, for the teleop source), ``grasp``
    (1: 1 while the hand holds the object), ``phase`` (1), ``grasp_time_s``
    (1, NaN until the grasp)."""

    def __init__(self, params: ReachParams = ReachParams()):
        super().__init__()
        if params.grasp_frames < 1:
            raise ValueError(f"grasp_frames must be >= 1, got {params.grasp_frames}")
        self._p = params
        self._offsets_W = {
            APPROACH: np.asarray(params.pre_grasp_offset_W, dtype=float),
            FINAL: np.asarray(params.grasp_offset_W, dtype=float),
        }
        self._speeds = {APPROACH: params.max_speed_m_s, FINAL: params.final_speed_m_s}
        self._centre = np.asarray(params.reach_centre_T, dtype=float)
        self._semi = np.asarray(params.reach_semi_axes_m, dtype=float)
        self._markers = self.DeclareVectorInputPort("markers", 8)
        self._torso = self.DeclareVectorInputPort("torso_pose", 12)
        self._joints = self.DeclareVectorInputPort("joint_positions", 30)
        self._hands = self.DeclareVectorInputPort("hand_command", HAND_COMMAND_SIZE)
        self._state = self.DeclareDiscreteState(np.array([APPROACH, 0.0, _NO_FRAME, 0.0, math.nan, 0.0, 0.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)
        self._twist = self.DeclareDiscreteState(np.zeros(6))
        self.DeclareStateOutputPort("twist_W", self._twist)
        self.DeclareVectorOutputPort("grasp", 1, self._grasp, {self.xd_ticket()})
        self.DeclareVectorOutputPort("phase", 1, self._phase, {self.xd_ticket()})
        self.DeclareVectorOutputPort("grasp_time_s", 1, self._grasp_time, {self.xd_ticket()})

    def _update(self, context, state):
        p = self._p
        x = state.get_mutable_vector(self._state).get_mutable_value()
        t = context.get_time()
        phase = int(x[_PHASE])
        v = np.zeros(3)
        torso = self._torso.Eval(context)
        R_WT = torso[:9].reshape(3, 3)
        if phase in (APPROACH, FINAL):
            m = self._markers.Eval(context)
            if max(m[6], m[7]) > p.max_marker_age_s:
                x[_VELOCITY] = 0.0
            elif t - min(m[6], m[7]) > x[_LAST_FRAME] + 0.5 * CONTROL_PERIOD_S:
                # A new camera frame: the servo velocity is computed from it
                # and held until the next one.
                x[_LAST_FRAME] = t - min(m[6], m[7])
                X_TL, _ = camera_poses_in_torso(self._joints.Eval(context))
                R_WC = R_WT @ X_TL[:3, :3]
                offset = self._offsets_W[phase]
                x[_VELOCITY] = servo_velocity(m[0:3], m[3:6], R_WC, offset, p.gain_per_s, self._speeds[phase])
                error = servo_error_m(m[0:3], m[3:6], R_WC, offset)
                both_in_frame = abs(m[6] - m[7]) < 0.5 * CONTROL_PERIOD_S
                if phase == APPROACH and error <= p.pre_grasp_radius_m:
                    x[_PHASE], x[_PHASE_START] = FINAL, t
                elif phase == FINAL and both_in_frame:
                    x[_FRAMES_WITHIN] = x[_FRAMES_WITHIN] + 1 if error <= p.grasp_radius_m else 0
                    if x[_FRAMES_WITHIN] >= p.grasp_frames:
                        x[_PHASE], x[_PHASE_START], x[_GRASP_TIME] = CLOSING, t, t
                        x[_VELOCITY] = 0.0
            v = x[_VELOCITY].copy()
        elif phase == CLOSING:
            if t - x[_PHASE_START] >= p.close_s:
                x[_PHASE], x[_PHASE_START] = LIFTING, t
        elif phase == LIFTING:
            if t - x[_PHASE_START] < p.lift_height_m / p.lift_speed_m_s:
                v[2] = p.lift_speed_m_s
            else:
                x[_PHASE] = DONE
        if v.any():
            _, p_WH = unpack_hand(self._hands.Eval(context), p.side)
            v = reach_bounded_velocity(v, p_WH, R_WT, torso[9:12], self._centre, self._semi)
        state.get_mutable_vector(self._twist).SetFromVector(np.concatenate([np.zeros(3), v]))

    def _grasp(self, context, output: BasicVector):
        phase = context.get_discrete_state(self._state).get_value()[_PHASE]
        output.SetAtIndex(0, 1.0 if phase >= CLOSING else 0.0)

    def _phase(self, context, output: BasicVector):
        output.SetAtIndex(0, context.get_discrete_state(self._state).get_value()[_PHASE])

    def _grasp_time(self, context, output: BasicVector):
        output.SetAtIndex(0, context.get_discrete_state(self._state).get_value()[_GRASP_TIME])
