"""Force guidance as a hand command source (paper Sec. 7.3), at 1 kHz.

The LeafSystem wraps :mod:`handwalk.walking.force_guidance`: it tares the
wrist F/T reading over a window at the start, then outputs the admittance
twist, which feeds the teleop source's ``twist_W`` input, so the hand pose is
integrated by the same system as for a 3D mouse.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from handwalk.constants import CONTROL_PERIOD_S
from handwalk.kinematics import arm_reach
from handwalk.model import spec
from handwalk.systems.hand_pose_vector import HAND_COMMAND_SIZE, HAND_SLOT
from handwalk.walking.force_guidance import (
    AdmittanceParams,
    accumulate_tare,
    admittance_twist,
    low_pass,
    wrench_at_hand_in_world,
)

#: The wrist sensor frame S in the hand's TCP frame H: the sensor body is
#: welded above the hand with no rotation (model/spec.py), so R_HS = I and So
#: sits FT_TO_HAND + HAND_TCP above Ho along the hand's z axis.
R_HS = np.eye(3)
P_HS = np.array([0.0, 0.0, spec.FT_TO_HAND + spec.HAND_TCP])


class ForceGuidance(LeafSystem):
    """The hand twist proportional to the tared wrist force (an admittance).

    Inputs
    ------
    wrist_ft: [τ; f] (N·m; N) of the guided hand's wrist sensor, in its
        sensor frame (:mod:`handwalk.systems.sensors`).
    desired_hand_poses: the 24-vector hand command (world), whose rotation of
        the guided hand is the believed hand orientation.
    torso_pose: the estimator's X_WT (12: R_WT row-major, p_WT). When
        connected, the twist is kept within the arm's reach about the torso
        (:func:`arm_reach.reach_bounded_velocity`,
        :func:`arm_reach.reach_bounded_yaw_rate`): a hand led faster than
        the body walks stops at the edge of its reach and waits for the
        torso transition planner to walk the body after it, instead of
        leaving the arm behind.

    Outputs
    -------
    twist_W: [ω (rad/s); v (m/s)] in world, zero until the tare is taken.
    wrench_W: the tared wrench [τ; f] at the hand's TCP, in world (N·m; N),
        zero until the tare is taken.
    rejected: how many ticks had a non-finite reading or hand pose (the last
        valid twist was held).

    State (discrete, updated every tick): the twist, the tared wrench and
    its low-pass filtered value (which the admittance reads), the tare's
    running sum and sample count, the rejection count.
    """

    def __init__(self, side: str, params: AdmittanceParams, tare_start_s: float = 0.2, tare_duration_s: float = 0.3):
        super().__init__()
        if side not in spec.SIDES:
            raise ValueError(f"ForceGuidance: side must be one of {spec.SIDES}, got {side!r}")
        if not (math.isfinite(tare_start_s) and tare_start_s >= CONTROL_PERIOD_S):
            # The F/T reads zero until the plant's first step.
            raise ValueError(f"ForceGuidance: tare_start_s must be >= {CONTROL_PERIOD_S} s, got {tare_start_s}")
        if not (math.isfinite(tare_duration_s) and tare_duration_s >= CONTROL_PERIOD_S):
            raise ValueError(f"ForceGuidance: tare_duration_s must be >= {CONTROL_PERIOD_S} s, got {tare_duration_s}")
        self.set_name(f"force_guidance_{side}")
        self._params = params
        self._slot = HAND_SLOT[side]
        self._tare_start = float(tare_start_s)
        self._tare_samples = max(1, round(tare_duration_s / CONTROL_PERIOD_S))
        self._ft = self.DeclareVectorInputPort("wrist_ft", 6)
        self._hands = self.DeclareVectorInputPort("desired_hand_poses", HAND_COMMAND_SIZE)
        self._torso = self.DeclareVectorInputPort("torso_pose", 12)
        self._reach_centre = arm_reach.nominal_reach_centre_T(side)
        self._R_TH0 = arm_reach.nominal_hand_rotation_T(side)
        self._twist = self.DeclareDiscreteState(6)
        self._wrench = self.DeclareDiscreteState(6)
        self._filtered = self.DeclareDiscreteState(6)
        self._tare = self.DeclareDiscreteState(7)  # sum of [τ; f] (6), sample count
        self._rejected = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)
        self.DeclareStateOutputPort("twist_W", self._twist)
        self.DeclareStateOutputPort("wrench_W", self._wrench)
        self.DeclareStateOutputPort("rejected", self._rejected)

    def tare(self, context) -> np.ndarray | None:
        """The tare [τ; f] (world) once taken, else None."""
        tare = context.get_discrete_state(self._tare).get_value()
        return tare[:6] / tare[6] if tare[6] >= self._tare_samples else None

    def _update(self, context, discrete_state):
        reading = self._ft.Eval(context)
        pose = self._hands.Eval(context)[self._slot]
        if not (np.all(np.isfinite(reading)) and np.all(np.isfinite(pose))):
            discrete_state.get_mutable_value(self._rejected)[0] += 1
            return  # the last valid twist and wrench are held
        wrench_W = wrench_at_hand_in_world(reading, pose[:9].reshape(3, 3), R_HS, P_HS)
        tare_value = discrete_state.get_mutable_value(self._tare)
        count = int(tare_value[6])
        if count < self._tare_samples:
            if context.get_time() >= self._tare_start - 0.5 * CONTROL_PERIOD_S:
                total, count = accumulate_tare(tare_value[:6], count, wrench_W)
                tare_value[:6] = total
                tare_value[6] = count
            return  # the twist stays zero while the tare is being taken
        tared = wrench_W - tare_value[:6] / count
        discrete_state.get_mutable_value(self._wrench)[:] = tared
        filtered_value = discrete_state.get_mutable_value(self._filtered)
        filtered = low_pass(filtered_value, tared, CONTROL_PERIOD_S, self._params.filter_time_constant_s)
        filtered_value[:] = filtered
        twist = admittance_twist(filtered, np.zeros(6), self._params)
        if self._torso.HasValue(context):
            twist = self._within_reach(twist, pose, self._torso.Eval(context))
        discrete_state.get_mutable_value(self._twist)[:] = twist

    def _within_reach(self, twist: np.ndarray, pose: np.ndarray, torso: np.ndarray) -> np.ndarray:
        """The twist [ω; v] with its outward parts removed at the edge of the
        arm's reach about the believed torso ``torso`` (12)."""
        R_WT = torso[:9].reshape(3, 3)
        out = np.array(twist, dtype=float)
        out[3:] = arm_reach.reach_bounded_velocity(out[3:], pose[9:12], R_WT, torso[9:12], self._reach_centre,
                                                   arm_reach.REACH_SEMI_AXES_M)
        R_TH = R_WT.T @ pose[:9].reshape(3, 3) @ self._R_TH0.T  # the hand's turn from nominal, torso frame
        out[2] = arm_reach.reach_bounded_yaw_rate(out[2], math.atan2(R_TH[1, 0], R_TH[0, 0]))
        return out
