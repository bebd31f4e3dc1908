"""The balance compensator's 1 kHz tick (paper Sec. 4) as one compiled kernel.

:func:`compensator_tick` is the whole tick of
:class:`handwalk.systems.compensator.BalanceCompensator` on arrays: the hand
command checked at the port, the balance law's torso offset
(:func:`handwalk.walking.balance.balance_kernel`), the legs by the closed-form
IK (:func:`handwalk.kinematics.leg_ik._leg_angles`), the arms by the Eq. 7
tick with its emergency modes (:func:`handwalk.kinematics.arm_ik._arm_tick`)
and the desired joint state for the servos. Every kernel it calls is the one
implementation that the Python API and the pattern generator call too; this
module only orders them. The system around it reads the input ports and
hands it the Context's state arrays, which it updates in place.

Layouts (all fixed when the system is built, :class:`TickLayout`):

- ``ref``: the :data:`handwalk.walking.reference.REF` vector at the tick;
  ``ref_index`` holds its slots (torso x, torso yaw, left foot x, left foot
  yaw, right foot x, right foot yaw, ZMP x).
- ``leg_cols (2, 6)``, ``arm_cols (2, 7)``: each limb's columns in the
  30 joints (actuator order), left then right.
- ``hand_slots (2,)``: where each hand's pose starts in the 24-vector of hand
  poses (R_WH row-major, then p_WH).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from handwalk.kinematics.arm_ik import _arm_tick
from handwalk.kinematics.ground import foot_on_plane, plane_height
from handwalk.kinematics.leg_ik import _leg_angles
from handwalk.kinematics.rotations import is_rotation_rowmajor
from handwalk.util.jit import all_finite, kernel
from handwalk.walking.balance import CAPTURE_ERROR, balance_kernel
from handwalk.walking.filters import low_pass_kernel

#: What :func:`compensator_tick` did with the hand command (its first result).
HANDS_HELD, HANDS_TAKEN, HANDS_REJECTED, FIRST_HANDS_INVALID = range(4)
#: Slots of the compensator's counters state: rejected hand commands, each
#: arm's emergencies and ArmStatus code, and the arms' linear solves (a
#: solve forms a new J#; a held one is reused).
REJECTED, EMERGENCIES_L, EMERGENCIES_R, STATUS_L, STATUS_R, ARM_SOLVES = range(6)
COUNTERS_SIZE = 6
#: ArmStatus codes (handwalk.kinematics.arm_ik.ArmStatus).
_OK, _LIMP = 0, 2
#: Where the balance state holds the capture-point error.
_CAPTURE = CAPTURE_ERROR.start
#: Tolerance of the hand command's rotation check.
ROTATION_TOLERANCE = 1e-6


@dataclasses.dataclass(frozen=True)
class TickLayout:
    """The constant arrays :func:`compensator_tick` indexes with (see the
    module docstring), and each arm's kinematic model stacked left, right."""

    ref_index: np.ndarray
    leg_cols: np.ndarray
    arm_cols: np.ndarray
    hand_slots: np.ndarray
    hip_y: np.ndarray  # (2,) m, each hip centre's y in the torso frame
    arm_axis: np.ndarray
    arm_sign: np.ndarray
    arm_offsets: np.ndarray
    arm_tip: np.ndarray
    arm_lower: np.ndarray
    arm_upper: np.ndarray
    arm_velocity: np.ndarray


@kernel
def _in_torso(R_WT, p_WT, hands, start, R_TH, p_TH):
    """X_TH = X_WT⁻¹ X_WH into R_TH (nine, row-major) and p_TH (three, m),
    for the hand pose stored at hands[start:start + 12]."""
    for i in range(3):
        for j in range(3):
            # Row i of R_TH is column i of R_WT times R_WH.
            R_TH[3 * i + j] = (R_WT[i] * hands[start + j] + R_WT[3 + i] * hands[start + 3 + j]
                               + R_WT[6 + i] * hands[start + 6 + j])
    dx = hands[start + 9] - p_WT[0]
    dy = hands[start + 10] - p_WT[1]
    dz = hands[start + 11] - p_WT[2]
    for i in range(3):
        p_TH[i] = R_WT[i] * dx + R_WT[3 + i] * dy + R_WT[6 + i] * dz


@kernel
def compensator_tick(ref, hands_in, torso, zmp, ground, q_meas, v_meas,
                     hand_target, counters, primed, cmd, offset, balance, capture, arm_lin, arm_v, ff_gains,
                     feedback, gains, limp, hands_T, use_hands_T, prm, prm_recovery, v_gain, dt,
                     ref_index, leg_cols, arm_cols, hand_slots, hip_y,
                     arm_axis, arm_sign, arm_offsets, arm_tip, arm_lower, arm_upper, arm_velocity):
    """One tick. Inputs: the reference vector, the hand command (24), the
    dead-reckoned X_WT (12: R row-major, p), the measured ZMP (2), the
    ground plane (4), the encoders (30 each; zeros when no arm is LIMP).
    State, updated in place: the last valid hand command, the counters,
    primed (1), the desired joint state [q_d; v_d] (60), the torso offset
    (2), the balance law's state and its capture-point error (2, held apart
    for its output), both arms' J# (2 × 50), their filtered
    velocity feed-forward (14) and the gravity feed-forward gains (30).

    Returns (what happened to the hand command, the left arm's emergency
    began, the right arm's)."""
    n = cmd.shape[0] // 2
    was_primed = primed[0] > 0.0
    q_prev = cmd[:n].copy()
    q = q_prev.copy()

    # 1. The hand command, rejected at the port if it is not finite or its
    #    orientations are not rotations; the last valid one is held.
    same = was_primed
    if same:
        for j in range(hands_in.shape[0]):
            if hands_in[j] != hand_target[j]:
                same = False
                break
    if same:
        hands_code = HANDS_HELD
    else:
        valid = all_finite(hands_in)
        for k in range(2):
            valid = valid and is_rotation_rowmajor(hands_in[hand_slots[k]:hand_slots[k] + 9], ROTATION_TOLERANCE)
        if valid:
            hand_target[:] = hands_in
            hands_code = HANDS_TAKEN
        elif was_primed:
            counters[REJECTED] += 1.0
            hands_code = HANDS_REJECTED
        else:
            return FIRST_HANDS_INVALID, False, False

    # 2. Balance: the horizontal torso offset, from the torso and ZMP errors
    #    against the reference and the lean (R_WT[0:2, 2]).
    t0, yaw_index, z0 = ref_index[0], ref_index[1], ref_index[6]
    if feedback:
        ox, oy = balance_kernel(balance, torso[9] - ref[t0], torso[10] - ref[t0 + 1], zmp[0] - ref[z0],
                                zmp[1] - ref[z0 + 1], torso[2], torso[5], ref[t0 + 2], dt, gains, not was_primed)
        offset[0], offset[1] = ox, oy
    capture[0], capture[1] = balance[_CAPTURE], balance[_CAPTURE + 1]
    ox, oy = offset[0], offset[1]

    # 3. Legs: feet at their world reference, torso at reference + offset.
    #    On an estimated ground plane other than the plan's level floor the
    #    planned feet are laid onto it.
    g0, g1, g2, g3 = ground[0], ground[1], ground[2], ground[3]
    level = g0 == 0.0 and g1 == 0.0 and g2 == 1.0 and g3 == 0.0
    yaw_T = ref[yaw_index]
    c_T, s_T = math.cos(yaw_T), math.sin(yaw_T)
    x_T, y_T, z_T = ref[t0] + ox, ref[t0 + 1] + oy, ref[t0 + 2]
    if not level:
        z_T += plane_height(g0, g1, g2, g3, x_T, y_T)
    R_TF, p_TF, leg = np.empty(9), np.empty(3), np.empty(6)
    for k in range(2):
        f, f_yaw = ref_index[2 + 2 * k], ref_index[3 + 2 * k]
        if level:
            # X_TF = X_WT⁻¹ X_WF with R_WT = Rz(yaw_T), R_WF = Rz(yaw_F).
            yaw = ref[f_yaw] - yaw_T
            c, s = math.cos(yaw), math.sin(yaw)
            R_TF[0], R_TF[1], R_TF[2], R_TF[3], R_TF[4], R_TF[5] = c, -s, 0.0, s, c, 0.0
            R_TF[6], R_TF[7], R_TF[8] = 0.0, 0.0, 1.0
            dx, dy, dz = ref[f] - x_T, ref[f + 1] - y_T, ref[f + 2] - z_T
        else:
            R_WF, p_WF = foot_on_plane(g0, g1, g2, g3, ref[f], ref[f + 1], ref[f + 2], ref[f_yaw])
            for j in range(3):
                R_TF[j] = c_T * R_WF[j] + s_T * R_WF[3 + j]
                R_TF[3 + j] = c_T * R_WF[3 + j] - s_T * R_WF[j]
                R_TF[6 + j] = R_WF[6 + j]
            dx, dy, dz = p_WF[0] - x_T, p_WF[1] - y_T, p_WF[2] - z_T
        p_TF[0], p_TF[1], p_TF[2] = c_T * dx + s_T * dy, c_T * dy - s_T * dx, dz
        # An over-stretched leg comes back straight and aimed at the target,
        # which is safe to command; a non-finite one does not.
        if all_finite(R_TF) and all_finite(p_TF):
            _leg_angles(hip_y[k], R_TF, p_TF, leg)
            for j in range(6):
                q[leg_cols[k, j]] = leg[j]

    # 4. Arms: hands at the input, from the dead-reckoned torso pose. The
    #    velocity feed-forward: the legs' difference quotient, the arms'
    #    low-passed below, the rest hold still.
    v = np.zeros(n)
    if was_primed:
        for k in range(2):
            for j in range(6):
                c = leg_cols[k, j]
                v[c] = (q[c] - q_prev[c]) / dt
    R_TH, p_TH = np.empty(9), np.empty(3)
    q_arm, v_arm = np.empty(7), np.empty(7)
    q_prev_arm, q_meas_arm, v_meas_arm = np.empty(7), np.empty(7), np.empty(7)
    previous = (int(counters[STATUS_L]), int(counters[STATUS_R]))
    status = [0, 0]
    engaged = [False, False]
    lin_size = arm_lin.shape[0] // 2
    for k in range(2):
        if use_hands_T:
            R_TH[:] = hands_T[k, :9]
            p_TH[:] = hands_T[k, 9:]
        else:
            _in_torso(torso[:9], torso[9:], hand_target, hand_slots[k], R_TH, p_TH)
        for j in range(7):
            c = arm_cols[k, j]
            q_prev_arm[j], q_meas_arm[j], v_meas_arm[j] = q_prev[c], q_meas[c], v_meas[c]
        code, began, _, _, solves = _arm_tick(
            arm_axis[k], arm_sign[k], arm_offsets[k], arm_tip[k], arm_lower[k], arm_upper[k], arm_velocity[k],
            limp[k], R_TH, p_TH, q_prev_arm, q_meas_arm, v_meas_arm, previous[k],
            arm_lin[k * lin_size:(k + 1) * lin_size], True, prm, prm_recovery, dt, q_arm, v_arm,
        )
        status[k] = code
        counters[ARM_SOLVES] += solves
        if began:
            counters[EMERGENCIES_L + k] += 1.0
            engaged[k] = True
        counters[STATUS_L + k] = float(code)
        # A released or limp arm holds still: its filter restarts at rest.
        for j in range(7):
            c = arm_cols[k, j]
            q[c] = q_arm[j]
            if was_primed and code == _OK:
                arm_v[7 * k + j] = low_pass_kernel(arm_v[7 * k + j], v_arm[j], v_gain)
            else:
                arm_v[7 * k + j] = 0.0
            v[c] = arm_v[7 * k + j]

    # 5. The desired joint state; a limp arm has lost its power, and its
    #    gravity torque with it.
    cmd[:n] = q
    cmd[n:] = v
    for k in range(2):
        if (status[k] == _LIMP) != (previous[k] == _LIMP):
            for j in range(7):
                ff_gains[arm_cols[k, j]] = 0.0 if status[k] == _LIMP else 1.0
    primed[0] = 1.0
    return hands_code, engaged[0], engaged[1]
