"""The sensor-feedback balance compensator, discrete at 1 kHz (paper Sec. 4).

Every millisecond it

1. reads the walking reference at the current time (torso, feet, ZMP),
2. moves the torso horizontally by the bounded offset of the balance law
   (:func:`handwalk.walking.balance.balance_step`: slow torso position
   compliance plus the fast DCM stabilizer, from the dead-reckoned torso
   position, the measured ZMP and the IMU lean; the only thing it may
   change),
3. keeps the feet at their world reference by the closed-form leg IK,
4. keeps the hands at the *direct* hand command input (Sec. 2.1: not through
   the pattern generator, so a new command reaches the arm joints on the next
   tick) by the Eq. 7 arm IK, computed from the dead-reckoned torso pose
   (each arm's J# is kept in state and reused while the arm stays within
   ``jacobian_reuse_rad`` of where it was computed:
   :mod:`handwalk.kinematics.arm_ik`),
5. holds the result, the desired joint state [q_d; v_d] for the PD servos,
   in discrete state: the output has no direct feedthrough.

The arms' velocity feed-forward is the difference quotient of their
set-points, low-passed (``velocity_filter_s``). The set-points are solved
from the dead-reckoned torso, whose position the estimator tracks
(:mod:`handwalk.systems.estimator`); what is left of the encoders' white
noise in its tick-to-tick motion, divided by the 1 ms period, would reach
the servos' damping gain as shaking torques. A first-order low-pass of
time constant τ leaves √(a / (2 − a)) of it (a = dt / (τ + dt),
:mod:`handwalk.walking.filters`), and lags the feed-forward, never the
position set-point, by τ. The servo's damping term Kd (v_d − v) carries the
lag as a joint error of about (Kd / Kp) τ |v̇_d|: 0.2 mrad per rad/s² of
set-point acceleration for the arms' Kd / Kp of 10 ms at τ = 20 ms.

A hand command that is not finite is rejected at the port: the last valid one
is kept and the rejection counted. A hand the IK cannot reach engages that
arm's emergency mode (release or limp), logged once per event and counted.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import BasicVector, LeafSystem

from handwalk.constants import CONTROL_PERIOD_S
from handwalk.kinematics.arm_ik import (
    LINEARIZATION_SIZE,
    ArmIkParams,
    EmergencyMode,
    _parameter_vector,
    _recovery_params,
)
from handwalk.kinematics.chain import AxisChain, arm_chain
from handwalk.kinematics.ground import LEVEL_GROUND
from handwalk.model import robot as robot_model
from handwalk.model.spec import SIDES
from handwalk.systems.gravity_feedforward import feedforward_gains
from handwalk.systems.hand_pose_vector import HAND_COMMAND_SIZE, HAND_SLOT, POSE_SIZE
from handwalk.walking.balance import BALANCE_STATE_SIZE, BalanceGains
from handwalk.walking.compensator_tick import (
    ARM_SOLVES,
    COUNTERS_SIZE,
    EMERGENCIES_L,
    EMERGENCIES_R,
    FIRST_HANDS_INVALID,
    REJECTED,
    STATUS_L,
    STATUS_R,
    TickLayout,
    compensator_tick,
)
from handwalk.walking.filters import low_pass_gain
from handwalk.walking.reference import REF

log = logging.getLogger(__name__)

@dataclasses.dataclass(frozen=True)
class CompensatorSettings:
    """feedback: the balance feedback on or off (hands and feet are always
    kept); gains: the balance law's (slow compliance and fast stabilizer,
    :func:`handwalk.walking.balance.balance_step`); emergency: each arm's emergency mode,
    left then right; arm_ik: the Eq. 7 parameters; hands_in_torso: hold
    both hands at their initial pose in the torso frame instead of at the
    hand command in world, so they move with the torso, its sway and its
    balance compensation (what a system without the paper's hand
    preservation does; the hand command then only leads the walk);
    velocity_filter_s: τ (s) of the low-pass of the arms' velocity
    feed-forward (0: the raw difference quotient)."""

    feedback: bool = True
    gains: BalanceGains = BalanceGains()
    emergency: tuple[EmergencyMode, EmergencyMode] = (EmergencyMode.RELEASE, EmergencyMode.RELEASE)
    arm_ik: ArmIkParams = ArmIkParams()
    hands_in_torso: bool = False
    velocity_filter_s: float = 0.02

    def __post_init__(self):
        if not (math.isfinite(self.velocity_filter_s) and self.velocity_filter_s >= 0.0):
            raise ValueError(f"velocity_filter_s must be >= 0 s, got {self.velocity_filter_s!r}")


__all__ = ["CompensatorSettings", "BalanceCompensator", "REJECTED", "EMERGENCIES_L", "EMERGENCIES_R",
           "STATUS_L", "STATUS_R", "ARM_SOLVES"]


class BalanceCompensator(LeafSystem):
    """Inputs
    ------
    reference (abstract): what to track, an object whose
        ``balance_sample(t)`` gives the :data:`REF` vector at time t: the
        pattern generator's WalkingReference, or a ConstantBalanceReference
        for standing. It is sampled here, at the tick's time.
    desired_hand_poses: 24-vector, both hands in world (hand_pose_vector).
    joint_positions, joint_velocities: encoders, 30 each, actuator order.
    torso_pose: dead-reckoned X_WT, 12-vector (R row-major, p).
    measured_zmp: p_WZ from the foot F/T sensors, (x, y) world (m).
    ground_plane (optional): the estimated ground (n_x, n_y, n_z, d), the
        plane n · p = d (:mod:`handwalk.kinematics.ground`); unconnected,
        the plan's level floor.

    Outputs
    -------
    desired_state: [q_d; v_d], 60, actuator order, for the PD servos.
    feedforward_gains: g (30, actuator order) for the gravity feed-forward
        (:mod:`handwalk.systems.gravity_feedforward`): 1 on the arms, neck and
        grippers, 0 on the legs and on a limp arm, whose power is cut.
    torso_offset: the balance law's torso offset Δp (x, y), world (m).
    balance_state: the balance law's state (walking.balance slots).
    capture_point_error: ξ_e (x, y), world (m), the estimated less the
        planned capture point (0 with the stabilizer off), for the step
        adjustment.
    counters: rejected hand commands, emergencies of the left and right arm,
        each arm's ArmStatus code and the arms' linear solves (slots
        REJECTED, EMERGENCIES_L/R, STATUS_L/R, ARM_SOLVES).

    Wall-clock timing is not state: a runner that wants the tick durations
    attaches a :class:`handwalk.systems.tick_timer.TickHistogram`
    (:meth:`attach_tick_timer`), which lives outside every Context.
    """

    def __init__(self, settings: CompensatorSettings, initial_joints: np.ndarray | None = None):
        super().__init__()
        self.set_name("balance_compensator")
        self._s = settings
        q0 = robot_model.nominal_joint_angles() if initial_joints is None else np.asarray(initial_joints)
        n = robot_model.NUM_JOINTS
        # RELEASE never reads the encoders: without a LIMP arm the tick skips
        # evaluating them and hands the solve zeros instead.
        self._reads_encoders = EmergencyMode.LIMP in settings.emergency
        self._no_encoders = np.zeros(n)
        self._no_zmp = np.zeros(2)
        self._level = np.array(LEVEL_GROUND)
        # With hands_in_torso, X_TH of each hand at the initial joints (R_TH
        # row-major, p_TH), held instead of the command's.
        self._use_hands_T = settings.hands_in_torso
        self._hands_T = np.array([
            np.concatenate([x.ravel() for x in arm_chain(side).forward(q0[robot_model.ARM[side]])])
            for side in SIDES
        ]) if settings.hands_in_torso else np.zeros((2, 12))
        # The tick's constants, as the compiled kernel reads them.
        self._layout = tick_layout()
        self._gains = settings.gains.vector()
        self._limp = np.array([mode is EmergencyMode.LIMP for mode in settings.emergency])
        self._prm = _parameter_vector(settings.arm_ik)
        self._prm_recovery = _parameter_vector(_recovery_params(settings.arm_ik))

        self._ref = self.DeclareAbstractInputPort("reference", Value[object](None))
        self._hands = self.DeclareVectorInputPort("desired_hand_poses", HAND_COMMAND_SIZE)
        self._enc_q = self.DeclareVectorInputPort("joint_positions", n)
        self._enc_v = self.DeclareVectorInputPort("joint_velocities", n)
        self._torso = self.DeclareVectorInputPort("torso_pose", POSE_SIZE)
        self._zmp = self.DeclareVectorInputPort("measured_zmp", 2)
        # Optional: unconnected, the ground is the plan's level floor.
        self._ground = self.DeclareVectorInputPort("ground_plane", 4)

        self._ff_gains = self.DeclareDiscreteState(BasicVector(feedforward_gains()))

        # The neck and grippers hold their initial posture: no tick writes them.
        self._cmd = self.DeclareDiscreteState(BasicVector(np.concatenate([q0, np.zeros(n)])))
        self._hand_target = self.DeclareDiscreteState(HAND_COMMAND_SIZE)
        self._offset = self.DeclareDiscreteState(2)
        self._balance = self.DeclareDiscreteState(BALANCE_STATE_SIZE)
        self._counters = self.DeclareDiscreteState(COUNTERS_SIZE)
        self._primed = self.DeclareDiscreteState(1)  # 0 until the first tick
        # Each arm's last J# (arm_ik.LINEARIZATION_SIZE floats, left then
        # right), which the next tick's first IK step may reuse.
        self._arm_lin = self.DeclareDiscreteState(2 * LINEARIZATION_SIZE)
        # The arms' low-passed velocity feed-forward (left arm, then right).
        self._arm_v = self.DeclareDiscreteState(14)
        # The balance state's capture-point error, held for its own output.
        self._capture = self.DeclareDiscreteState(2)
        self._v_gain = low_pass_gain(settings.velocity_filter_s, CONTROL_PERIOD_S)

        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._tick)
        self.DeclareStateOutputPort("desired_state", self._cmd)
        self.DeclareStateOutputPort("torso_offset", self._offset)
        self.DeclareStateOutputPort("balance_state", self._balance)
        self.DeclareStateOutputPort("capture_point_error", self._capture)
        self.DeclareStateOutputPort("counters", self._counters)
        self.DeclareStateOutputPort("feedforward_gains", self._ff_gains)
        self._tick_timer = None
        # The (time, emergency count) of each arm's last warning. Drake may
        # evaluate one tick more than once (from any time in the period
        # before it): each evaluation engages the same emergency, with the
        # same count, and must not log it again. Logging only: no output
        # depends on it.
        self._last_warning = [None, None]

    def attach_tick_timer(self, timer) -> None:
        """Times every tick into ``timer`` (``add_us(duration)``, e.g. a
        :class:`~handwalk.systems.tick_timer.TickHistogram`); None detaches."""
        self._tick_timer = timer

    # -- the tick -----------------------------------------------------------
    def _tick(self, context, discrete_state):
        """One 1 ms tick: the inputs and the Context's state arrays handed to
        the compiled :func:`~handwalk.walking.compensator_tick.compensator_tick`,
        which updates the state in place (Drake hands a discrete update the
        current values, so nothing is copied)."""
        start = time.perf_counter()
        s = self._s
        reference = self._ref.Eval(context)
        try:
            ref = np.array(reference.balance_sample(context.get_time()))
        except AttributeError:
            if hasattr(reference, "balance_sample"):
                raise  # a fault inside the sampler, not a wrong type
            raise TypeError(
                "the compensator's reference input must carry a WalkingReference or a "
                f"ConstantBalanceReference, got {type(reference).__name__}"
            ) from None
        if self._reads_encoders:
            q_meas, v_meas = self._enc_q.Eval(context), self._enc_v.Eval(context)
        else:
            q_meas = v_meas = self._no_encoders
        state = discrete_state.get_mutable_value
        L = self._layout
        counters = state(self._counters)
        hands, engaged_l, engaged_r = compensator_tick(
            ref, self._hands.Eval(context), self._torso.Eval(context),
            self._zmp.Eval(context) if s.feedback else self._no_zmp,
            self._ground.Eval(context) if self._ground.HasValue(context) else self._level,
            q_meas, v_meas,
            state(self._hand_target), counters, state(self._primed), state(self._cmd), state(self._offset),
            state(self._balance), state(self._capture), state(self._arm_lin), state(self._arm_v),
            state(self._ff_gains),
            s.feedback, self._gains, self._limp, self._hands_T, self._use_hands_T, self._prm, self._prm_recovery,
            self._v_gain, CONTROL_PERIOD_S,
            L.ref_index, L.leg_cols, L.arm_cols, L.hand_slots, L.hip_y,
            L.arm_axis, L.arm_sign, L.arm_offsets, L.arm_tip, L.arm_lower, L.arm_upper, L.arm_velocity,
        )
        if hands == FIRST_HANDS_INVALID:
            raise ValueError("the first hand command is not finite; there is nothing to hold")
        for k, began in enumerate((engaged_l, engaged_r)):
            if began:
                self._warn_emergency(k, context.get_time(), counters[EMERGENCIES_L + k])
        if self._tick_timer is not None:
            self._tick_timer.add_us((time.perf_counter() - start) * 1e6)

    def _warn_emergency(self, k: int, t_now: float, count: float) -> None:
        """Log arm k's new emergency once per event."""
        last = self._last_warning[k]
        if last is None or count != last[1] or abs(t_now - last[0]) >= CONTROL_PERIOD_S:
            self._last_warning[k] = (t_now, count)
            log.warning(
                "t=%.3f s: %s hand target unreachable by the arm IK; emergency mode %s",
                t_now, SIDES[k], self._s.emergency[k].value,
            )


def tick_layout() -> TickLayout:
    """The compensator tick's constant arrays (:class:`TickLayout`)."""
    from handwalk.kinematics.arm_ik import _arm_model
    from handwalk.kinematics.leg_ik import hip_centre

    models = [_arm_model(side) for side in SIDES]
    arm_axis, arm_sign, arm_offsets, arm_tip = AxisChain.stacked([m.chain for m in models])
    return TickLayout(
        ref_index=np.array([REF.torso_p.start, REF.torso_yaw, REF.foot_p[0].start, REF.foot_yaw[0],
                            REF.foot_p[1].start, REF.foot_yaw[1], REF.zmp.start], dtype=np.int64),
        leg_cols=np.array([robot_model.LEG[side] for side in SIDES], dtype=np.int64),
        arm_cols=np.array([robot_model.ARM[side] for side in SIDES], dtype=np.int64),
        hand_slots=np.array([HAND_SLOT[side].start for side in SIDES], dtype=np.int64),
        hip_y=np.array([hip_centre(side)[1] for side in SIDES]),
        arm_axis=arm_axis,
        arm_sign=arm_sign,
        arm_offsets=arm_offsets,
        arm_tip=arm_tip,
        arm_lower=np.stack([m.lower for m in models]),
        arm_upper=np.stack([m.upper for m in models]),
        arm_velocity=np.stack([m.velocity for m in models]),
    )


def warm_up() -> None:
    """Compile (or load) the tick's kernel: one tick of a standing compensator."""
    from pydrake.common.value import Value as _Value

    from handwalk.scenarios.posture import initial_posture, standing_reference
    from handwalk.systems.hand_pose_vector import pack_pose
    from handwalk.walking.reference import ConstantBalanceReference

    posture = initial_posture()
    system = BalanceCompensator(CompensatorSettings(), initial_joints=posture.joints)
    context = system.CreateDefaultContext()
    ref = standing_reference(posture)
    X = posture.X_WT
    system.GetInputPort("reference").FixValue(context, _Value[object](ConstantBalanceReference(ref)))
    system.GetInputPort("desired_hand_poses").FixValue(context, posture.hand_poses)
    system.GetInputPort("torso_pose").FixValue(context, pack_pose(X.rotation().matrix(), X.translation()))
    system.GetInputPort("measured_zmp").FixValue(context, ref[REF.zmp])
    system.EvalUniquePeriodicDiscreteUpdate(context)
