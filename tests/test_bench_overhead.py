"""The overhead bench's reference and its instruments.

The plant alone must be the physics and nothing else: no controller, no
sensor, no logger, and its PD servos hold the initial posture. Its arms hang
free, so their static balance is the servo's alone: each arm joint settles
where the PD torque carries gravity, q − q_d = τ_g / Kp (Drake's gravity
generalized forces, which the bench does not use).
"""

import math

import numpy as np
import pytest
from pydrake.multibody.tree import JointActuatorIndex
from pydrake.systems.framework import LeafSystem

from handwalk import bench_overhead
from handwalk.bench_overhead import (
    CallbackTimer,
    _simulate,
    build_plant_alone,
    build_plant_replay,
    initial_posture_of,
    record_plant_inputs,
    set_plant_alone_initial_conditions,
    set_plant_replay_initial_conditions,
    shipped_scenarios_without_cameras,
    timed_callbacks,
)
from handwalk.model import robot as robot_model
from handwalk.model.robot import diagrams_dir
from handwalk.scenarios.schema import load_scenario


@pytest.mark.parametrize("name,gain_scale", [("stand", 1.0), ("fixed_hand_model_error", 1.0), ("stand", 0.6)])
def test_the_plant_alone_has_no_controllers_and_holds_the_posture(name, gain_scale):
    scenario = load_scenario(diagrams_dir() / f"{name}.yaml")
    scenario.model_error.gain_scale = gain_scale
    posture = initial_posture_of(scenario)
    diagram, robot = build_plant_alone(scenario, posture)
    kinds = sorted(type(s).__name__ for s in diagram.GetSystems())
    assert kinds == ["ConstantVectorSource", "MultibodyPlant", "SceneGraph"]
    assert all(type(s).__module__.startswith("pydrake") for s in diagram.GetSystems())  # no Python system

    _, context = _simulate(diagram, lambda c: set_plant_alone_initial_conditions(scenario, robot, posture, c), 0.6)
    plant = robot.plant
    ctx = plant.GetMyContextFromRoot(context)
    q, v = plant.GetPositions(ctx), plant.GetVelocities(ctx)
    idx = robot.index
    joints = q[idx.q_joint]
    p_WT = q[idx.q_base[4:]]
    w, x, y, z = q[idx.q_base[:4]] / np.linalg.norm(q[idx.q_base[:4]])
    tilt_deg = math.degrees(math.acos(min(1.0, 1.0 - 2.0 * (x * x + y * y))))
    assert abs(p_WT[2] - posture.X_WT.translation()[2]) < 0.005 and tilt_deg < 1.0
    assert np.abs(v).max() < 0.01  # at rest
    gravity = plant.CalcGravityGeneralizedForces(ctx)
    for k in np.concatenate([robot_model.ARM["l"], robot_model.ARM["r"]]):
        actuator = plant.get_joint_actuator(JointActuatorIndex(int(k)))
        kp = actuator.get_controller_gains().p
        sag = gravity[actuator.joint().velocity_start()] / kp
        assert joints[k] - posture.joints[k] == pytest.approx(sag, rel=0.02, abs=1e-5), actuator.joint().name()


@pytest.mark.parametrize("name", ["walk_forward", "guided_walk"])
def test_the_plant_replaying_a_scenario_walks_its_walk_with_no_controller(name):
    """Fed the servo targets and torques its plant got at every tick, the
    scenario's robot (and the guided walk's person) moves as it did in the
    scenario: the same computation on the same inputs, so the same state to
    rounding, as the robot starts its walk. The replay is C++ alone."""
    from handwalk.scenarios.build import build_scenario, set_initial_conditions

    scenario = load_scenario(diagrams_dir() / f"{name}.yaml")
    horizon = 1.6
    recording = record_plant_inputs(scenario, horizon)
    assert recording.times.size == round(horizon / 1e-3) + 1 and recording.times[0] == 0.0
    assert {"h7_desired_state", "h7_actuation"} <= set(recording.inputs)
    assert recording.unreplayed == ()  # neither scenario pushes or grasps
    posture = initial_posture_of(scenario)
    diagram, robot = build_plant_replay(scenario, posture, recording)
    assert all(type(s).__module__.startswith("pydrake") for s in diagram.GetSystems())
    _, replay_context = _simulate(
        diagram, lambda c: set_plant_replay_initial_conditions(scenario, robot, recording, c), horizon)
    built = build_scenario(scenario)
    _, context = _simulate(built.diagram, lambda c: set_initial_conditions(built, c), horizon)

    def state(r, root):
        return r.plant.GetPositionsAndVelocities(r.plant.GetMyContextFromRoot(root))

    x_scenario = state(built.robot, context)
    np.testing.assert_allclose(state(robot, replay_context), x_scenario, rtol=0.0, atol=1e-9)
    # It moved: the desired state the servos were given changed by centimetres.
    desired = recording.inputs["h7_desired_state"]
    assert np.abs(desired - desired[0]).max() > 0.01


def test_callback_times_are_exclusive_and_add_up(monkeypatch):
    clock = [0.0]
    monkeypatch.setattr(bench_overhead.time, "perf_counter", lambda: clock[0])
    timer = CallbackTimer()

    def advance(dt):
        clock[0] += dt

    inner = timer.wrap("inner", lambda: advance(5.0))

    def outer_body():
        advance(3.0)
        inner()
        inner()
        advance(2.0)

    outer = timer.wrap("outer", outer_body)
    outer()
    assert timer.seconds == {"outer": 5.0, "inner": 10.0}
    assert timer.calls == {"outer": 1, "inner": 2}
    assert sum(timer.seconds.values()) == clock[0]


class _Doubler(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("u", 1)
        self.DeclareVectorOutputPort("y", 1, self._calc)

    def _calc(self, context, output):
        output.SetFromVector(2.0 * self.get_input_port().Eval(context))


def test_timed_callbacks_wraps_what_is_declared_inside_and_restores_leaf_system():
    original = LeafSystem.DeclareVectorOutputPort
    timer = CallbackTimer()
    with timed_callbacks(timer):
        timed = _Doubler()
    assert LeafSystem.DeclareVectorOutputPort is original
    untimed = _Doubler()
    for system in (timed, untimed):
        context = system.CreateDefaultContext()
        system.get_input_port().FixValue(context, [1.5])
        assert system.get_output_port().Eval(context)[0] == 3.0
    assert timer.calls == {timed: 1}


@pytest.mark.parametrize("calls", [1, 7])
def test_the_python_call_floor_adds_that_many_calls_a_tick_and_nothing_else(calls):
    """The floor's Diagram makes exactly ``calls`` Python callbacks a tick
    (counted by the breakdown's timer over 0.2 s), and its plant moves as
    the plant alone's does, to the bit: the calls pass numbers on and act
    on nothing."""
    scenario = load_scenario(diagrams_dir() / "stand.yaml")
    posture = initial_posture_of(scenario)
    timer = CallbackTimer()
    with timed_callbacks(timer):
        floor, floor_robot = build_plant_alone(scenario, posture, python_calls=calls)
    timer.reset()
    _, floor_context = _simulate(
        floor, lambda c: set_plant_alone_initial_conditions(scenario, floor_robot, posture, c), 0.2)
    assert sum(timer.calls.values()) == calls * 200  # the ticks at 0, 1, ..., 199 ms (200 ms starts the next step)
    alone, robot = build_plant_alone(scenario, posture)
    _, context = _simulate(alone, lambda c: set_plant_alone_initial_conditions(scenario, robot, posture, c), 0.2)
    np.testing.assert_array_equal(
        floor_robot.plant.GetPositionsAndVelocities(floor_robot.plant.GetMyContextFromRoot(floor_context)),
        robot.plant.GetPositionsAndVelocities(robot.plant.GetMyContextFromRoot(context)))


def test_the_measured_zmp_computes_its_reading_once_a_tick_for_every_output_and_its_update():
    """The measured ZMP's outputs are parts of one reading that its update
    reads too, split in C++: with both outputs the controllers read and
    its update, it makes two calls a tick (four if each output called into
    Python, and as many more if each computed its own reading)."""
    from handwalk.systems.measurement_filters import MeasuredZmp

    timer = CallbackTimer()
    with timed_callbacks(timer):
        zmp = MeasuredZmp(0.004)
    context = zmp.CreateDefaultContext()
    pose = np.concatenate([np.eye(3).ravel(), [0.0, 0.1, 0.0]])
    zmp.GetInputPort("sole_poses").FixValue(context, np.concatenate([pose, pose]))
    wrenches = np.zeros(24)
    wrenches[[17, 23]] = 300.0  # both feet loaded
    zmp.GetInputPort("wrenches").FixValue(context, wrenches)
    ticks = 10
    for k in range(ticks):
        context.SetTime(k * 1e-3)
        zmp.GetOutputPort("foot_normal_forces").Eval(context)
        zmp.GetOutputPort("foot_cops").Eval(context)
        zmp.GetOutputPort("p_WZ_xy").Eval(context)
        context.SetDiscreteState(zmp.EvalUniquePeriodicDiscreteUpdate(context))
    assert timer.calls == {zmp.leaf: 2 * ticks}


def test_the_hand_command_filter_computes_its_tick_once_for_its_outputs_and_its_update():
    """The hand command filter's outputs are parts of one tick that its
    update reads too, split in C++: two calls a tick, while the command
    moves (the filter steps) and while it holds."""
    from handwalk.scenarios.posture import initial_posture
    from handwalk.systems.hand_commands import HandCommandFilter

    start = initial_posture().hand_poses
    timer = CallbackTimer()
    with timed_callbacks(timer):
        hand_filter = HandCommandFilter(start)
    context = hand_filter.CreateDefaultContext()
    ticks = 10
    for k in range(ticks):
        command = start.copy()
        command[9] += 0.0005 * min(k, ticks // 2)  # moves, then holds
        hand_filter.GetInputPort("raw_hand_poses").FixValue(context, command)
        context.SetTime(k * 1e-3)
        hand_filter.GetOutputPort("desired_hand_poses").Eval(context)
        hand_filter.GetOutputPort("position_deficit").Eval(context)
        context.SetDiscreteState(hand_filter.EvalUniquePeriodicDiscreteUpdate(context))
    assert timer.calls == {hand_filter.leaf: 2 * ticks}


def test_every_shipped_scenario_without_cameras_is_benched():
    """Every shipped scenario but the two reaching ones, whose visual servo
    renders the head cameras."""
    names = shipped_scenarios_without_cameras()
    assert {"stand", "fixed_hand", "walk_forward", "chair_push", "guided_walk", "pivot_turn"} <= set(names)
    assert not {"reaching", "reaching_slip"} & set(names)


def test_the_report_states_each_ratio_its_two_times_and_every_part_of_the_breakdown():
    systems = {
        "balance_compensator": {"s_per_s": 0.3, "share": 0.2, "calls_per_s": 1000.0},
        "contact_monitor": {"s_per_s": 0.05, "share": 0.03, "calls_per_s": 1000.0},
        bench_overhead.CPP_REMAINDER: {"s_per_s": 1.15, "share": 0.77},
    }
    overhead = {
        "fixed_hand": {
            "horizon_s": 2.0, "repeats": 3, "plant_s_per_s": 0.5432, "scenario_s_per_s": 1.6789, "ratio": 3.091, "cpu_ratio": 2.876,
            "compensator_tick_us": 133.0, "plant_step_us": 543.2, "tick_over_plant_step": 0.246,
            "replay": {"s_per_s": 0.6123, "over_plant_alone": 1.127, "scenario_over_replay": 2.742,
                       "torso_gap_m_max": 0.0, "inputs": ["h7_actuation", "h7_desired_state"],
                       "not_replayed": ["applied_spatial_force"]},
            "runs": [{"load_average_1min": 1.5}, {"load_average_1min": 2.5}],
            "breakdown": {"instrumented_s_per_s": 1.5, "python_share": 0.23, "systems": systems,
                          "remainder_less_plant_alone_s_per_s": 0.6068},
            "python_call_floor": {"python_calls_per_tick": 17, "horizon_s": 3.0, "repeats": 3, "ratio": 1.234},
        },
        "pattern_over_zmp_planner": {"fast_method_ms_per_step": 40.0, "drake_zmp_planner_ms_per_step": 7.5,
                                     "ratio": 5.33, "fast_method_zmp_error_mm_max": 0.99},
    }
    text = bench_overhead.overhead_report(overhead)
    head = next(line for line in text.splitlines() if line.startswith("fixed_hand:"))
    assert "plant alone 0.543 s/s" in head and "scenario 1.679 s/s" in head and "ratio 3.09" in head
    assert "load average 1.5-2.5" in head and "the same ratio in CPU time: 2.88" in text
    assert ("the plant replaying the scenario 0.612 s/s: 1.13 x the plant alone; the scenario over it 2.74"
            in text and "not replayed: applied_spatial_force" in text)
    assert "0.25 (target <= 0.1)" in text and "Python systems 23 %" in text and "0.6068 s/s" in text
    for label, row in systems.items():
        line = next(line for line in text.splitlines() if line.strip().startswith(label))
        assert f"{row['s_per_s']:.4f} s/s" in line and f"{100 * row['share']:.1f} %" in line
    assert "with 17 trivial Python calls a tick (the scenario's count): ratio 1.23" in text
    assert "5.3x (target <= 3x)" in text
