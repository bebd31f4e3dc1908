"""The one Diagram builder: wires a scenario's systems, and nothing more.

    hand command (profile, or teleop twist) ───────────────────────┐
      ├─▶ TorsoTransitionPlanner ─▶ pattern generator ─▶ reference ┤   (paper Fig. 2;
      │     (or a fixed footstep list)     ▲                       │    standing: a
      └────────────────────────────────────┘                       │    constant reference)
    sensors ── estimator (─▶ planner) ─────────────────────────────┼─▶ BalanceCompensator ──▶ plant PD servos
    foot F/T ── measured ZMP ──────────────────────────────────────┘

Ground truth from the plant reaches only the loggers and the contact monitor.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.common.value import Value
from pydrake.systems.primitives import ConstantValueSource, LogVectorOutput

from handwalk.kinematics.arm_ik import EmergencyMode
from handwalk.model.plant import SimulatedRobot, add_simulated_robot, apply_mass_error, make_nominal_model
from handwalk.scenarios.schema import EstimatorConfig, Scenario
from handwalk.systems.compensator import BalanceCompensator, CompensatorSettings
from handwalk.systems.contact_monitor import ContactMonitor
from handwalk.systems.reference_sampler import BalanceReferenceSampler
from handwalk.systems.tick_timer import GenerationTimes, TickHistogram
from handwalk.systems.estimator import MIN_SWING_S, DeadReckoningEstimator
from handwalk.systems.gravity_feedforward import make_gravity_feedforward
from handwalk.systems.hand_commands import (
    HandCommandFilter,
    ProfileHandCommand,
    WalkingFrameHandCommand,
    moved_start_poses,
)
from handwalk.systems.hand_pose_vector import pack_pose
from handwalk.scenarios.guided import add_guidance, guided_hand_command, person_adder
from handwalk.scenarios.posture import InitialPosture, initial_posture, standing_reference
from handwalk.systems.sensors import SensorNoise, add_sensors
from handwalk.systems.measurement_filters import MeasuredZmp
from handwalk.kinematics.attitude import attitude_gain
from handwalk.kinematics.dead_reckoning import torso_position_noise
from handwalk.walking.filters import alpha_beta_gains
from handwalk.kinematics.ground import foot_on_ground, ground_height
from handwalk.kinematics.leg_ik import solve_leg_ik
from handwalk.model import robot as robot_model
from pydrake.math import RollPitchYaw
from handwalk.constants import CONTROL_PERIOD_S, GRAVITY
from handwalk.systems.disturbance import TorsoPush
from handwalk.systems.pattern_generator import FootstepListSource, WalkingPatternGenerator
from handwalk.systems.step_adjustment import StepAdjustment
from handwalk.walking.balance import BalanceGains
from handwalk.scenarios import reaching
from pydrake.multibody.plant import ExternallyAppliedSpatialForceMultiplexer
from handwalk.systems.planner import TorsoTransitionPlanner
from handwalk.systems.teleop import TeleopHandCommand, TwistProfileSource
from handwalk.systems.contact_force import ContactForceMonitor
from handwalk.scenarios.world import CHAIR_BODY, ChairGeometry, add_chair, hand_front_x
from handwalk.kinematics.twist import TwistLimits
from handwalk.systems.hand_pose_vector import unpack_hand
from handwalk.walking.torso_transition import Arrival, PlannerParams, PredictorParams, StepLimits, control_pose
from handwalk.walking.reference import ConstantBalanceReference
from handwalk.walking.gait import GaitParams, StepPlan, plan_steps, standing_footprint, walk_targets
from handwalk.walking.hand_filter import JumpFilterParams

LOG_PERIOD_S = 1e-3
#: The contact monitor is logged at every plant step (1 ms): the worst
#: instant of the ZMP margin and a short touch of a non-foot link are kept.
MONITOR_PERIOD_S = LOG_PERIOD_S


@dataclasses.dataclass
class BuiltScenario:
    """Handles to a built scenario Diagram and its named parts."""

    scenario: Scenario
    diagram: Diagram
    robot: SimulatedRobot
    posture: InitialPosture
    systems: dict
    logs: dict  # name -> VectorLogSink
    visualizer: MeshcatVisualizer | None = None
    meshcat: Meshcat | None = None
    #: Wall-clock instrumentation attached to the systems, outside every
    #: Context: the compensator's TickHistogram and the pattern generator's
    #: GenerationTimes (handwalk.systems.tick_timer).
    timers: dict = dataclasses.field(default_factory=dict)


def ground_tilt_rad(scenario: Scenario) -> tuple[float, float]:
    """The floor's (roll, pitch) tilt of ``scenario`` (rad)."""
    return tuple(math.radians(a) for a in scenario.ground_tilt_deg)


def add_scenario_plant(builder: DiagramBuilder, scenario: Scenario, posture: InitialPosture,
                       people: list | None = None) -> SimulatedRobot:
    """Adds the simulated robot of ``scenario`` to ``builder``: its model
    error, ground and world objects, and the guided walk's person (appended
    to ``people``), placed by ``posture`` (the person grips the hand where
    ``posture.hand_poses`` puts it). Nothing that reads or drives it."""
    add_world = _world_adder(scenario, posture)
    if scenario.guided is not None:
        add_world = person_adder(scenario.guided, posture.hand_poses, [] if people is None else people,
                                 then=add_world)
    return add_simulated_robot(builder, scenario.model_error, ground_tilt_rad=ground_tilt_rad(scenario),
                               add_world=add_world,
                               ground_friction=scenario.ground_friction)


def build_scenario(scenario: Scenario, meshcat: Meshcat | None = None, hand_command=None) -> BuiltScenario:
    """Builds the Diagram of ``scenario``. With ``meshcat``, a visualizer is
    added for recording; without, no Meshcat server is touched.

    ``hand_command``, if given, replaces the scenario's hand command profile:
    a function ``(builder, posture) -> system`` that adds to ``builder`` a
    system whose output port ``desired_hand_poses`` carries the desired hand
    poses (24, world), for a live operator or a test's command stream.
    """
    builder = DiagramBuilder()
    posture = initial_posture()
    people = []  # the guided walk's person, added with the world
    robot = add_scenario_plant(builder, scenario, posture, people)
    plant = robot.plant

    noise = SensorNoise(**dataclasses.asdict(scenario.sensor_noise))
    # The controllers compute the ZMP themselves, from the tared feet.
    sensors = add_sensors(builder, robot, noise, seed=scenario.seed, zmp_foot_input=None)

    h = scenario.hand_command
    walk = _walk_plan(scenario.walking, posture) if scenario.walking.enabled else None
    if hand_command is not None:
        hand_source = hand_command(builder, posture)
    elif scenario.reaching is not None:
        hand_source = reaching.add_reaching_hand_source(builder, scenario.reaching, posture.hand_poses)
    elif scenario.guided is not None:
        hand_source = builder.AddSystem(guided_hand_command(scenario.guided, posture.hand_poses))
    elif scenario.teleop is not None:
        hand_source = _add_teleop(builder, scenario.teleop, posture)
    else:
        hand_source = builder.AddSystem(_hand_source(scenario, posture, walk))
    # The controllers read the command through the jump filter, which starts
    # from where the robot's hands are: a command that starts elsewhere, or
    # jumps later, is reached smoothly (hand_filter.py).
    hand_filter = builder.AddSystem(
        HandCommandFilter(
            posture.hand_poses,
            JumpFilterParams(h.max_speed_m_s, h.max_angular_speed_rad_s, h.jump_omega_rad_s),
        )
    )
    builder.Connect(hand_source.GetOutputPort("desired_hand_poses"), hand_filter.GetInputPort("raw_hand_poses"))
    hand_command = hand_filter.GetOutputPort("desired_hand_poses")
    guided_systems = {}
    if scenario.guided is not None:
        guided_systems = add_guidance(builder, scenario.guided, robot, sensors, people[0], hand_source)
    walking_systems = {}
    if scenario.walking.enabled:
        generator, walking_systems = _add_walking(builder, scenario, posture, walk, hand_filter)
        reference = generator.reference_output()
        # Start exactly on the generator's standing reference, which places
        # the torso so that the centre of mass is over the feet.
        start = generator.reference(generator.CreateDefaultContext()).sample(0.0)
        posture = dataclasses.replace(
            posture, X_WT=RigidTransform(RotationMatrix.MakeZRotation(start.yaw_T), start.p_WT),
            joints=np.array(start.q),
        )
        if scenario.reaching is not None:  # the head aimed at the table, the gripper open
            reaching.set_start_joints(scenario.reaching, posture.joints)
    else:
        standing = builder.AddSystem(
            ConstantValueSource(Value[object](ConstantBalanceReference(standing_reference(posture))))
        )
        standing.set_name("standing_reference")
        reference = standing.get_output_port()

    # On a tilted floor the robot starts upright with its soles flat on it.
    tilt = ground_tilt_rad(scenario)
    ground = _ground_plane(tilt)
    sole_poses = None
    if any(tilt):
        posture, sole_poses = _posture_on_ground(posture, ground)

    gait = scenario.walking
    estimator = builder.AddSystem(
        DeadReckoningEstimator(
            initial_footprints=posture.footprints,
            initial_sole_poses=None if sole_poses is None else _level_sole_poses(sole_poses),
            initial_torso_pose=pack_pose(posture.X_WT.rotation().matrix(), posture.X_WT.translation()),
            # A landing is a step if the foot was up for half a single support.
            min_swing_s=min(MIN_SWING_S, 0.5 * gait.period_s * (1.0 - gait.double_support_ratio)),
            attitude_gain=_attitude_gain(scenario),
            position_gains=_torso_position_gains(noise, scenario.estimator, posture),
        )
    )
    if guided_systems:
        # The led hand is kept within the arm's reach about the believed torso.
        builder.Connect(estimator.GetOutputPort("torso_pose"), guided_systems["force_guidance"].GetInputPort("torso_pose"))
    zmp = builder.AddSystem(MeasuredZmp(scenario.estimator.zmp_time_constant_s, tare=scenario.estimator.foot_tare))
    c = scenario.compensator
    modes = tuple(EmergencyMode[h.emergency.get(s, "release").upper()] for s in "lr")
    compensator = builder.AddSystem(
        BalanceCompensator(
            CompensatorSettings(
                feedback=c.feedback,
                gains=BalanceGains(
                    c.compliance_gains(),
                    c.stabilizer.gains() if c.stabilizer.enabled else None,
                ),
                emergency=modes,
                velocity_filter_s=c.velocity_filter_s,
                hands_in_torso=scenario.guided is not None and scenario.guided.hand_held_in == "torso",
            ),
            initial_joints=posture.joints,
        )
    )

    # Sensors to the estimator and the compensator: the measured ZMP from
    # the tared foot F/T and the believed (3-D) sole poses, low-passed.
    builder.Connect(sensors.joint_positions, estimator.GetInputPort("joint_positions"))
    builder.Connect(sensors.imu_orientation, estimator.GetInputPort("imu_orientation"))
    builder.Connect(sensors.imu_angular_velocity, estimator.GetInputPort("imu_angular_velocity"))
    builder.Connect(sensors.imu_linear_acceleration, estimator.GetInputPort("imu_linear_acceleration"))
    builder.Connect(sensors.wrenches, zmp.GetInputPort("wrenches"))
    builder.Connect(zmp.GetOutputPort("foot_normal_forces"), estimator.GetInputPort("foot_forces"))
    builder.Connect(zmp.GetOutputPort("foot_cops"), estimator.GetInputPort("foot_cops"))
    builder.Connect(estimator.GetOutputPort("sole_poses"), zmp.GetInputPort("sole_poses"))
    builder.Connect(estimator.GetOutputPort("ground_plane"), compensator.GetInputPort("ground_plane"))
    builder.Connect(zmp.GetOutputPort("p_WZ_xy"), compensator.GetInputPort("measured_zmp"))
    builder.Connect(sensors.joint_positions, compensator.GetInputPort("joint_positions"))
    builder.Connect(sensors.joint_velocities, compensator.GetInputPort("joint_velocities"))
    builder.Connect(estimator.GetOutputPort("torso_pose"), compensator.GetInputPort("torso_pose"))
    builder.Connect(reference, compensator.GetInputPort("reference"))
    if "step_adjustment" in walking_systems:
        builder.Connect(
            compensator.GetOutputPort("capture_point_error"),
            walking_systems["step_adjustment"].GetInputPort("capture_point_error"),
        )
        builder.Connect(estimator.GetOutputPort("contact"), walking_systems["step_adjustment"].GetInputPort("foot_contact"))
    builder.Connect(hand_command, compensator.GetInputPort("desired_hand_poses"))
    if "planner" in walking_systems:
        builder.Connect(estimator.GetOutputPort("torso_pose"), walking_systems["planner"].torso_input())
    desired_state = compensator.GetOutputPort("desired_state")
    reach = None
    if scenario.reaching is not None:
        reach = reaching.add_reaching(builder, scenario.reaching, robot, sensors, estimator, compensator,
                                      hand_source, posture.hand_poses, posture.X_WT)
        desired_state = reach.desired_state
    builder.Connect(desired_state, plant.get_desired_state_input_port(robot.model))
    feedforward = builder.AddSystem(make_gravity_feedforward(make_nominal_model()))
    builder.Connect(desired_state, feedforward.GetInputPort("desired_state"))
    builder.Connect(compensator.GetOutputPort("feedforward_gains"), feedforward.GetInputPort("gains"))
    builder.Connect(
        feedforward.GetOutputPort("feedforward_torque"), plant.get_actuation_input_port(robot.model)
    )

    forces = []  # applied spatial forces: a push, a grasp
    if scenario.push is not None:
        push = builder.AddSystem(
            TorsoPush(
                plant.GetBodyByName("torso", robot.model).index(),
                scenario.push.time_s, scenario.push.duration_s, scenario.push.force_n,
            )
        )
        forces.append(push.get_output_port())
    if reach is not None:
        forces.append(reach.systems["grasp"].GetOutputPort("spatial_forces"))
    if len(forces) == 1:
        builder.Connect(forces[0], plant.get_applied_spatial_force_input_port())
    elif forces:
        mux = builder.AddSystem(ExternallyAppliedSpatialForceMultiplexer(len(forces)))
        for k, port in enumerate(forces):
            builder.Connect(port, mux.get_input_port(k))
        builder.Connect(mux.get_output_port(), plant.get_applied_spatial_force_input_port())

    # Ground truth goes to the loggers only. (No logger reads a port that
    # depends on a controller's state, nor the encoders, whose readings
    # depend on the time: either would be computed twice a tick. The
    # encoders' readings are replayed from the logged state after the run,
    # Sensors.encoder_model.)
    monitor = builder.AddSystem(ContactMonitor(plant, robot.model))
    builder.Connect(plant.get_contact_results_output_port(), monitor.GetInputPort("contact_results"))
    logs = {
        "state": LogVectorOutput(plant.get_state_output_port(), builder, LOG_PERIOD_S),
        # The command as the controllers receive it (after the jump filter),
        # and as the source gave it.
        "hand_command": LogVectorOutput(hand_command, builder, LOG_PERIOD_S),
        "hand_command_raw": LogVectorOutput(hand_source.GetOutputPort("desired_hand_poses"), builder, LOG_PERIOD_S),
        "torso_estimate": LogVectorOutput(estimator.GetOutputPort("torso_pose"), builder, LOG_PERIOD_S),
        "support": LogVectorOutput(estimator.GetOutputPort("support"), builder, LOG_PERIOD_S),
        "contact": LogVectorOutput(monitor.get_output_port(), builder, MONITOR_PERIOD_S),
        "torso_offset": LogVectorOutput(compensator.GetOutputPort("torso_offset"), builder, LOG_PERIOD_S),
    }
    # The reference as the compensator samples it (the desired ZMP and the
    # planned soles), for the ZMP-tracking and landing metrics.
    reference_sampler = builder.AddSystem(BalanceReferenceSampler())
    builder.Connect(reference, reference_sampler.GetInputPort("reference"))
    logs["reference"] = LogVectorOutput(reference_sampler.get_output_port(), builder, LOG_PERIOD_S)
    logs["capture_point_error"] = LogVectorOutput(compensator.GetOutputPort("capture_point_error"), builder, LOG_PERIOD_S)
    if "step_adjustment" in walking_systems:
        logs["step_adjustment"] = LogVectorOutput(
            walking_systems["step_adjustment"].GetOutputPort("adjustment"), builder, LOG_PERIOD_S
        )
    if plant.HasBodyNamed(CHAIR_BODY):
        logs.update(_add_chair_logs(builder, robot, sensors))
    if scenario.guided is not None:
        for name in ("twist_W", "wrench_W"):
            port = guided_systems["force_guidance"].GetOutputPort(name)
            logs[f"guidance_{name[:-2]}"] = LogVectorOutput(port, builder, LOG_PERIOD_S)
    if reach is not None:
        logs.update(reach.logs)
    for name, sink in logs.items():
        sink.set_name(f"log_{name}")
    # Wall-clock timing is instrumentation, not state: it stays out of the
    # Context, so that a cloned Context continues bit for bit.
    timers = {"compensator": TickHistogram()}
    compensator.attach_tick_timer(timers["compensator"])
    if "pattern_generator" in walking_systems:
        timers["pattern_generator"] = GenerationTimes()
        walking_systems["pattern_generator"].attach_generation_timer(timers["pattern_generator"])

    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder,
            robot.scene_graph,
            meshcat,
            MeshcatVisualizerParams(
                publish_period=1.0 / scenario.recording.frame_rate_hz, role=Role.kIllustration
            ),
        )

    diagram = builder.Build()
    diagram.set_name(scenario.name)
    return BuiltScenario(
        scenario=scenario,
        diagram=diagram,
        robot=robot,
        posture=posture,
        systems={
            "hand_command": hand_source,
            "hand_command_filter": hand_filter,
            "estimator": estimator,
            "compensator": compensator,
            "sensors": sensors,
            "measured_zmp": zmp,
            "contact_monitor": monitor,
            **walking_systems,
            **guided_systems,
            **(reach.systems if reach is not None else {}),
        },
        logs=logs,
        visualizer=visualizer,
        meshcat=meshcat,
        timers=timers,
    )


def _ground_plane(tilt_rad) -> tuple[float, float, float, float]:
    """The simulated floor (through the world origin, tilted by roll and
    pitch) as a plane n · p = d (kinematics.ground)."""
    n = RollPitchYaw(tilt_rad[0], tilt_rad[1], 0.0).ToRotationMatrix().matrix()[:, 2]
    return (float(n[0]), float(n[1]), float(n[2]), 0.0)


def _posture_on_ground(posture: InitialPosture, ground) -> tuple[InitialPosture, np.ndarray]:
    """The posture with the soles laid flat onto ``ground`` at their
    footprints, the torso upright and raised by the ground's height under
    it, the legs by IK; and the 24 sole poses X_WF (left, right)."""
    X_WT = posture.X_WT
    p_WT = X_WT.translation().copy()
    p_WT[2] += ground_height(ground, p_WT[0], p_WT[1])
    R_WT = X_WT.rotation().matrix()
    joints = np.array(posture.joints, dtype=float)
    poses = []
    for side, (x, y, yaw) in zip("lr", posture.footprints):
        R_WF, p_WF = foot_on_ground(ground, x, y, 0.0, yaw)
        R_WF = np.reshape(R_WF, (3, 3))
        solution = solve_leg_ik(side, R_WT.T @ R_WF, R_WT.T @ (np.asarray(p_WF) - p_WT))
        if not bool(solution.reachable):
            raise ValueError(f"the {side} leg cannot stand on the tilted floor")
        joints[robot_model.LEG[side]] = solution.q
        poses.append(np.concatenate([R_WF.ravel(), p_WF]))
    posture = dataclasses.replace(posture, X_WT=RigidTransform(X_WT.rotation(), p_WT), joints=joints)
    return posture, np.concatenate(poses)


def _level_sole_poses(sole_poses: np.ndarray) -> np.ndarray:
    """The sole poses with their tilt removed (heading and position kept):
    what the estimator is told at the start; it learns the floor's tilt from
    the IMU and the leg encoders."""
    out = []
    for pose in np.reshape(sole_poses, (2, 12)):
        yaw = math.atan2(pose[3], pose[0])
        out.append(np.concatenate([RollPitchYaw(0.0, 0.0, yaw).ToRotationMatrix().matrix().ravel(), pose[9:12]]))
    return np.concatenate(out)


def _attitude_gain(scenario: Scenario) -> float:
    """The attitude filter's gain K per tick: from the scenario's
    ``estimator.attitude_time_constant_s`` (K = h/τ, 1 for τ = 0), or, unset,
    the steady-state Kalman gain for its gyro and IMU orientation noise."""
    tau = scenario.estimator.attitude_time_constant_s
    if tau is None:
        n = scenario.sensor_noise
        return attitude_gain(n.gyro_rad_s, n.imu_orientation_rad, CONTROL_PERIOD_S)
    return 1.0 if tau <= CONTROL_PERIOD_S else CONTROL_PERIOD_S / tau


def _torso_position_gains(n: SensorNoise, estimator: EstimatorConfig, posture: InitialPosture) -> tuple[float, float]:
    """(α, β) of the estimator's torso position tracker: the steady-state
    Kalman gains for the encoders' noise carried through the leg chain
    (white noise and the quantization's step / √12) and for the error of
    the accelerometer's prediction: its white noise, gravity tilted by the
    IMU's orientation noise (g σ_θ, an upper bound of the filtered
    attitude's) and the scenario's ``estimator.acceleration_model_error_m_s2``."""
    encoder_sigma = math.sqrt(n.encoder_rad ** 2 + n.encoder_step_rad ** 2 / 12.0)
    sigma = torso_position_noise(encoder_sigma, posture.joints[robot_model.LEG["l"]])
    accel_sigma = math.sqrt(n.accelerometer_m_s2 ** 2 + (GRAVITY * n.imu_orientation_rad) ** 2
                            + estimator.acceleration_model_error_m_s2 ** 2)
    return alpha_beta_gains(sigma, accel_sigma, CONTROL_PERIOD_S)


def _walk_plan(w, posture: InitialPosture) -> StepPlan:
    """The whole footstep list of the scenario's walking block, from the
    initial posture's footprints."""
    params = GaitParams(
        period=w.period_s,
        double_support_ratio=w.double_support_ratio,
        clearance=w.clearance_m,
    )
    (xl, yl, yawl), (xr, yr, yawr) = posture.footprints
    left = standing_footprint("l", xl, yl, yawl)
    right = standing_footprint("r", xr, yr, yawr)
    start = (0.5 * (xl + xr), 0.5 * (yl + yr), 0.5 * (yawl + yawr))
    targets = walk_targets(
        w.num_steps, w.step_length_m, math.radians(w.turn_deg), w.first_swing,
        foot_y=0.5 * abs(yl - yr), start=start, turn_from=w.turn_from, lateral_step=w.lateral_step_m,
    )
    return plan_steps(w.start_s, left, right, targets, params)


def _hand_source(scenario: Scenario, posture: InitialPosture, walk: StepPlan | None):
    """The hand command source of the scenario's hand_command block."""
    h = scenario.hand_command
    start = moved_start_poses(posture.hand_poses, h.moving, np.asarray(h.offset_m), math.radians(h.yaw_deg))
    if h.kind == "follow_walk":
        return WalkingFrameHandCommand(start, walk, scenario.duration_s)
    return ProfileHandCommand(
        posture.hand_poses,
        moving=h.moving,
        offset_m=np.asarray(h.offset_m),
        radius_m=h.radius_m if h.kind == "circle" else 0.0,
        period_s=h.period_s,
        velocity_m_s=h.velocity_m_s if h.kind == "linear" else (0.0, 0.0, 0.0),
        move_start_s=h.move_start_s,
        move_duration_s=h.move_duration_s if h.kind == "linear" else 0.0,
        yaw_rad=math.radians(h.yaw_deg),
    )


def _add_walking(builder: DiagramBuilder, scenario: Scenario, posture: InitialPosture, walk: StepPlan,
                 hand_filter: HandCommandFilter):
    """The step plan source (the torso transition planner, or the footstep
    list), the step adjustment if the stabilizer asks for it, and the
    pattern generator; returns the generator (whose reference output is the
    compensator's reference) and the systems. The generator reads the
    filtered hand command, the one the compensator holds the hands at, so
    its ZMP plan moves the arms' mass with them, and what ``hand_filter``
    still owes it, so that its prediction follows a spread jump."""
    w = scenario.walking
    generator = builder.AddSystem(
        WalkingPatternGenerator(walk.left, walk.right, posture.hand_poses, gait_params=walk.params,
                                jump_omega=hand_filter.params.omega)
    )
    hand_command = hand_filter.GetOutputPort("desired_hand_poses")
    builder.Connect(hand_command, generator.desired_hand_poses_input())
    builder.Connect(hand_filter.GetOutputPort("position_deficit"), generator.GetInputPort("hand_deficit"))
    if scenario.planner is not None:
        planner = _add_planner(builder, scenario, posture, generator, walk.left, walk.right, walk.params)
        builder.Connect(hand_command, planner.hand_input())
        plans = planner.step_plan_output()
        systems = {"planner": planner, "pattern_generator": generator}
        initial_plan = plans.Eval(planner.CreateDefaultContext())
    else:
        footsteps = builder.AddSystem(FootstepListSource(walk, preview_steps=w.preview_steps))
        plans = footsteps.get_output_port()
        systems = {"footsteps": footsteps, "pattern_generator": generator}
        initial_plan = footsteps.plans[0]
    c = scenario.compensator
    # The step adjustment moves a footstep list's next footprint; the
    # planner places every footprint itself and chains each plan from its
    # own last one (the generator needs a plan's feet to match its previous
    # reference), so a move it did not make would break the chain.
    if c.feedback and c.stabilizer.enabled and c.stabilizer.step_adjustment and scenario.planner is None:
        # The compensator's capture-point error reaches it once the
        # compensator exists (build_scenario).
        adjustment = builder.AddSystem(StepAdjustment(initial_plan, c.stabilizer.step_limits.limits()))
        builder.Connect(plans, adjustment.GetInputPort("step_plan"))
        builder.Connect(adjustment.GetOutputPort("step_plan"), generator.step_plan_input())
        systems["step_adjustment"] = adjustment
    else:
        builder.Connect(plans, generator.step_plan_input())
    return generator, systems


def _world_adder(scenario: Scenario, posture: InitialPosture):
    """The scenario's world objects as an ``add_world`` callable, or None."""
    if scenario.reaching is not None:
        return reaching.world_adder(scenario.reaching)
    chair = scenario.world.chair if scenario.world is not None else None
    if chair is None:
        return None
    x = hand_front_x(posture.hand_poses) + chair.gap_m
    X_WK = RigidTransform([x, chair.y_m, 0.0])
    return lambda plant: add_chair(plant, X_WK, ChairGeometry(mass_kg=chair.mass_kg), chair.friction)


def _add_chair_logs(builder: DiagramBuilder, robot: SimulatedRobot, sensors) -> dict:
    """Logs of the hands' push on the chair: the ground-truth contact force
    of each hand and both wrist F/T readings, at the monitor rate."""
    plant = robot.plant
    groups = {s: [plant.GetBodyByName(f"{s}_{b}", robot.model) for b in ("hand", "finger")] for s in "lr"}
    monitor = builder.AddSystem(ContactForceMonitor(plant, groups, plant.GetBodyByName(CHAIR_BODY)))
    builder.Connect(plant.get_contact_results_output_port(), monitor.GetInputPort("contact_results"))
    logs = {"chair_force": LogVectorOutput(monitor.get_output_port(), builder, MONITOR_PERIOD_S)}
    for s in "lr":
        logs[f"wrist_ft_{s}"] = LogVectorOutput(sensors.wrist_ft[s], builder, MONITOR_PERIOD_S)
    return logs


def _add_teleop(builder: DiagramBuilder, t, posture: InitialPosture):
    """The scripted twist profile feeding the teleoperated control point (Sec. 7.2)."""
    teleop = builder.AddSystem(TeleopHandCommand(
        posture.hand_poses, driven=t.driven, anchor=t.anchor, offset_m=t.offset_m,
        limits=TwistLimits(t.max_linear_m_s, t.max_angular_rad_s),
    ))
    profile = builder.AddSystem(TwistProfileSource(t.times_s, t.twists))
    builder.Connect(profile.get_output_port(), teleop.twist_input())
    return teleop


def _add_planner(builder: DiagramBuilder, scenario: Scenario, posture: InitialPosture, generator,
                 left, right, gait: GaitParams) -> TorsoTransitionPlanner:
    """The torso transition planner, with its nominal offsets read from the
    generator's standing reference: the torso over the feet, the followed
    hands at the nominal posture's mid-workspace pose (Sec. 6)."""
    p = scenario.planner
    start = generator.reference(generator.CreateDefaultContext()).sample(0.0)
    c, s_ = math.cos(start.yaw_T), math.sin(start.yaw_T)
    R_TW = np.array([[c, s_, 0.0], [-s_, c, 0.0], [0.0, 0.0, 1.0]])
    hands = [unpack_hand(posture.hand_poses, side) for side in p.follow]
    p_C = np.mean([pos for _, pos in hands], axis=0)
    r_TC = R_TW @ (p_C - np.asarray(start.p_WT))
    mid = 0.5 * (np.array([left.x, left.y, 0.0]) + np.array([right.x, right.y, 0.0]))
    c_MT = R_TW @ (np.asarray(start.p_WT) - mid)
    R_TH0 = np.array([R_TW @ R for R, _ in hands])
    speeds = (scenario.teleop.max_linear_m_s, scenario.teleop.max_angular_rad_s) if scenario.teleop else (0.5, 0.8)
    params = PlannerParams(
        r_TC=(float(r_TC[0]), float(r_TC[1])),
        c_MT=(float(c_MT[0]), float(c_MT[1])),
        limits=StepLimits(
            foot_y=0.5 * abs(left.y - right.y), stride_forward=p.stride_forward_m, stride_back=p.stride_back_m,
            side_out=p.side_out_m, side_in=p.side_in_m, turn=math.radians(p.turn_deg),
        ),
        arrival=Arrival(p.arrival_m, math.radians(p.arrival_deg)),
        predictor=PredictorParams(p.predictor, p.filter_s, p.accel_horizon_s, speeds),
        preview_steps=scenario.walking.preview_steps,
        start_lead_s=p.start_lead_s,
    )
    start_control = control_pose(np.array([R for R, _ in hands]), np.array([pos for _, pos in hands]), R_TH0)
    return builder.AddSystem(TorsoTransitionPlanner(left, right, gait, params, R_TH0, p.follow, start_control))


def set_initial_conditions(built: BuiltScenario, root_context) -> None:
    """The robot standing in its initial posture, with the scenario's mass
    error written into the simulated plant's parameters."""
    plant = built.robot.plant
    ctx = plant.GetMyMutableContextFromRoot(root_context)
    q = plant.GetPositions(ctx)  # keeps the world objects' default poses
    built.robot.index.write_positions(q, built.posture.X_WT, built.posture.joints)
    plant.SetPositions(ctx, q)
    apply_mass_error(plant, ctx, built.robot.model, built.scenario.model_error)
