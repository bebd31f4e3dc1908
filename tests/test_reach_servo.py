"""The visual servo's reach: its law in closed loop, the bound that keeps
the commanded hand inside the arm's reach, and the approach-grasp-lift
sequence of the servo system against a simulated stereo measurement (no
rendering: the markers are the commanded hand and a fixed target, seen from
a fixed head at the camera rate)."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from handwalk.kinematics.twist import TwistLimits
from handwalk.model import robot as robot_model
from handwalk.scenarios.posture import initial_posture
from handwalk.systems.hand_pose_vector import pack_pose, unpack_hand
from handwalk.systems.teleop import TeleopHandCommand
from handwalk.systems.visual_servo import APPROACH, CLOSING, DONE, LIFTING, ReachParams, VisualServoReach
from handwalk.vision.head_geometry import camera_poses_in_torso
from handwalk.kinematics.arm_reach import reach_bounded_velocity
from handwalk.vision.servo import servo_error_m, servo_velocity

SEMI = np.array([0.14, 0.18, 0.2])


def _random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _yaw(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rho(p_W, R_WT, p_WT, nominal):
    """The ellipsoid's normalized radius, written out independently of the
    code under test."""
    d = R_WT.T @ (p_W - p_WT) - nominal
    return math.sqrt(sum((d[i] / SEMI[i]) ** 2 for i in range(3)))


# ---------------------------------------------------------------------------
# The servo law in closed loop
# ---------------------------------------------------------------------------


def _servo_loop(rng, drift_velocity_W, drift_stop_s, duration_s=10.0, k=2.0, v_max=0.3, frame_s=1 / 15):
    """The hand command integrates the servo velocity at 1 kHz; the markers
    are measured at the camera rate, one frame old, in a randomly rotated
    camera, on a robot whose true position drifts from its believed one (the
    hand command lives in the believed world). Returns the true hand's final
    error from target + offset (m)."""
    R_WC = _random_rotation(rng)
    target = rng.uniform([0.8, -0.4, 0.6], [1.4, 0.4, 1.0])
    offset = rng.uniform(-0.08, 0.08, 3)
    cmd = rng.uniform([0.2, -0.3, 0.6], [0.4, 0.3, 0.9])
    drift = np.zeros(3)
    o_C = np.array([0.0, 0.0, 1.3])
    measured = None
    h = 1e-3
    for k_tick in range(int(duration_s / h)):
        t = k_tick * h
        if k_tick % round(frame_s / h) == 0:
            pending = measured  # the previous frame's measurement is what the servo now sees
            hand_true = cmd + drift
            camera_true = o_C + drift  # the head drifts with the body
            measured = (R_WC.T @ (hand_true - camera_true), R_WC.T @ (target - camera_true))
            if pending is None:
                pending = measured
            seen = pending
        v = servo_velocity(seen[0], seen[1], R_WC, offset, k, v_max)
        cmd = cmd + h * v
        if t < drift_stop_s:
            drift = drift + h * np.asarray(drift_velocity_W)
    return float(np.linalg.norm(cmd + drift - target - offset))


@pytest.mark.parametrize("seed", range(5))
def test_servo_reaches_the_grasp_point_whatever_the_camera_and_the_world_drift(seed):
    """The hand converges onto target + offset from the relative
    measurement alone: a believed world that drifts 8 cm from the true one
    (the feet slipping) while the hand moves does not bias the end point,
    because the drift moves the hand and the head together. At 0.3 m/s the
    hand crosses at most 1.2 m in 4 s; the remaining 6 s at k = 2/s shrink
    the error from v_max / k = 0.15 m by e^{-12}, far below a millimetre."""
    rng = np.random.default_rng(seed)
    drift_velocity = rng.normal(size=3)
    drift_velocity *= 0.04 / np.linalg.norm(drift_velocity)  # 4 cm/s for 2 s: 8 cm
    assert _servo_loop(rng, drift_velocity, drift_stop_s=2.0) < 1e-3


def test_servo_lags_a_steadily_drifting_world_by_speed_over_gain():
    """While the world drifts at a constant speed s, the type-1 loop trails
    by s / k (its steady-state ramp error), not by the accumulated drift
    (24 cm here); a steady error is the same however old its measurement,
    so the camera's latency does not add to it."""
    rng = np.random.default_rng(7)
    s, k = 0.02, 1.0
    error = _servo_loop(rng, np.array([s, 0.0, 0.0]), drift_stop_s=math.inf, duration_s=12.0, k=k)
    assert error == pytest.approx(s / k, rel=0.02)


# ---------------------------------------------------------------------------
# The reach bound
# ---------------------------------------------------------------------------


def _torso(rng):
    return _yaw(rng.uniform(-math.pi, math.pi)), rng.uniform([-1, -1, 0.6], [1, 1, 0.7]), rng.uniform(-0.3, 0.3, 3)


def test_reach_bound_leaves_a_hand_well_inside_alone():
    rng = np.random.default_rng(11)
    for _ in range(50):
        R_WT, p_WT, nominal = _torso(rng)
        u = rng.normal(size=3)
        u *= rng.uniform(0.0, 0.74) / np.linalg.norm(u)
        p_W = p_WT + R_WT @ (nominal + SEMI * u)
        v = rng.normal(size=3)
        np.testing.assert_array_equal(reach_bounded_velocity(v, p_W, R_WT, p_WT, nominal, SEMI), v)


def test_reach_bound_removes_only_the_outward_speed_at_and_beyond_the_edge():
    """On or outside the ellipsoid, the bounded velocity has no component
    along the outward normal (from a finite-difference gradient of ρ, computed
    apart from the code), and what was removed is along that normal only;
    inward velocities pass unchanged."""
    rng = np.random.default_rng(12)
    for _ in range(100):
        R_WT, p_WT, nominal = _torso(rng)
        u = rng.normal(size=3)
        u *= rng.uniform(1.0, 1.3) / np.linalg.norm(u)
        p_W = p_WT + R_WT @ (nominal + SEMI * u)
        grad = np.array([(_rho(p_W + e, R_WT, p_WT, nominal) - _rho(p_W - e, R_WT, p_WT, nominal)) / 2e-7
                         for e in np.eye(3) * 1e-7])
        n = grad / np.linalg.norm(grad)
        v = rng.normal(size=3)
        bounded = reach_bounded_velocity(v, p_W, R_WT, p_WT, nominal, SEMI)
        if v @ n <= 0.0:
            np.testing.assert_array_equal(bounded, v)
            continue
        assert bounded @ n == pytest.approx(0.0, abs=1e-6 * np.linalg.norm(v))
        removed = v - bounded
        assert np.linalg.norm(removed - (removed @ n) * n) < 1e-6 * np.linalg.norm(v)


@pytest.mark.parametrize("seed", range(3))
def test_a_hand_pushed_outward_never_leaves_the_reach(seed):
    """A constant command of 0.3 m/s toward a point far outside, integrated
    at 1 kHz for 3 s from inside the ellipsoid, slides along its edge: ρ
    stays below 1 plus one tick's travel over the smallest semi-axis."""
    rng = np.random.default_rng(20 + seed)
    R_WT, p_WT, nominal = _torso(rng)
    p_W = p_WT + R_WT @ nominal
    v = rng.normal(size=3)
    v *= 0.3 / np.linalg.norm(v)
    worst = 0.0
    for _ in range(3000):
        p_W = p_W + 1e-3 * reach_bounded_velocity(v, p_W, R_WT, p_WT, nominal, SEMI)
        worst = max(worst, _rho(p_W, R_WT, p_WT, nominal))
    assert 0.99 < worst <= 1.0 + 0.3e-3 / SEMI.min()


def test_reach_bound_rejects_bad_shapes():
    with pytest.raises(ValueError, match="semi_axes_m"):
        reach_bounded_velocity(np.ones(3), np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), [0.1, 0.0, 0.1])
    with pytest.raises(ValueError, match="inner"):
        reach_bounded_velocity(np.ones(3), np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), SEMI, inner=1.0)


# ---------------------------------------------------------------------------
# The servo system: approach, grasp, lift against a simulated stereo measurement
# ---------------------------------------------------------------------------

FRAME_S = 1.0 / 15.0
#: The simulated hand marker's place on the hand (m, hand frame).
P_H_MARKER = np.array([0.045, 0.0, -0.06])


class _SimulatedStereo(LeafSystem):
    """The stereo tracker's ``markers`` output for a fixed head: the
    commanded hand's marker and a fixed target marker, in the left camera
    frame, sampled every frame (1 ms after it, as the tracker), with their
    ages."""

    def __init__(self, X_WL: np.ndarray, p_W_target: np.ndarray, side: str):
        super().__init__()
        self._X_LW = np.linalg.inv(X_WL)
        self._target = p_W_target
        self._side = side
        self._hands = self.DeclareVectorInputPort("hand_command", 24)
        self._state = self.DeclareDiscreteState(np.r_[np.zeros(6), -1e9])
        self.DeclarePeriodicDiscreteUpdateEvent(FRAME_S, 1e-3, self._update)
        self.DeclareVectorOutputPort("markers", 8, self._markers, {self.xd_ticket(), self.time_ticket()})

    def _update(self, context, state):
        R, p = unpack_hand(self._hands.Eval(context), self._side)
        to_L = lambda q: self._X_LW[:3, :3] @ q + self._X_LW[:3, 3]
        state.get_mutable_vector().SetFromVector(np.r_[to_L(p + R @ P_H_MARKER), to_L(self._target),
                                                       context.get_time()])

    def _markers(self, context, output: BasicVector):
        x = context.get_discrete_state_vector().get_value()
        age = context.get_time() - x[6] if x[6] > -1e8 else math.inf
        output.SetFromVector(np.r_[x[:6], age, age])


def _reach(grasp_offset_W, target_W, duration_s, semi=(0.14, 0.18, 0.2)):
    posture = initial_posture()
    joints = posture.joints.copy()
    joints[robot_model.NECK] = (-0.3, 0.6)
    X_TL, _ = camera_poses_in_torso(joints)
    X_WT = posture.X_WT.GetAsMatrix4()
    R_WH0, p_WH0 = unpack_hand(posture.hand_poses, "r")
    nominal = posture.X_WT.inverse() @ p_WH0
    params = ReachParams(
        side="r", gain_per_s=1.5, max_speed_m_s=0.12, final_speed_m_s=0.04,
        grasp_offset_W=tuple(grasp_offset_W), pre_grasp_offset_W=tuple(grasp_offset_W + 0.06 * R_WH0[:, 2]),
        grasp_radius_m=0.01, grasp_frames=4, close_s=0.2, lift_height_m=0.05, lift_speed_m_s=0.05,
        reach_centre_T=tuple(nominal), reach_semi_axes_m=semi,
    )
    builder = DiagramBuilder()
    teleop = builder.AddSystem(TeleopHandCommand(posture.hand_poses, driven=("r",), anchor="r",
                                                 limits=TwistLimits(0.15, 0.5)))
    servo = builder.AddSystem(VisualServoReach(params))
    stereo = builder.AddSystem(_SimulatedStereo(X_WT @ X_TL, np.asarray(target_W), "r"))
    torso = builder.AddSystem(ConstantVectorSource(pack_pose(posture.X_WT.rotation().matrix(),
                                                             posture.X_WT.translation())))
    encoders = builder.AddSystem(ConstantVectorSource(joints))
    builder.Connect(stereo.GetOutputPort("markers"), servo.GetInputPort("markers"))
    builder.Connect(torso.get_output_port(), servo.GetInputPort("torso_pose"))
    builder.Connect(encoders.get_output_port(), servo.GetInputPort("joint_positions"))
    builder.Connect(teleop.GetOutputPort("desired_hand_poses"), servo.GetInputPort("hand_command"))
    builder.Connect(teleop.GetOutputPort("desired_hand_poses"), stereo.GetInputPort("hand_command"))
    builder.Connect(servo.GetOutputPort("twist_W"), teleop.twist_input())
    diagram = builder.Build()
    sim = Simulator(diagram)
    hand_z, rho, phases, grasp_hand = [], [], [], None
    t = 0.0
    while t < duration_s - 1e-9:
        t = min(t + 0.05, duration_s)
        sim.AdvanceTo(t)
        ctx = sim.get_context()
        _, p = unpack_hand(teleop.GetOutputPort("desired_hand_poses").Eval(teleop.GetMyContextFromRoot(ctx)), "r")
        phase = int(servo.GetOutputPort("phase").Eval(servo.GetMyContextFromRoot(ctx))[0])
        if phase >= CLOSING and grasp_hand is None:
            grasp_hand = p + R_WH0 @ P_H_MARKER
        phases.append(phase)
        hand_z.append(p[2])
        rho.append(_rho_general(p, posture.X_WT.rotation().matrix(), posture.X_WT.translation(), nominal, semi))
    grasp_time = servo.GetOutputPort("grasp_time_s").Eval(servo.GetMyContextFromRoot(sim.get_context()))[0]
    return phases, np.array(hand_z), np.array(rho), grasp_hand, grasp_time


def _rho_general(p_W, R_WT, p_WT, nominal, semi):
    d = R_WT.T @ (p_W - p_WT) - nominal
    return float(np.linalg.norm(d / np.asarray(semi)))


@pytest.mark.parametrize("target_in_reach", [(0.10, 0.0, 0.03), (0.06, -0.08, 0.0), (0.02, 0.06, 0.06)])
def test_servo_system_approaches_grasps_and_lifts_a_target_in_reach(target_in_reach):
    """With the body standing, a target whose grasp position is inside the
    reach is approached through the pre-grasp point, grasped after four
    consecutive frames within 1 cm (the hand then within that radius of its
    grasp position), and lifted by the lift height."""
    posture = initial_posture()
    R_WH0, p_WH0 = unpack_hand(posture.hand_poses, "r")
    grasp_offset = np.array([-0.08, 0.0, -0.03])
    hand_marker_goal = p_WH0 + R_WH0 @ P_H_MARKER + np.asarray(target_in_reach)
    target = hand_marker_goal - grasp_offset
    phases, hand_z, rho, grasp_hand, grasp_time = _reach(grasp_offset, target, duration_s=6.0)
    assert phases[0] == APPROACH and phases[-1] == DONE
    assert LIFTING in phases
    assert np.isfinite(grasp_time) and grasp_time > 4 * FRAME_S
    assert np.linalg.norm(grasp_hand - hand_marker_goal) < 0.01
    assert hand_z[-1] - (grasp_hand[2] - (R_WH0 @ P_H_MARKER)[2]) == pytest.approx(0.05, abs=2e-3)
    assert rho.max() <= 1.0 + 1e-3


def test_servo_system_stops_at_the_reach_bound_and_does_not_grasp_beyond_it():
    """A target 40 cm beyond the hand, with the body standing (nothing
    walks it closer): the hand command slides to the bound's edge and stays
    there, and no grasp is triggered."""
    posture = initial_posture()
    R_WH0, p_WH0 = unpack_hand(posture.hand_poses, "r")
    grasp_offset = np.array([-0.08, 0.0, -0.03])
    target = p_WH0 + R_WH0 @ P_H_MARKER + np.array([0.4, 0.0, 0.0]) - grasp_offset
    phases, _, rho, grasp_hand, grasp_time = _reach(grasp_offset, target, duration_s=4.0)
    assert max(phases) == APPROACH and grasp_hand is None and math.isnan(grasp_time)
    assert 0.98 < rho[-1] <= 1.0 + 1e-3


def test_camera_views_show_only_the_phases_the_run_reached():
    from handwalk.scenarios.reaching_views import view_times

    t = np.arange(0.0, 10.0, 0.001)
    reached = np.where(t < 4.0, APPROACH, np.where(t < 6.0, 1, np.where(t < 6.5, CLOSING, LIFTING)))
    labels = dict(view_times(t, reached, 10.0))
    assert labels["final approach"] == pytest.approx(4.0) and labels["grasp"] == pytest.approx(6.0)
    assert labels["approach"] == pytest.approx(2.0) and labels["end"] == 10.0
    never = dict(view_times(t, np.zeros_like(t), 10.0))
    assert "grasp" not in never and "final approach" not in never and never["approach"] == 5.0
