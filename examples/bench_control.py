"""Cost of the 1 kHz control path in isolation: one arm IK tick (both arms),
one estimator update, one hand command update, and the whole compensator
tick inside its own small Diagram.

    python examples/bench_control.py [--ticks 5000] [--repeats 3]

The arm IK (two solve_arm_ik calls, and the compensator's arm_commands_tick,
which also makes the emergency-mode commands) follows the ``stand`` scenario's command: the right hand traces a
5 cm circle in the torso's y–z plane (2.5 s period), the left hand holds
still, and each solve starts from the previous solution, as the compensator
does. The compensator runs in a Diagram with that circle as its hand command
source and every other input fixed to the standing state (the measured ZMP
1 cm off its reference, so that the compliance law works); its figure is the
one the scenario reports, the tick histogram that a TickHistogram attached
to the compensator collects, plus the wall time per simulated tick (framework included).

Each figure is the median and the 99th percentile in µs; with ``--repeats``
the variants run in turn, so that machine noise hits all of them alike.
Benchmarks only: no test times anything.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.common.value import Value
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from handwalk.kinematics.arm_ik import LINEARIZATION_SIZE, ArmIkParams, ArmRequest, ArmStatus, EmergencyMode
from handwalk.kinematics.arm_ik import arm_commands_tick, solve_arm_ik
from handwalk.model import robot as robot_model
from handwalk.scenarios.posture import initial_posture, standing_reference
from handwalk.systems import tick_timer
from handwalk.systems.tick_timer import TickHistogram
from handwalk.systems.compensator import BalanceCompensator, CompensatorSettings
from handwalk.systems.estimator import DeadReckoningEstimator
from handwalk.systems.hand_commands import ProfileHandCommand, circle_offset
from handwalk.systems.hand_pose_vector import HAND_SLOT, pack_pose
from handwalk.walking.reference import REF, ConstantBalanceReference

RADIUS_M, PERIOD_S = 0.05, 2.5


def _stats(us) -> str:
    us = np.asarray(us)
    return f"median {np.median(us):7.1f}  p99 {np.percentile(us, 99):7.1f}"


def _arm_targets():
    """Both hands' start targets X_TH in the torso frame, and the start angles."""
    posture = initial_posture()
    R_WT, p_WT = posture.X_WT.rotation().matrix(), posture.X_WT.translation()
    targets = {}
    for s in "lr":
        pose = posture.hand_poses[HAND_SLOT[s]]
        targets[s] = (R_WT.T @ pose[:9].reshape(3, 3), R_WT.T @ (pose[9:12] - p_WT))
    q = {s: posture.joints[robot_model.ARM[s]].copy() for s in "lr"}
    return R_WT, targets, q


def bench_arm_ik(ticks: int) -> list[float]:
    """µs per tick for both arms' solve_arm_ik, the right hand on the circle."""
    R_WT, targets, q = _arm_targets()
    params = ArmIkParams()
    cost = []
    for k in range(ticks):
        d = R_WT.T @ circle_offset(k * 1e-3, RADIUS_M, PERIOD_S)
        p_right = targets["r"][1] + d
        start = time.perf_counter()
        left = solve_arm_ik("l", targets["l"][0], targets["l"][1], q["l"], params)
        right = solve_arm_ik("r", targets["r"][0], p_right, q["r"], params)
        cost.append((time.perf_counter() - start) * 1e6)
        if not (left.ok and right.ok):
            raise RuntimeError(f"tick {k}: the arm IK failed ({left.status!r}, {right.status!r})")
        q["l"], q["r"] = left.q, right.q
    return cost


def bench_arm_tick(ticks: int) -> list[float]:
    """µs per tick for arm_commands_tick (both arms' solves and commands, the
    compensator's call, carrying each arm's J# from tick to tick as the
    compensator does), on the same circle."""
    R_WT, targets, q = _arm_targets()
    params = ArmIkParams()
    R = {s: targets[s][0].ravel().tolist() for s in "lr"}
    q = {s: q[s].tolist() for s in "lr"}
    lin = {s: [0.0] * LINEARIZATION_SIZE for s in "lr"}
    zeros = [0.0] * 7
    cost = []
    for k in range(ticks):
        d = R_WT.T @ circle_offset(k * 1e-3, RADIUS_M, PERIOD_S)
        p = {"l": targets["l"][1].tolist(), "r": (targets["r"][1] + d).tolist()}
        start = time.perf_counter()
        arms = arm_commands_tick(
            [ArmRequest(s, EmergencyMode.RELEASE, R[s], p[s], q[s], q[s], zeros, ArmStatus.OK, lin[s]) for s in "lr"],
            1e-3,
            params,
        )
        cost.append((time.perf_counter() - start) * 1e6)
        if not all(a.ik_status == 0 for a in arms):
            raise RuntimeError(f"tick {k}: the arm IK failed")
        q = {"l": arms[0].q, "r": arms[1].q}
        lin = {"l": arms[0].linearization, "r": arms[1].linearization}
    return cost


def _compensator_simulator():
    posture = initial_posture()
    ref = standing_reference(posture)
    X = posture.X_WT
    builder = DiagramBuilder()
    comp = builder.AddSystem(BalanceCompensator(CompensatorSettings(), initial_joints=posture.joints))
    hands = builder.AddSystem(ProfileHandCommand(posture.hand_poses, ["r"], np.zeros(3), RADIUS_M, PERIOD_S))
    builder.Connect(hands.get_output_port(), comp.GetInputPort("desired_hand_poses"))
    zmp = ref[REF.zmp] + np.array([0.01, 0.0])
    standing = builder.AddSystem(ConstantValueSource(Value[object](ConstantBalanceReference(ref))))
    builder.Connect(standing.get_output_port(), comp.GetInputPort("reference"))
    fixed = {
        "joint_positions": posture.joints,
        "joint_velocities": np.zeros(robot_model.NUM_JOINTS),
        "torso_pose": pack_pose(X.rotation().matrix(), X.translation()),
        "measured_zmp": zmp,
    }
    for name, value in fixed.items():
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value, dtype=float)))
        builder.Connect(source.get_output_port(), comp.GetInputPort(name))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    return simulator, comp


def bench_compensator(ticks: int) -> tuple[np.ndarray, float]:
    """The compensator's own tick histogram and the wall µs per simulated tick."""
    simulator, comp = _compensator_simulator()
    timer = TickHistogram()
    comp.attach_tick_timer(timer)
    start = time.perf_counter()
    simulator.AdvanceTo(ticks * 1e-3)
    wall = (time.perf_counter() - start) / ticks * 1e6
    return timer.counts.copy(), wall


def _time_update(system, callback, fix: dict, ticks: int) -> list[float]:
    """µs per call of a discrete update ``callback``, called directly on a
    context whose inputs are fixed and whose state is advanced by hand."""
    context = system.CreateDefaultContext()
    for name, value in fix.items():
        system.GetInputPort(name).FixValue(context, np.asarray(value, dtype=float))
    state = context.get_discrete_state().Clone()
    cost = []
    for k in range(ticks):
        context.SetTime(k * 1e-3)
        start = time.perf_counter()
        callback(context, state)
        cost.append((time.perf_counter() - start) * 1e6)
        context.SetDiscreteState(state)
    return cost


def bench_estimator(ticks: int) -> list[float]:
    posture = initial_posture()
    X = posture.X_WT
    est = DeadReckoningEstimator(posture.footprints, pack_pose(X.rotation().matrix(), X.translation()))
    fix = {
        "joint_positions": posture.joints,
        "imu_orientation": X.rotation().ToQuaternion().wxyz(),
        "imu_angular_velocity": np.zeros(3),
        "foot_forces": [280.0, 280.0],
    }
    return _time_update(est, est._update, fix, ticks)


def bench_hand_command(ticks: int) -> list[float]:
    posture = initial_posture()
    hands = ProfileHandCommand(posture.hand_poses, ["r"], np.zeros(3), RADIUS_M, PERIOD_S)
    return _time_update(hands, hands._update, {}, ticks)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    for r in range(args.repeats):
        print(f"-- repeat {r + 1}/{args.repeats} (µs)")
        print(f"  arm IK, both arms         {_stats(bench_arm_ik(args.ticks))}")
        print(f"  arm_commands_tick         {_stats(bench_arm_tick(args.ticks))}")
        print(f"  estimator update          {_stats(bench_estimator(args.ticks))}")
        print(f"  hand command update       {_stats(bench_hand_command(args.ticks))}")
        hist, wall = bench_compensator(args.ticks)
        median, p99 = tick_timer.percentile_us(hist, 50), tick_timer.percentile_us(hist, 99)
        print(f"  compensator tick (state)  median {median:7.1f}  p99 {p99:7.1f}   wall/tick {wall:7.1f}")


if __name__ == "__main__":
    main()
