"""The sensor-feedback balance compensator, discrete at 1 kHz (paper Sec. 4).

Every millisecond it

1. reads the walking reference at the current time (torso, feet, ZMP),
2. moves the torso horizontally by the bounded torso-position-compliance
   offset of :mod:`handwalk.walking.balance` (the only thing it may change),
3. keeps the feet at their world reference by the closed-form leg IK,
4. keeps the hands at the *direct* hand command input (Sec. 2.1: not through
   the pattern generator, so a new command reaches the arm joints on the next
   tick) by the Eq. 7 arm IK, computed from the dead-reckoned torso pose,
5. holds the result, the desired joint state [q_d; v_d] for the PD servos,
   in discrete state: the output has no direct feedthrough.

A hand command that is not finite is rejected at the port: the last valid one
is kept and the rejection counted. A hand the IK cannot reach engages that
arm's emergency mode (release or limp), logged once per event and counted.
"""

from __future__ import annotations

import dataclasses
import logging
import time

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from handwalk.kinematics.arm_ik import (
    ArmIkParams,
    ArmStatus,
    EmergencyMode,
    arm_command,
    solve_arm_ik,
)
from handwalk.kinematics.leg_ik import solve_leg_ik
from handwalk.kinematics.rotations import rot_z
from handwalk.model import robot as robot_model
from handwalk.model.spec import SIDES
from handwalk.systems import tick_timer
from handwalk.systems.hand_pose_vector import HAND_COMMAND_SIZE, HAND_SLOT, POSE_SIZE
from handwalk.walking.balance import ComplianceGains, compliance_step, lean_of

log = logging.getLogger(__name__)

CONTROL_PERIOD_S = 1e-3

# ---------------------------------------------------------------------------
# The reference sample the compensator reads each tick (a flat vector).
# ---------------------------------------------------------------------------

SUPPORT_DOUBLE, SUPPORT_LEFT, SUPPORT_RIGHT = 0.0, 1.0, 2.0


class REF:
    """Slices of the reference vector: torso position p_WT (m) and yaw (rad),
    each foot's sole position p_WF (m) and yaw (rad) on level ground, the
    desired ZMP (x, y) in world (m) and the support phase code."""

    torso_p = slice(0, 3)
    torso_yaw = 3
    foot_p = (slice(4, 7), slice(8, 11))  # left, right
    foot_yaw = (7, 11)
    zmp = slice(12, 14)
    support = 14
    size = 15


def pack_reference(p_WT, yaw_T, p_WFl, yaw_l, p_WFr, yaw_r, zmp_xy, support) -> np.ndarray:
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


@dataclasses.dataclass(frozen=True)
class CompensatorSettings:
    feedback: bool = True
    gains: ComplianceGains = ComplianceGains()
    emergency: tuple[EmergencyMode, EmergencyMode] = (EmergencyMode.RELEASE, EmergencyMode.RELEASE)
    arm_ik: ArmIkParams = ArmIkParams()


# Counter slots in the "counters" state.
REJECTED, EMERGENCIES_L, EMERGENCIES_R, STATUS_L, STATUS_R = range(5)


class BalanceCompensator(LeafSystem):
    """Inputs
    ------
    reference: :data:`REF` vector at the current time.
    desired_hand_poses: 24-vector, both hands in world (hand_pose_vector).
    joint_positions, joint_velocities: encoders, 30 each, actuator order.
    torso_pose: dead-reckoned X_WT, 12-vector (R row-major, p).
    measured_zmp: p_WZ from the foot F/T sensors, (x, y) world (m).

    Outputs
    -------
    desired_state: [q_d; v_d], 60, actuator order, for the PD servos.
    torso_offset: the compliance offset Δp (x, y), world (m).
    arm_status: ArmStatus code of the left and right arm.
    """

    def __init__(self, settings: CompensatorSettings, initial_joints: np.ndarray | None = None):
        super().__init__()
        self.set_name("balance_compensator")
        self._s = settings
        q0 = robot_model.nominal_joint_angles() if initial_joints is None else np.asarray(initial_joints)
        n = robot_model.NUM_JOINTS
        self._n = n
        self._leg = robot_model.LEG
        self._arm = robot_model.ARM
        self._q_fixed = q0.copy()  # neck and grippers hold their posture

        self._ref = self.DeclareVectorInputPort("reference", REF.size).get_index()
        self._hands = self.DeclareVectorInputPort("desired_hand_poses", HAND_COMMAND_SIZE).get_index()
        self._enc_q = self.DeclareVectorInputPort("joint_positions", n).get_index()
        self._enc_v = self.DeclareVectorInputPort("joint_velocities", n).get_index()
        self._torso = self.DeclareVectorInputPort("torso_pose", POSE_SIZE).get_index()
        self._zmp = self.DeclareVectorInputPort("measured_zmp", 2).get_index()

        self._cmd = self.DeclareDiscreteState(BasicVector(np.concatenate([q0, np.zeros(n)])))
        self._hand_target = self.DeclareDiscreteState(HAND_COMMAND_SIZE)
        self._offset = self.DeclareDiscreteState(2)
        self._offset_rate = self.DeclareDiscreteState(2)
        self._counters = self.DeclareDiscreteState(5)
        self._timing = self.DeclareDiscreteState(tick_timer.NUM_BINS)
        self._primed = self.DeclareDiscreteState(1)  # 0 until the first tick

        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._tick)
        self.DeclareStateOutputPort("desired_state", self._cmd)
        self.DeclareStateOutputPort("torso_offset", self._offset)
        self.DeclareStateOutputPort("counters", self._counters)
        self.DeclareStateOutputPort("tick_histogram", self._timing)

    # -- ports --------------------------------------------------------------
    def reference_input(self):
        return self.get_input_port(self._ref)

    def hands_input(self):
        return self.get_input_port(self._hands)

    # -- the tick -----------------------------------------------------------
    def _tick(self, context, discrete_state):
        start = time.perf_counter()
        s = self._s
        ref = self.get_input_port(self._ref).Eval(context)
        hands_in = self.get_input_port(self._hands).Eval(context)
        q_meas = self.get_input_port(self._enc_q).Eval(context)
        torso = self.get_input_port(self._torso).Eval(context)

        cmd_old = context.get_discrete_state(self._cmd).get_value()
        counters = context.get_discrete_state(self._counters).get_value().copy()
        primed = context.get_discrete_state(self._primed).get_value()[0] > 0.0

        # 1. The hand command, rejected at the port if it is not finite.
        hands = context.get_discrete_state(self._hand_target).get_value().copy()
        if np.all(np.isfinite(hands_in)):
            hands[:] = hands_in
        elif primed:
            counters[REJECTED] += 1
        else:
            raise ValueError("the first hand command is not finite; there is nothing to hold")

        # 2. Balance: the horizontal torso offset.
        offset = context.get_discrete_state(self._offset).get_value()
        offset_rate = context.get_discrete_state(self._offset_rate).get_value()
        R_WT_est = torso[:9].reshape(3, 3)
        p_WT_est = torso[9:12]
        if s.feedback:
            zmp = self.get_input_port(self._zmp).Eval(context)
            offset, offset_rate = compliance_step(
                offset,
                offset_rate,
                zmp - ref[REF.zmp],
                lean_of(R_WT_est),
                ref[REF.torso_p][2],
                CONTROL_PERIOD_S,
                s.gains,
            )

        # 3. Legs: feet at their world reference, torso at reference + offset.
        R_WT = rot_z(ref[REF.torso_yaw])
        p_WT = ref[REF.torso_p].copy()
        p_WT[:2] += offset
        q = cmd_old[: self._n].copy()
        q_prev = q.copy()
        for k, side in enumerate(SIDES):
            R_TF = R_WT.T @ rot_z(ref[REF.foot_yaw[k]])
            p_TF = R_WT.T @ (ref[REF.foot_p[k]] - p_WT)
            leg = solve_leg_ik(side, R_TF, p_TF)
            # An over-stretched leg comes back straight and aimed at the
            # target, which is safe to command; a non-finite one does not.
            if leg.reachable or np.all(np.isfinite(p_TF)):
                q[self._leg[side]] = leg.q

        # 4. Arms: hands at the input, from the dead-reckoned torso pose.
        v = (q - q_prev) / CONTROL_PERIOD_S if primed else np.zeros(self._n)
        v_meas = self.get_input_port(self._enc_v).Eval(context)
        for k, side in enumerate(SIDES):
            R_WH = hands[HAND_SLOT[side]][:9].reshape(3, 3)
            p_WH = hands[HAND_SLOT[side]][9:12]
            R_TH = R_WT_est.T @ R_WH
            p_TH = R_WT_est.T @ (p_WH - p_WT_est)
            cols = self._arm[side]
            sol = solve_arm_ik(side, R_TH, p_TH, q_prev[cols], s.arm_ik)
            arm = arm_command(
                s.emergency[k], sol, q_prev[cols], q_meas[cols], v_meas[cols],
                CONTROL_PERIOD_S, ArmStatus(int(counters[STATUS_L + k])),
            )
            if arm.engaged:
                counters[EMERGENCIES_L + k] += 1
                log.warning(
                    "t=%.3f s: %s hand target unreachable by the arm IK; emergency mode %s",
                    context.get_time(), side, s.emergency[k].value,
                )
            counters[STATUS_L + k] = float(arm.status)
            q[cols] = arm.q
            v[cols] = arm.v if primed else 0.0

        # 5. Desired joint state for the servos.
        discrete_state.set_value(self._cmd, np.concatenate([q, v]))
        discrete_state.set_value(self._hand_target, hands)
        discrete_state.set_value(self._offset, offset)
        discrete_state.set_value(self._offset_rate, offset_rate)
        discrete_state.set_value(self._primed, [1.0])

        hist = context.get_discrete_state(self._timing).get_value().copy()
        hist[tick_timer.bin_of((time.perf_counter() - start) * 1e6)] += 1
        discrete_state.set_value(self._timing, hist)
        discrete_state.set_value(self._counters, counters)
