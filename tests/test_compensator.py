"""The 1 kHz balance compensator, on its own, with its inputs held fixed."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.value import Value
from pydrake.systems.analysis import Simulator

from handwalk.kinematics.arm_ik import EmergencyMode
from handwalk.kinematics.chain import arm_chain, leg_chain
from handwalk.model import robot as robot_model
from handwalk.scenarios.posture import initial_posture, standing_reference
from handwalk.systems.compensator import ARM_SOLVES, BalanceCompensator, CompensatorSettings, REJECTED
from handwalk.systems.hand_pose_vector import HAND_SLOT, pack_pose
from handwalk.systems.tick_timer import TickHistogram
from handwalk.walking.balance import BalanceGains, ComplianceGains
from handwalk.walking.reference import REF, ConstantBalanceReference

DT = 1e-3


class Rig:
    """A compensator with every input fixed to a consistent standing state."""

    def __init__(self, settings=CompensatorSettings()):
        self.posture = initial_posture()
        self.system = BalanceCompensator(settings, initial_joints=self.posture.joints)
        self.context = self.system.CreateDefaultContext()
        self.ref = standing_reference(self.posture)
        self.hands = self.posture.hand_poses.copy()
        X = self.posture.X_WT
        self.fix("reference", self.ref)
        self.fix("desired_hand_poses", self.hands)
        self.fix("joint_positions", self.posture.joints)
        self.fix("joint_velocities", np.zeros(robot_model.NUM_JOINTS))
        self.fix("torso_pose", pack_pose(X.rotation().matrix(), X.translation()))
        self.fix("measured_zmp", self.ref[REF.zmp])
        self.simulator = Simulator(self.system, self.context)

    def fix(self, name, value):
        if name == "reference":
            self.system.GetInputPort(name).FixValue(self.context, Value[object](ConstantBalanceReference(value)))
        else:
            self.system.GetInputPort(name).FixValue(self.context, np.asarray(value, dtype=float))

    def advance(self, t):
        self.simulator.AdvanceTo(t)

    def command(self):
        return self.system.GetOutputPort("desired_state").Eval(self.context)

    def counters(self):
        return self.system.GetOutputPort("counters").Eval(self.context)


def test_zero_sensor_error_reproduces_the_reference():
    """With the ZMP on its reference, an upright torso and the hands at their
    start, the command is the reference posture itself: legs put the soles on
    their reference footprints, arms put the hands at the command."""
    rig = Rig()
    rig.advance(0.05)
    q = rig.command()[: robot_model.NUM_JOINTS]
    np.testing.assert_allclose(rig.system.GetOutputPort("torso_offset").Eval(rig.context), 0.0, atol=0)
    np.testing.assert_allclose(q[robot_model.LEG["l"]], rig.posture.joints[robot_model.LEG["l"]], atol=1e-9)
    np.testing.assert_allclose(q[robot_model.LEG["r"]], rig.posture.joints[robot_model.LEG["r"]], atol=1e-9)
    for s in "lr":
        _, p_TH = arm_chain(s).forward(q[robot_model.ARM[s]])
        p_WH = rig.posture.X_WT.multiply(p_TH)
        np.testing.assert_allclose(p_WH, rig.hands[HAND_SLOT[s]][9:12], atol=1e-6)
    # Velocities are zero for a posture that does not move.
    np.testing.assert_allclose(rig.command()[robot_model.NUM_JOINTS :], 0.0, atol=1e-6)


def test_hand_command_step_reaches_the_arm_command_one_tick_later():
    """Sec. 2.1: the hand command goes to the compensator directly, so a step
    in it shows up in the arm joint command on the next 1 ms tick."""
    rig = Rig()
    rig.advance(0.0205)
    before = rig.command()[robot_model.ARM["r"]].copy()
    left_before = rig.command()[robot_model.ARM["l"]].copy()
    moved = rig.hands.copy()
    moved[HAND_SLOT["r"].start + 9 + 1] += 0.01  # 1 cm to the left
    rig.fix("desired_hand_poses", moved)
    rig.advance(0.0215)  # exactly one tick (at t = 0.021) later
    after = rig.command()[robot_model.ARM["r"]]
    assert np.abs(after - before).max() > 1e-3
    _, p_TH = arm_chain("r").forward(after)
    assert rig.posture.X_WT.multiply(p_TH)[1] == pytest.approx(moved[HAND_SLOT["r"].start + 10], abs=1e-4)
    # The left hand's command did not change, so neither does its arm.
    np.testing.assert_allclose(rig.command()[robot_model.ARM["l"]], left_before, atol=1e-9)


def test_nan_hand_command_is_rejected_counted_and_the_last_valid_kept():
    rig = Rig()
    rig.advance(0.0105)
    good = rig.command().copy()
    bad = rig.hands.copy()
    bad[HAND_SLOT["r"].start + 9] = np.nan
    rig.fix("desired_hand_poses", bad)
    rig.advance(0.0205)
    assert rig.counters()[REJECTED] == 10
    np.testing.assert_allclose(rig.command(), good, atol=1e-9)
    assert np.all(np.isfinite(rig.command()))


def test_hand_command_whose_orientation_is_not_a_rotation_is_rejected():
    """A finite but invalid orientation (scaled, or a reflection) is
    rejected at the port like a NaN: counted, the last valid one kept."""
    rig = Rig()
    rig.advance(0.0105)
    good = rig.command().copy()
    bad = rig.hands.copy()
    bad[HAND_SLOT["l"].start : HAND_SLOT["l"].start + 9] *= 1e3
    rig.fix("desired_hand_poses", bad)
    rig.advance(0.0155)
    mirrored = rig.hands.copy()
    mirrored[HAND_SLOT["r"].start : HAND_SLOT["r"].start + 3] *= -1.0  # det = −1
    rig.fix("desired_hand_poses", mirrored)
    rig.advance(0.0205)
    assert rig.counters()[REJECTED] == 10
    np.testing.assert_allclose(rig.command(), good, atol=1e-9)


@pytest.mark.parametrize("mode", [EmergencyMode.RELEASE, EmergencyMode.LIMP])
def test_unreachable_hand_engages_the_emergency_once_and_never_nans(mode):
    rig = Rig(CompensatorSettings(emergency=(EmergencyMode.RELEASE, mode)))
    rig.advance(0.0105)
    far = rig.hands.copy()
    far[HAND_SLOT["r"].start + 9] += 2.0  # 2 m ahead: out of reach
    rig.fix("desired_hand_poses", far)
    rig.advance(0.1005)
    c = rig.counters()
    assert c[2] == 1  # one event on the right arm
    assert c[4] != 0  # still in its emergency status
    assert np.all(np.isfinite(rig.command()))
    gains = rig.system.GetOutputPort("feedforward_gains").Eval(rig.context)
    if mode is EmergencyMode.LIMP:
        # The power cut takes the gravity feed-forward with it ...
        np.testing.assert_array_equal(gains[robot_model.ARM["r"]], 0.0)
    else:
        # ... while a released arm is still held up.
        np.testing.assert_array_equal(gains[robot_model.ARM["r"]], 1.0)
    np.testing.assert_array_equal(gains[robot_model.ARM["l"]], 1.0)
    np.testing.assert_array_equal(gains[robot_model.LEG["l"]], 0.0)


def test_torso_correction_saturates_at_its_bound():
    """A persistent ZMP error drives the torso offset to its bound and holds
    it there; the legs then place the torso exactly at reference + bound."""
    gains = ComplianceGains(mass_ratio=1.5, damping_ratio=1.0, stiffness=0.5, k_tilt=0.0, limit_m=0.02)
    rig = Rig(CompensatorSettings(gains=BalanceGains(gains, stabilizer=None)))
    rig.fix("measured_zmp", rig.ref[REF.zmp] + np.array([0.05, -0.05]))
    rig.advance(1.0)
    offset = rig.system.GetOutputPort("torso_offset").Eval(rig.context)
    np.testing.assert_allclose(offset, [-0.02, 0.02], atol=1e-12)
    q = rig.command()
    R_TS, p_TS = leg_chain("l").forward(q[robot_model.LEG["l"]])
    p_torso = rig.ref[REF.foot_p[0]] - p_TS  # torso upright: R_WT = I
    np.testing.assert_allclose(p_torso[:2], rig.ref[REF.torso_p][:2] + offset, atol=1e-9)


def test_the_arms_pseudo_inverse_lives_in_the_context():
    """Each arm's J# is discrete state, slot by slot: while the arms hold
    still it is reused (no linear solve at all, and the stored J# stays bit
    for bit), only the arm whose hand moves forms a new one, each arm's is
    linearized near its own command, and a cloned Context continues bit for
    bit like the original."""
    from handwalk.kinematics.arm_ik import LINEARIZATION_SIZE, ArmIkParams

    def stored(context):
        lin = context.get_discrete_state(rig.system._arm_lin).get_value().copy()
        return lin[:LINEARIZATION_SIZE], lin[LINEARIZATION_SIZE:]

    rig = Rig()
    rig.advance(0.02)
    left, right = stored(rig.context)
    assert left[-1] > 0.0 and right[-1] > 0.0  # formed, with w > 0
    solves = rig.counters()[ARM_SOLVES]
    assert solves > 0
    rig.advance(0.03)
    assert rig.counters()[ARM_SOLVES] == solves
    np.testing.assert_array_equal(np.concatenate(stored(rig.context)), np.concatenate([left, right]))

    twin = rig.context.Clone()
    twin_simulator = Simulator(rig.system, twin)
    moved = rig.hands.copy()
    moved[HAND_SLOT["r"].start + 9] += 0.02  # 2 cm forward: the right arm moves > jacobian_reuse_rad
    for context in (rig.context, twin):
        rig.system.GetInputPort("desired_hand_poses").FixValue(context, moved)
    rig.advance(0.08)
    twin_simulator.AdvanceTo(0.08)
    np.testing.assert_array_equal(rig.command(), rig.system.GetOutputPort("desired_state").Eval(twin))
    new_left, new_right = stored(rig.context)
    np.testing.assert_array_equal(new_left, left)
    assert np.abs(new_right[:7] - right[:7]).max() > ArmIkParams().jacobian_reuse_rad
    assert rig.counters()[ARM_SOLVES] > solves
    cmd = rig.command()
    for lin, own, other in ((new_left, "l", "r"), (new_right, "r", "l")):
        near = np.abs(lin[:7] - cmd[robot_model.ARM[own]]).max()
        assert near <= 2 * ArmIkParams().jacobian_reuse_rad
        assert near < np.abs(lin[:7] - cmd[robot_model.ARM[other]]).max()


def test_an_emergency_warns_once_however_often_drake_evaluates_its_tick(caplog):
    """The warning of an emergency is logged once per event: evaluating the
    tick that engages it three more times (as Drake may, e.g. for a forced
    update or a monitor) logs nothing more, and every evaluation computes the
    same state (the count stays one event). A later, second event warns
    again."""
    rig = Rig()
    rig.advance(0.0105)
    far = rig.hands.copy()
    far[HAND_SLOT["r"].start + 9] += 2.0  # out of reach
    ticks = TickHistogram()  # counts the evaluations of the tick
    rig.system.attach_tick_timer(ticks)
    with caplog.at_level("WARNING", logger="handwalk.systems.compensator"):
        states = []
        for _ in range(4):
            # Fixing the input anew invalidates the cached update, so Drake
            # computes the tick again.
            rig.fix("desired_hand_poses", far)
            state = rig.system.EvalUniquePeriodicDiscreteUpdate(rig.context)
            states.append(np.concatenate([state.get_vector(i).CopyToVector() for i in range(state.num_groups())]))
        assert ticks.total == 4
        for other in states[1:]:
            np.testing.assert_array_equal(other, states[0])
        warnings = [r for r in caplog.records if "unreachable" in r.getMessage()]
        assert len(warnings) == 1
        rig.advance(0.0305)
        assert sum("unreachable" in r.getMessage() for r in caplog.records) == 1
        assert rig.counters()[2] == 1
        # Back in reach, then out again: a second event, a second warning.
        rig.fix("desired_hand_poses", rig.hands)
        rig.advance(0.2005)
        rig.fix("desired_hand_poses", far)
        rig.advance(0.2205)
    assert rig.counters()[2] == 2
    assert sum("unreachable" in r.getMessage() for r in caplog.records) == 2


def test_a_torso_estimate_ahead_of_the_reference_drives_the_fast_stabilizer_back():
    """The dead-reckoned torso 2 cm ahead of its reference, at rest: the
    capture-point error output is c_e + ċ_e/ω with c_e that 2 cm less the
    slow offset (which drifts: its rate enters ċ_e), and the fast offset
    moves the torso back."""
    from handwalk.walking.balance import FAST_OFFSET, SLOW_OFFSET, SLOW_RATE, lipm_omega

    rig = Rig()
    X = rig.posture.X_WT
    rig.fix("torso_pose", pack_pose(X.rotation().matrix(), X.translation() + [0.02, 0.0, 0.0]))
    rig.advance(0.3)
    state = rig.system.GetOutputPort("balance_state").Eval(rig.context)
    error = rig.system.GetOutputPort("capture_point_error").Eval(rig.context)
    omega = lipm_omega(rig.ref[REF.torso_p][2])
    expected = 0.02 - state[SLOW_OFFSET][0] - state[SLOW_RATE][0] / omega
    assert error[0] == pytest.approx(expected, abs=2e-4)  # the filter's lag on a slow ramp
    assert abs(error[1]) < 1e-9
    assert state[FAST_OFFSET][0] < -0.01
