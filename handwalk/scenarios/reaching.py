"""The reaching experiment's systems (paper Sec. 7.4): head cameras, the
stereo marker tracker, the visual servo that drives the hand, head
pointing, and the grasp; and its ``task`` metrics.

The hand command source is the teleop source (the hand pose integrated
from a twist), its twist coming from the visual servo instead of an
operator, so the hand leads toward the target and the torso transition
planner walks the body after it.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from handwalk.kinematics.arm_reach import REACH_CENTRE_OFFSET_M, REACH_SEMI_AXES_M
from handwalk.kinematics.twist import TwistLimits
from handwalk.model import robot as robot_model
from handwalk.model import spec
from handwalk.model.plant import SimulatedRobot
from handwalk.scenarios.reaching_world import (
    MARKER_RGB,
    TableAndTarget,
    add_hand_marker,
    add_table_and_target,
    target_marker_offset,
)
from handwalk.systems.cameras import add_head_cameras
from handwalk.systems.grasp import GraspSpring
from handwalk.systems.hand_pose_vector import unpack_hand
from handwalk.systems.head_pointing import NeckCommand, NeckPointing
from handwalk.systems.stereo_tracker import StereoMarkerTracker
from handwalk.systems.teleop import TeleopHandCommand
from handwalk.systems.visual_servo import ReachParams, VisualServoReach
from handwalk.vision.head_geometry import P_HM

OBJECT_BODY = "target_object"
#: The gap between the hand's front face and the object's near face at the
#: grasp (m): the visual error that triggers the grasp stays below it, so
#: the hand does not push the object over before it holds it.
GRASP_CLEARANCE_M = 0.015
#: The markers and the reach phase are logged at every control tick (s).
MARKER_LOG_PERIOD_S = 1e-3


def table_and_target(cfg) -> TableAndTarget:
    return TableAndTarget(
        p_W_table_top=tuple(cfg.table_top_m), table_size_m=tuple(cfg.table_size_m),
        p_W_object=tuple(cfg.object_xy_m), object_edge_m=cfg.object_edge_m, object_mass_kg=cfg.object_mass_kg,
        object_height_m=cfg.object_height_m,
    )


def world_adder(cfg, model_name: str = "h7"):
    """The table, the object and the hand marker, as an ``add_world`` callable."""
    world = table_and_target(cfg)

    def add(plant):
        add_hand_marker(plant, plant.GetModelInstanceByName(model_name), cfg.side)
        add_table_and_target(plant, world)

    return add


def grasp_offsets_W(cfg, R_WH: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the hand marker must sit relative to the target marker (m,
    world) for the grasp, and at the pre-grasp point, for the hand held at
    orientation R_WH.

    At the grasp the object's centre lies on the hand's pointing axis (−z of
    the hand link H, through the middle of its front face), its near face
    ``GRASP_CLEARANCE_M`` ahead of the hand's front face; the open finger
    passes beside it. The pre-grasp point is ``cfg.pre_grasp_m`` back along
    that axis, so that the final approach is a straight push along it.
    """
    world = table_and_target(cfg)
    link = spec.LINK_BY_NAME[f"{cfg.side}_hand"]
    hand_front_z = link.p_LS[2] - 0.5 * link.shape.size[2]  # the front face's z in H (negative)
    p_H_object = np.array([0.0, 0.0, hand_front_z - GRASP_CLEARANCE_M - 0.5 * world.object_edge_m])
    p_W_object = np.array([*world.p_W_object, world.p_W_table_top[2] + 0.5 * world.object_height_m])
    p_W_hand = p_W_object - R_WH @ p_H_object
    p_W_hand_marker = p_W_hand + R_WH @ P_HM
    p_W_target_marker = p_W_object + target_marker_offset(world)  # the object stands unrotated
    grasp = p_W_hand_marker - p_W_target_marker
    return grasp, grasp + cfg.pre_grasp_m * R_WH[:, 2]


@dataclasses.dataclass
class ReachingSystems:
    hand_source: object
    desired_state: object  # the compensator's desired state with the neck aimed
    systems: dict
    logs: dict


def set_start_joints(cfg, joints: np.ndarray) -> None:
    """Writes into ``joints`` (30, actuator order) the reach's start: the
    neck aimed at the table, and the reaching hand's gripper open (its upper
    limit), so the finger passes beside the object on the final approach.
    The compensator holds both where they start."""
    joints[robot_model.NECK] = cfg.neck_start_rad
    joints[robot_model.GRIPPER[cfg.side]] = spec.JOINT_BY_NAME[f"{cfg.side}_gripper"].upper


def add_reaching_hand_source(builder: DiagramBuilder, cfg, start_hand_poses: np.ndarray) -> TeleopHandCommand:
    """The hand command source: the teleop source with its control point at
    the reaching hand; :func:`add_reaching` feeds its twist. Both hands move
    with it, so the other hand is carried along as the body walks."""
    return builder.AddSystem(TeleopHandCommand(
        start_hand_poses, driven=("l", "r"), anchor=cfg.side, limits=TwistLimits(cfg.max_speed_m_s, 0.5),
    ))


def add_reaching(builder: DiagramBuilder, cfg, robot: SimulatedRobot, sensors, estimator, compensator,
                 teleop: TeleopHandCommand, start_hand_poses: np.ndarray,
                 X_WT_start: RigidTransform) -> ReachingSystems:
    """Wires cameras, tracker, servo (into ``teleop``), head pointing and
    grasp. ``X_WT_start``: the torso's start pose, which with the start hand
    poses gives the nominal hand point, about which the reach bound is set."""
    plant = robot.plant
    side = cfg.side
    R_WH0, p_WH0 = unpack_hand(start_hand_poses, side)
    p_TH_centre = X_WT_start.inverse() @ p_WH0 + REACH_CENTRE_OFFSET_M
    cams = add_head_cameras(builder, robot, cfg.camera_width, cfg.camera_height,
                            math.radians(cfg.fov_y_deg), cfg.camera_rate_hz)
    tracker = builder.AddSystem(StereoMarkerTracker(cams.camera, cams.period_s, side, MARKER_RGB))
    tracker.set_name("stereo_tracker")
    builder.Connect(cams.left_image, tracker.left_image_input())
    builder.Connect(cams.right_image, tracker.right_image_input())
    builder.Connect(sensors.joint_positions, tracker.joint_positions_input())
    grasp_W, pre_grasp_W = grasp_offsets_W(cfg, R_WH0)
    servo = builder.AddSystem(VisualServoReach(ReachParams(
        side=side, gain_per_s=cfg.gain_per_s, max_speed_m_s=cfg.max_speed_m_s,
        final_speed_m_s=cfg.final_speed_m_s, grasp_offset_W=tuple(grasp_W), pre_grasp_offset_W=tuple(pre_grasp_W),
        grasp_radius_m=cfg.grasp_radius_m, grasp_frames=cfg.grasp_frames, lift_height_m=cfg.lift_height_m,
        reach_centre_T=tuple(p_TH_centre), reach_semi_axes_m=REACH_SEMI_AXES_M,
    )))
    servo.set_name("visual_servo")
    builder.Connect(tracker.GetOutputPort("markers"), servo.GetInputPort("markers"))
    builder.Connect(estimator.GetOutputPort("torso_pose"), servo.GetInputPort("torso_pose"))
    builder.Connect(sensors.joint_positions, servo.GetInputPort("joint_positions"))
    builder.Connect(teleop.GetOutputPort("desired_hand_poses"), servo.GetInputPort("hand_command"))
    builder.Connect(servo.GetOutputPort("twist_W"), teleop.twist_input())
    pointing = builder.AddSystem(NeckPointing(cfg.neck_start_rad, side=side))
    pointing.set_name("neck_pointing")
    builder.Connect(sensors.joint_positions, pointing.GetInputPort("joint_positions"))
    builder.Connect(tracker.GetOutputPort("markers"), pointing.GetInputPort("markers"))
    builder.Connect(tracker.GetOutputPort("markers_in_torso"), pointing.GetInputPort("markers_in_torso"))
    neck = builder.AddSystem(NeckCommand())
    neck.set_name("neck_command")
    builder.Connect(compensator.GetOutputPort("desired_state"), neck.GetInputPort("desired_state"))
    builder.Connect(pointing.GetOutputPort("neck"), neck.GetInputPort("neck"))
    hand = plant.GetBodyByName(f"{side}_hand", robot.model)
    obj = plant.GetBodyByName(OBJECT_BODY, plant.GetModelInstanceByName(OBJECT_BODY))
    grasp = builder.AddSystem(GraspSpring(plant, hand, obj))
    grasp.set_name("grasp")
    builder.Connect(servo.GetOutputPort("grasp"), grasp.GetInputPort("grasp"))
    builder.Connect(plant.get_body_poses_output_port(), grasp.GetInputPort("body_poses"))
    builder.Connect(plant.get_body_spatial_velocities_output_port(), grasp.GetInputPort("body_spatial_velocities"))
    logs = {
        "markers": LogVectorOutput(tracker.GetOutputPort("markers"), builder, MARKER_LOG_PERIOD_S),
        "reach_phase": LogVectorOutput(servo.GetOutputPort("phase"), builder, MARKER_LOG_PERIOD_S),
    }
    return ReachingSystems(
        hand_source=teleop,
        desired_state=neck.GetOutputPort("desired_state"),
        systems={"stereo_tracker": tracker, "visual_servo": servo, "neck_pointing": pointing, "grasp": grasp,
                 "head_cameras": cams},
        logs=logs,
    )


def reaching_task_metrics(scenario, built, context, series: dict) -> dict:
    """The ``task`` block of a reaching run, from ground truth: whether the
    object was lifted, when it was grasped, the triangulation error of both
    markers at every processed frame, the hand's distance from its grasp
    position at the grasp, and what a camera frame costs."""
    cfg = scenario.reaching
    plant = built.robot.plant
    servo = built.systems["visual_servo"]
    sctx = servo.GetMyContextFromRoot(context)
    grasp_time = float(servo.GetOutputPort("grasp_time_s").Eval(sctx)[0])
    world = table_and_target(cfg)
    obj = plant.GetBodyByName(OBJECT_BODY, plant.GetModelInstanceByName(OBJECT_BODY))
    pctx = plant.GetMyContextFromRoot(context)
    lift = plant.EvalBodyPoseInWorld(pctx, obj).translation()[2] - (world.p_W_table_top[2] + 0.5 * world.object_height_m)
    out = {
        "grasped": bool(lift >= 0.05),
        "object_lift_m": round(float(lift), 4),
        "grasp_time_s": round(grasp_time, 3) if math.isfinite(grasp_time) else None,
    }
    out.update(_triangulation_errors(built, context, world, cfg.side))
    if math.isfinite(grasp_time):
        out["hand_target_error_mm"] = _hand_target_error_mm(built, context, cfg, world, grasp_time)
    drift = series["p_WT_est"][-1, :2] - series["p_WT"][-1, :2]
    out["dead_reckoning_drift_mm"] = round(1e3 * float(np.linalg.norm(drift)), 1)
    tracker = built.systems["stereo_tracker"]
    out["camera_frames"] = int(tracker.GetOutputPort("counts").Eval(tracker.GetMyContextFromRoot(context))[0])
    out["camera_frame_ms"] = _camera_frame_ms(built, context)
    return {k: v for k, v in out.items() if v is not None}


def markers_in_left_camera(plant, plant_context, model, side: str, world: TableAndTarget) -> dict:
    """The hand's and the target's marker positions p_LM (m) in the left
    camera's frame L, ground truth from the plant's kinematics in
    ``plant_context``: {"hand": p_LM, "target": p_LM}."""
    X_LW = plant.GetFrameByName("left_camera", model).CalcPoseInWorld(plant_context).inverse()
    hand = plant.GetBodyByName(f"{side}_hand", model)
    obj = plant.GetBodyByName(OBJECT_BODY, plant.GetModelInstanceByName(OBJECT_BODY))
    return {name: X_LW @ (plant.EvalBodyPoseInWorld(plant_context, body) @ p_BM)
            for name, body, p_BM in (("hand", hand, P_HM), ("target", obj, target_marker_offset(world)))}


def _triangulation_errors(built, context, world: TableAndTarget, side: str) -> dict:
    """RMS and max of |estimate − truth| (mm) of each marker over the frames
    in which it was seen, the truth from Drake's kinematics of the logged
    plant state at the frame's time."""
    plant = built.robot.plant
    state_log = built.logs["state"].FindLog(context)
    marker_log = built.logs["markers"].FindLog(context)
    t_state, x = state_log.sample_times(), state_log.data().T
    t_m, m = marker_log.sample_times(), marker_log.data().T
    scratch = plant.CreateDefaultContext()
    scratch.SetTimeStateAndParametersFrom(plant.GetMyContextFromRoot(context))
    errors = {"hand": [], "target": []}
    counted = {"hand": set(), "target": set()}  # the frames' time stamps (µs)
    nq = plant.num_positions()
    # Both markers of a frame are placed from one log sample: its kinematics
    # once, for the sample last placed.
    placed_at, placed = None, None
    for k in range(len(t_m)):
        for name, age_col, cols in (("hand", 6, slice(0, 3)), ("target", 7, slice(3, 6))):
            age = m[k, age_col]
            # Each frame once, at the first log sample after it: its age is
            # under a log period, or a period exactly when the frame fell on
            # a sample (a log sample sees the state before that instant's
            # discrete update).
            if not (math.isfinite(age) and age <= MARKER_LOG_PERIOD_S + 1e-9):
                continue
            t_frame = t_m[k] - age
            stamp = round(t_frame * 1e6)
            if stamp in counted[name]:
                continue
            counted[name].add(stamp)
            i = int(np.argmin(np.abs(t_state - t_frame)))
            if i != placed_at:
                plant.SetPositions(scratch, x[i, :nq])
                placed_at, placed = i, markers_in_left_camera(plant, scratch, built.robot.model, side, world)
            errors[name].append(np.linalg.norm(m[k, cols] - placed[name]))
    out = {}
    for name, e in errors.items():
        if e:
            e = np.asarray(e) * 1e3
            out[name] = {"rms": round(float(np.sqrt(np.mean(e**2))), 2), "max": round(float(e.max()), 2),
                         "frames": len(e)}
    return {"triangulation_error_mm": out} if out else {}


def _hand_target_error_mm(built, context, cfg, world: TableAndTarget, t: float) -> float:
    """How far (mm) the true hand marker is from its grasp position relative
    to the true target marker at time ``t`` (the grasp): the error the
    servo drove below its grasp radius, measured from ground truth."""
    plant = built.robot.plant
    t_state, x = (lambda log: (log.sample_times(), log.data().T))(built.logs["state"].FindLog(context))
    scratch = plant.CreateDefaultContext()
    plant.SetPositions(scratch, x[int(np.argmin(np.abs(t_state - t))), :plant.num_positions()])
    hand = plant.GetBodyByName(f"{cfg.side}_hand", built.robot.model)
    obj = plant.GetBodyByName(OBJECT_BODY, plant.GetModelInstanceByName(OBJECT_BODY))
    p_WH = plant.EvalBodyPoseInWorld(scratch, hand) @ P_HM
    p_WT = plant.EvalBodyPoseInWorld(scratch, obj) @ target_marker_offset(world)
    grasp_W, _ = grasp_offsets_W(cfg, unpack_hand(built.posture.hand_poses, cfg.side)[0])
    return round(1e3 * float(np.linalg.norm(p_WH - p_WT - grasp_W)), 2)


def _camera_frame_ms(built, context, frames: int = 5) -> float:
    """The median wall time (ms) of one camera frame: rendering both images
    of the final state and the tracker's perception of them, re-run
    ``frames`` times (the plant's state nudged by 1e-9 each time, so that
    the renderer's cache is not served)."""
    diagram, plant = built.diagram, built.robot.plant
    tracker = built.systems["stereo_tracker"]
    cameras = [diagram.GetSubsystemByName(name) for name in ("left_camera", "right_camera")]
    scratch = context.Clone()
    pctx = plant.GetMyMutableContextFromRoot(scratch)
    q = plant.GetPositions(pctx)
    joints = tracker.joint_positions_input().Eval(tracker.GetMyContextFromRoot(scratch))
    times = []
    for k in range(frames):
        plant.SetPositions(pctx, q + 1e-9 * (k + 1))
        start = time.perf_counter()
        images = [np.asarray(c.color_image_output_port().Eval(c.GetMyContextFromRoot(scratch)).data)
                  for c in cameras]
        tracker.perceive(images[0], images[1], joints)
        times.append(time.perf_counter() - start)
    return round(1e3 * float(np.median(times)), 2)
