"""The jump filter as a Diagram system (handwalk.systems.hand_commands.
HandCommandFilter) between a hand command and the compensator."""

import math

import numpy as np
import pytest
from pydrake.common.value import Value
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from handwalk.kinematics.chain import arm_chain
from handwalk.model import robot as robot_model
from handwalk.scenarios.posture import initial_posture, standing_reference
from handwalk.systems.compensator import BalanceCompensator, CompensatorSettings
from handwalk.systems.hand_commands import HandCommandFilter, moved_start_poses
from handwalk.systems.hand_pose_vector import HAND_SLOT, pack_pose
from handwalk.walking import fast_method as fm
from handwalk.walking import hand_filter as hf
from handwalk.walking.reference import REF, ConstantBalanceReference

DT = 1e-3


class FilteredRig:
    """A command source (a fixed value, changed by the test) through the
    filter into a compensator whose other inputs hold a standing state."""

    def __init__(self, params=hf.JumpFilterParams(), with_compensator=True):
        self.posture = initial_posture()
        b = DiagramBuilder()
        self.source = b.AddSystem(ConstantVectorSource(self.posture.hand_poses))
        self.filter = b.AddSystem(HandCommandFilter(self.posture.hand_poses, params))
        b.Connect(self.source.get_output_port(), self.filter.GetInputPort("raw_hand_poses"))
        if not with_compensator:
            self.diagram = b.Build()
            self.simulator = Simulator(self.diagram)
            return
        self.comp = b.AddSystem(BalanceCompensator(CompensatorSettings(), initial_joints=self.posture.joints))
        b.Connect(self.filter.GetOutputPort("desired_hand_poses"), self.comp.GetInputPort("desired_hand_poses"))
        for name in ("reference", "joint_positions", "joint_velocities", "torso_pose", "measured_zmp"):
            b.ExportInput(self.comp.GetInputPort(name), name)
        self.diagram = b.Build()
        self.simulator = Simulator(self.diagram)
        ctx = self.simulator.get_mutable_context()
        ref = standing_reference(self.posture)
        X = self.posture.X_WT
        self.diagram.GetInputPort("reference").FixValue(ctx, Value[object](ConstantBalanceReference(ref)))
        self.diagram.GetInputPort("joint_positions").FixValue(ctx, self.posture.joints)
        self.diagram.GetInputPort("joint_velocities").FixValue(ctx, np.zeros(robot_model.NUM_JOINTS))
        self.diagram.GetInputPort("torso_pose").FixValue(ctx, pack_pose(X.rotation().matrix(), X.translation()))
        self.diagram.GetInputPort("measured_zmp").FixValue(ctx, ref[REF.zmp])

    def command_hands(self, hands):
        ctx = self.source.GetMyMutableContextFromRoot(self.simulator.get_mutable_context())
        self.source.get_mutable_source_value(ctx).set_value(np.asarray(hands, dtype=float))

    def filtered(self):
        ctx = self.filter.GetMyContextFromRoot(self.simulator.get_context())
        return self.filter.GetOutputPort("desired_hand_poses").Eval(ctx).copy()

    def arm_hand_position(self, side):
        ctx = self.comp.GetMyContextFromRoot(self.simulator.get_context())
        q = self.comp.GetOutputPort("desired_state").Eval(ctx)[robot_model.ARM[side]]
        _, p_TH = arm_chain(side).forward(q)
        return self.posture.X_WT.multiply(p_TH)


def test_a_change_within_the_speed_limit_reaches_the_arm_command_one_tick_later():
    """Sec. 2.1 through the filter: a 0.4 mm change (under max_speed · 1 ms
    = 0.5 mm) passes the filter untouched and shows up in the arm joint
    command on the next 1 ms tick, as without a filter."""
    rig = FilteredRig()
    rig.simulator.AdvanceTo(0.0205)
    moved = rig.posture.hand_poses.copy()
    moved[HAND_SLOT["r"].start + 10] += 4e-4
    rig.command_hands(moved)
    np.testing.assert_array_equal(rig.filtered(), moved)  # the same tick, unchanged
    rig.simulator.AdvanceTo(0.0215)  # one tick (t = 0.021) later
    assert rig.arm_hand_position("r")[1] == pytest.approx(moved[HAND_SLOT["r"].start + 10], abs=2e-5)


@pytest.mark.parametrize("offset,yaw_deg", [((0.0, 0.0, -0.05), 0.0), ((0.06, 0.06, -0.06), 0.0), ((0.0, 0.0, 0.0), 20.0)])
def test_a_jump_is_reached_within_the_settling_time_at_a_bounded_speed(offset, yaw_deg):
    """A command that jumps (5 cm down; the ±6 cm box's corner; a 20° yaw)
    is reached by the filter's output within 1 % after settling_time(ω,
    0.01), at a hand speed never above the peak |Δ| ω / e plus the passed
    part."""
    params = hf.JumpFilterParams()
    rig = FilteredRig(params, with_compensator=False)
    target = moved_start_poses(rig.posture.hand_poses, ["r"], offset, math.radians(yaw_deg))
    rig.command_hands(target)
    sl = HAND_SLOT["r"]
    jump = float(np.linalg.norm(offset))
    t99 = hf.settling_time(params.omega, 0.01)
    times = np.arange(0.0005, t99 + 0.2, 0.01)
    p, yaw = [], []
    for t in times:
        rig.simulator.AdvanceTo(t)
        out = rig.filtered()
        p.append(out[sl][9:12])
        R = out[sl][:9].reshape(3, 3)
        yaw.append(math.atan2(R[1, 0], R[0, 0]))
    p, yaw = np.array(p), np.unwrap(yaw)
    start = rig.posture.hand_poses[sl]
    R0 = start[:9].reshape(3, 3)
    yaw0 = math.atan2(R0[1, 0], R0[0, 0])
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(times)
    assert speed.max() <= hf.peak_speed(jump, params.omega) + params.max_speed * DT / 0.01 + 1e-9
    rate = np.abs(np.diff(yaw)) / np.diff(times)
    assert rate.max() <= hf.peak_speed(math.radians(yaw_deg), params.omega) + params.max_angular_speed * DT / 0.01 + 1e-9
    late = times >= t99
    assert np.linalg.norm(p[late] - target[sl][9:12], axis=1).max() <= 0.01 * jump + 1e-9
    assert np.abs(yaw[late] - (yaw0 + math.radians(yaw_deg))).max() <= 0.01 * math.radians(yaw_deg) + 1e-9


def test_a_command_that_is_not_finite_passes_to_the_compensator_and_leaves_the_filter_alone():
    """A NaN command comes out untouched (for the compensator to reject and
    count) and the filter's state keeps the last valid command."""
    rig = FilteredRig()
    rig.simulator.AdvanceTo(0.0105)
    bad = rig.posture.hand_poses.copy()
    bad[HAND_SLOT["l"].start + 9] = np.nan
    rig.command_hands(bad)
    assert np.isnan(rig.filtered()[HAND_SLOT["l"].start + 9])
    rig.simulator.AdvanceTo(0.0205)
    ctx = rig.filter.GetMyContextFromRoot(rig.simulator.get_context())
    assert np.isfinite(ctx.get_discrete_state_vector().CopyToVector()).all()
    rig.command_hands(rig.posture.hand_poses)
    np.testing.assert_array_equal(rig.filtered(), rig.posture.hand_poses)
    counters = rig.comp.GetOutputPort("counters").Eval(rig.comp.GetMyContextFromRoot(rig.simulator.get_context()))
    assert counters[0] >= 1  # REJECTED


def test_the_position_deficit_predicts_where_the_filter_takes_a_held_jump():
    """The prediction the pattern generator makes from the filter's
    ``position_deficit`` (fast_method.ExtrapolatedHands with the deficit, the
    command's velocity zero) is the filter's own future output: with the
    command held after the jump, the output is the command less a deficit
    that the filter decays by the exact solution, so the two agree to
    rounding (1e-9 m) at every later tick, read 50 ms into the jump."""
    params = hf.JumpFilterParams()
    rig = FilteredRig(params, with_compensator=False)
    target = moved_start_poses(rig.posture.hand_poses, ["l", "r"], (0.06, -0.06, -0.06), 0.0)
    rig.command_hands(target)
    rig.simulator.AdvanceTo(0.0505)
    ctx = rig.filter.GetMyContextFromRoot(rig.simulator.get_context())
    owed = rig.filter.GetOutputPort("position_deficit").Eval(ctx).reshape(2, 2, 3)
    out = rig.filtered()
    R0 = np.stack([out[HAND_SLOT[s]][:9].reshape(3, 3) for s in ("l", "r")])
    p0 = np.stack([out[HAND_SLOT[s]][9:12] for s in ("l", "r")])
    assert np.linalg.norm(owed[1, 0]) > 0.05  # most of the 10 cm jump is still owed
    t0 = 0.0505
    hands = fm.ExtrapolatedHands(R0, p0, np.zeros((2, 3)), t0, 10.0, owed[:, 0], owed[:, 1], params.omega)
    times = t0 + 0.01 * np.arange(1, 120)
    _, p_pred = hands.poses(times)
    for i, t in enumerate(times):
        rig.simulator.AdvanceTo(t)
        out = rig.filtered()
        for k, s in enumerate(("l", "r")):
            assert np.abs(out[HAND_SLOT[s]][9:12] - p_pred[k, i]).max() < 1e-9
