"""Force guidance: the admittance law, the wrench transform, the tare, and
the LeafSystem's handling of bad readings."""

import math

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.systems.analysis import Simulator

from handwalk.constants import CONTROL_PERIOD_S, GRAVITY
from handwalk.kinematics.rotations import rot_z
from handwalk.systems.force_guidance import P_HS, R_HS, ForceGuidance
from handwalk.systems.hand_pose_vector import HAND_SLOT, pack_hands
from handwalk.walking.force_guidance import AdmittanceParams, admittance_twist, wrench_at_hand_in_world

PARAMS = AdmittanceParams(
    damping_n_s_m=25.0, damping_nm_s_rad=2.0, force_deadband_n=1.5, torque_deadband_nm=0.2,
    max_speed_m_s=0.3, max_rate_rad_s=0.5,
)


def _random_rotations(rng, n):
    return [RotationMatrix(RollPitchYaw(rng.uniform(-math.pi, math.pi, 3))).matrix() for _ in range(n)]


def test_known_force_gives_the_stated_velocity_inside_the_limits():
    """v = f (|f| − δ) / (|f| B_t) for forces between the deadband and the
    saturation, in every direction; ω likewise for torques."""
    rng = np.random.default_rng(12)
    for _ in range(200):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        magnitude = rng.uniform(PARAMS.force_deadband_n + 0.1, PARAMS.force_deadband_n + 0.29 * PARAMS.damping_n_s_m)
        w = rng.normal(size=3)
        w /= np.linalg.norm(w)
        tmag = rng.uniform(PARAMS.torque_deadband_nm + 0.01, PARAMS.torque_deadband_nm + 0.49 * PARAMS.damping_nm_s_rad)
        tare = rng.normal(scale=5.0, size=6)
        wrench = tare + np.concatenate([tmag * w, magnitude * u])
        twist = admittance_twist(wrench, tare, PARAMS)
        speed = (magnitude - PARAMS.force_deadband_n) / PARAMS.damping_n_s_m
        rate = (tmag - PARAMS.torque_deadband_nm) / PARAMS.damping_nm_s_rad
        np.testing.assert_allclose(twist[3:], speed * u, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(twist[:3], rate * w, rtol=1e-9, atol=1e-12)


def test_deadband_gives_zero_and_saturation_bounds_the_speed():
    rng = np.random.default_rng(3)
    u = rng.normal(size=(100, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    small = np.concatenate([0.99 * PARAMS.torque_deadband_nm * u, 0.99 * PARAMS.force_deadband_n * u], axis=1)
    np.testing.assert_array_equal(admittance_twist(small, np.zeros(6), PARAMS), 0.0)
    big = np.concatenate([50.0 * u, 500.0 * u], axis=1)
    twist = admittance_twist(big, np.zeros(6), PARAMS)
    np.testing.assert_allclose(np.linalg.norm(twist[:, 3:], axis=1), PARAMS.max_speed_m_s, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(twist[:, :3], axis=1), PARAMS.max_rate_rad_s, rtol=1e-12)
    # Still along the force.
    np.testing.assert_allclose(twist[:, 3:] / PARAMS.max_speed_m_s, u, atol=1e-12)
    # Continuous at the deadband's edge, and zero wrench gives zero.
    np.testing.assert_array_equal(admittance_twist(np.zeros(6), np.zeros(6), PARAMS), 0.0)


def test_axis_mask_removes_the_disallowed_motion():
    planar = AdmittanceParams(translation_axes=(1, 1, 0), rotation_axes=(0, 0, 1), force_deadband_n=0.0,
                              torque_deadband_nm=0.0)
    twist = admittance_twist(np.array([1.0, 1.0, 0.5, 3.0, -6.0, 9.0]), np.zeros(6), planar)
    np.testing.assert_allclose(twist, [0, 0, 0.5 / planar.damping_nm_s_rad, 3.0 / planar.damping_n_s_m,
                                       -6.0 / planar.damping_n_s_m, 0.0], atol=1e-15)


def test_non_finite_wrench_raises_and_bad_params_are_named():
    with pytest.raises(ValueError, match="not finite"):
        admittance_twist(np.array([0, 0, 0, np.nan, 0, 0]), np.zeros(6), PARAMS)
    with pytest.raises(ValueError, match="damping_n_s_m"):
        AdmittanceParams(damping_n_s_m=0.0)
    with pytest.raises(ValueError, match="force_deadband_n"):
        AdmittanceParams(force_deadband_n=-1.0)
    with pytest.raises(ValueError, match="rotation_axes"):
        AdmittanceParams(rotation_axes=(0, 0, 2))


def test_wrench_transform_matches_drake_spatial_force_shift():
    """Against Drake's SpatialForce: re-express S -> W, shift So -> Ho."""
    rng = np.random.default_rng(7)
    R_HS_ = RotationMatrix(RollPitchYaw(0.3, -0.2, 1.1))
    p_HS_ = np.array([0.01, -0.02, 0.09])
    for R_WH in _random_rotations(rng, 20):
        wrench_S = rng.normal(scale=10.0, size=6)
        F_S = SpatialForce(tau=wrench_S[:3], f=wrench_S[3:])
        R_WS = RotationMatrix(R_WH) @ R_HS_
        F_W_So = F_S.Rotate(R_WS)
        # Shift from So to Ho: the offset from So to Ho in world.
        p_SoHo_W = -(RotationMatrix(R_WH) @ p_HS_)
        F_W_Ho = F_W_So.Shift(p_SoHo_W)
        got = wrench_at_hand_in_world(wrench_S, R_WH, R_HS_.matrix(), p_HS_)
        np.testing.assert_allclose(got, F_W_Ho.get_coeffs(), rtol=1e-12, atol=1e-12)


def _hand_weight_reading(R_WH: np.ndarray, mass: float, p_SC: np.ndarray) -> np.ndarray:
    """What the wrist sensor of a still hand reads: the weight m g of the
    outboard body, centre of mass at p_SC (in S), about So, in S."""
    R_SW = (R_WH @ R_HS).T
    f_S = R_SW @ np.array([0.0, 0.0, -mass * GRAVITY])
    return np.concatenate([np.cross(p_SC, f_S), f_S])


def _system_rig(side="r", params=PARAMS):
    """The system alone in a Simulator, its inputs fixed per call of _step."""
    system = ForceGuidance(side, params, tare_start_s=0.005, tare_duration_s=0.02)
    simulator = Simulator(system)
    return system, simulator


def _step(system, simulator, reading, hands, ticks):
    """``ticks`` 1 ms updates with the given inputs; the outputs then show
    the last update's result."""
    context = simulator.get_mutable_context()
    system.GetInputPort("wrist_ft").FixValue(context, reading)
    system.GetInputPort("desired_hand_poses").FixValue(context, hands)
    # Just past each tick, so the update at the last tick has happened.
    simulator.AdvanceTo(context.get_time() + ticks * CONTROL_PERIOD_S)


def test_tare_removes_the_still_hands_own_weight_for_any_orientation():
    """A still hand reading its own weight (and a sensor bias) commands no
    motion once tared; then a known push at the TCP gives the stated
    velocity in world."""
    rng = np.random.default_rng(5)
    for R_WH in _random_rotations(rng, 8):
        system, simulator = _system_rig()
        context = simulator.get_context()
        hands = pack_hands(np.eye(3), [0.3, 0.2, 0.9], R_WH, [0.3, -0.2, 0.9])
        bias = rng.normal(scale=[0.05] * 3 + [1.0] * 3)
        weight = _hand_weight_reading(R_WH, 0.6, np.array([0.0, 0.0, -0.06 - 0.09 + 0.01])) + bias
        _step(system, simulator, weight, hands, 60)
        assert system.tare(context) is not None
        np.testing.assert_array_equal(system.GetOutputPort("twist_W").Eval(context), 0.0)
        # A push f_W at the TCP adds R_SW f and the moment p_SoHo × f about So.
        f_W = np.array([6.0, -3.0, 0.0])
        R_SW = (R_WH @ R_HS).T
        f_S = R_SW @ f_W
        tau_S = np.cross(-P_HS, f_S)
        # 2 s of push: the 0.1 s low-pass filter settles to e^-20.
        _step(system, simulator, weight + np.concatenate([tau_S, f_S]), hands, 2000)
        twist = system.GetOutputPort("twist_W").Eval(context)
        norm = np.linalg.norm(f_W)
        expected_v = f_W * (norm - PARAMS.force_deadband_n) / (norm * PARAMS.damping_n_s_m)
        np.testing.assert_allclose(twist[3:], expected_v, atol=1e-9)
        np.testing.assert_allclose(twist[:3], 0.0, atol=1e-9)
        np.testing.assert_allclose(system.GetOutputPort("wrench_W").Eval(context)[3:], f_W, atol=1e-9)


def test_low_pass_step_response():
    """The filter's step response is 1 − (1 + dt/τ)^(−k) after k steps,
    within O(dt/τ) of 1 − e^{−t/τ}."""
    from handwalk.walking.force_guidance import low_pass

    y = np.zeros(6)
    x = np.arange(1.0, 7.0)
    for k in range(1, 301):
        y = low_pass(y, x, 1e-3, 0.1)
    np.testing.assert_allclose(y, x * (1.0 - (1.0 + 0.01) ** -300), rtol=1e-12)
    assert abs(y[0] - (1.0 - math.exp(-3.0))) < 0.01 * 3.0 * math.exp(-3.0) + 1e-3


def test_untared_hand_weight_would_move_the_hand():
    """The tare is what stops the weight from commanding a descent: the same
    reading before the tare window and the zero twist are not an accident."""
    R_WH = np.eye(3)
    reading = _hand_weight_reading(R_WH, 0.6, np.array([0.0, 0.0, -0.14]))
    twist = admittance_twist(wrench_at_hand_in_world(reading, R_WH, R_HS, P_HS), np.zeros(6), PARAMS)
    assert twist[5] < -0.1  # 5.9 N of weight would drive the hand down


def test_non_finite_reading_is_rejected_counted_and_the_last_twist_held():
    system, simulator = _system_rig()
    context = simulator.get_context()
    hands = pack_hands(np.eye(3), [0.3, 0.2, 0.9], np.eye(3), [0.3, -0.2, 0.9])
    _step(system, simulator, np.zeros(6), hands, 30)
    push = np.array([0.0, 0.0, 0.0, 10.0, 0.0, 0.0])
    _step(system, simulator, push, hands, 500)
    held = system.GetOutputPort("twist_W").Eval(context).copy()
    assert held[3] > 0.0
    bad = push.copy()
    bad[4] = np.nan
    _step(system, simulator, bad, hands, 3)
    np.testing.assert_array_equal(system.GetOutputPort("twist_W").Eval(context), held)
    assert system.GetOutputPort("rejected").Eval(context)[0] == 3
    bad_hands = hands.copy()
    bad_hands[HAND_SLOT["r"].start] = np.inf
    _step(system, simulator, push, bad_hands, 2)
    assert system.GetOutputPort("rejected").Eval(context)[0] == 5
    # A NaN in the *other* hand's pose is no concern of this hand's guidance.
    other = hands.copy()
    other[HAND_SLOT["l"].start + 9] = np.nan
    _step(system, simulator, push, other, 1)
    assert system.GetOutputPort("rejected").Eval(context)[0] == 5


def test_bad_construction_is_named():
    with pytest.raises(ValueError, match="side"):
        ForceGuidance("x", PARAMS)
    with pytest.raises(ValueError, match="tare_start_s"):
        ForceGuidance("r", PARAMS, tare_start_s=0.0)


def test_compensator_can_hold_the_hands_in_the_torso_frame():
    """The A/B option of the guided walk: with hands_in_torso the arm command
    stays at the initial arm joints whatever the hand command and the torso
    estimate do (the hand rides on the torso); without it the hand goes to
    the command in world from the estimated torso pose."""
    from handwalk.kinematics.chain import arm_chain
    from handwalk.model import robot as robot_model
    from handwalk.systems.compensator import CompensatorSettings
    from handwalk.systems.hand_pose_vector import pack_pose
    from tests.test_compensator import Rig

    for in_torso in (True, False):
        rig = Rig(CompensatorSettings(hands_in_torso=in_torso))
        X = rig.posture.X_WT
        shifted = X.translation() + [0.0, 0.03, 0.0]
        rig.fix("torso_pose", pack_pose(X.rotation().matrix(), shifted))
        hands = rig.hands.copy()
        hands[HAND_SLOT["r"].start + 9] += 0.05
        rig.fix("desired_hand_poses", hands)
        rig.advance(0.05)
        q_arm = rig.command()[robot_model.ARM["r"]]
        if in_torso:
            np.testing.assert_allclose(q_arm, rig.posture.joints[robot_model.ARM["r"]], atol=1e-12)
        else:
            R_TH, p_TH = arm_chain("r").forward(q_arm)
            np.testing.assert_allclose(X.rotation().matrix() @ p_TH + shifted, hands[HAND_SLOT["r"]][9:12], atol=1e-5)


# -- the simulated person ------------------------------------------------------


def test_person_path_has_its_length_peak_speed_and_heading():
    from handwalk.scenarios.world import PersonPath, person_hand_offsets

    for turn in (90.0, -90.0, 45.0):
        path = PersonPath(forward_m=2.0, turn_deg=turn, turn_radius_m=0.5, then_m=1.0, peak_speed_m_s=0.25, start_s=1.0)
        t = np.arange(0.0, path.start_s + path.duration_s + 1.0, 1e-3)
        q, v = person_hand_offsets(t, path)
        # The hand's travel (integrated from the positions) is the path length.
        travel = np.sum(np.linalg.norm(np.diff(q[:, :2], axis=0), axis=1))
        assert abs(travel - path.length_m) < 1e-4
        speed = np.linalg.norm(v[:, :2], axis=1)
        assert abs(speed.max() - 0.25) < 1e-4
        # Velocity is the derivative of position (central differences; the
        # yaw rate jumps where the arc begins and ends, so it is checked
        # through the heading below; there the acceleration jumps by v²/r,
        # which a central difference over h sees as up to h v² / (2 r), 6e-5).
        np.testing.assert_allclose(np.gradient(q[:, :2], t, axis=0)[1:-1], v[1:-1, :2], atol=1e-4)
        # At rest before the start and after the stop, turned by turn_deg.
        np.testing.assert_array_equal(q[t <= path.start_s], 0.0)
        end = q[-1]
        a = math.radians(turn)
        expected = (2.0 + 0.5 * math.sin(abs(a)) + math.cos(a), math.copysign(0.5 * (1.0 - math.cos(a)), turn) + math.sin(a))
        np.testing.assert_allclose(end, [*expected, a], atol=1e-12)
        # The hand's yaw is the path's heading.
        moving = speed > 1e-3
        heading = np.arctan2(v[moving, 1], v[moving, 0])
        np.testing.assert_allclose(heading, q[moving, 2], atol=1e-9)


def test_wrist_sensor_reads_the_persons_arm_force():
    """A person who steps 5 cm away from a robot whose hand does not follow
    (a huge admittance damper) stretches the arm bushing. With the default
    sensor noise, once the person stands still:

    * the tared wrist F/T force less the bushing's force on the hand
      (ground truth, Drake's force element) is the sensor's white noise
      alone: its standard deviation within 12 % of the 1 N per channel (4 σ
      of a 500-sample estimate; a shaking hand's inertia would add to it),
      and its mean within 0.4 N (the tare's σ/√300 and the window's σ/√500,
      0.07 N together, at 4 σ, plus the 0.1 N of the hand's weight tilting
      with the arm's yield);
    * the bushing's force is the arm's stiffness times the stretch;
    * the commanded twist is the low-passed reading over B_t: within 0.4 N
      of the window's mean reading (the 0.1 s filter leaves 0.07 N of the
      noise, at 5 σ)."""
    from handwalk.scenarios.guided import guided_series
    from handwalk.scenarios.run import collect_series, simulate
    from handwalk.scenarios.schema import GuidedConfig, RecordingConfig, Scenario

    g = GuidedConfig(forward_m=0.05, turn_deg=0.0, then_m=0.0, peak_speed_m_s=0.2, start_s=0.55,
                     damping_n_s_m=1.0e6, force_deadband_n=0.0)
    scenario = Scenario(name="person_pull", duration_s=2.3, guided=g, recording=RecordingConfig(enabled=False))
    built, context, _ = simulate(scenario)
    series = collect_series(built, context)
    truth = guided_series(built, context, series)
    still = series["t"] > 1.8  # the person stopped at 0.925 s
    f_true = truth["force_true"][still]
    f_ft = truth["force_ft"][still]
    stretch = truth["p_person"][still] - series["hand_true"]["r"][still]
    assert np.all(f_true[:, 0] > 10.0)  # about 300 N/m × 5 cm, less the hand's yield
    residual = f_ft - f_true
    assert np.all(np.abs(residual.std(axis=0) - scenario.sensor_noise.force_n) < 0.12 * scenario.sensor_noise.force_n)
    assert np.all(np.abs(residual.mean(axis=0)) < 0.4), residual.mean(axis=0)
    np.testing.assert_allclose(f_true, g.arm_stiffness_n_m * stretch, atol=0.1)
    twist = built.logs["guidance_twist"].FindLog(context).data().T[: len(series["t"])][still]
    np.testing.assert_allclose(twist[:, 3:5] * g.damping_n_s_m, np.broadcast_to(f_ft[:, :2].mean(axis=0), twist[:, 3:5].shape),
                               atol=0.4)


def test_sway_band_rms_is_the_rms_of_the_harmonic_components():
    """Parseval: for sines on the FFT's bins, the band RMS around the stride
    harmonics is sqrt(Σ a²/2) of the harmonic components alone, whatever
    else (a slow drift, an off-band tone, a constant) the force holds."""
    from handwalk.scenarios.guided import periodic_band_rms

    rng = np.random.default_rng(21)
    dt, n = 1e-3, 40000  # 40 s: bins every 0.025 Hz
    t = np.arange(n) * dt
    for _ in range(5):
        f0 = 0.05 * rng.integers(8, 20)  # a stride frequency on an even bin (so 1.5 f0 is on one)
        amps = rng.uniform(0.5, 3.0, size=(3, 2))  # harmonics 1..3, two axes
        x = np.zeros((n, 2)) + rng.normal(size=2) * 10.0
        for k in range(3):
            x += amps[k] * np.sin(2 * np.pi * (k + 1) * f0 * t + rng.uniform(0, 2 * np.pi))[:, None]
        # Off-band: a tone midway between harmonics, and a slow one.
        x[:, 0] += 4.0 * np.sin(2 * np.pi * 1.5 * f0 * t)
        x[:, 1] += 5.0 * np.sin(2 * np.pi * 0.05 * t)
        got = periodic_band_rms(x, dt, f0, 0.15 * f0, 3.2 * f0)
        assert abs(got - math.sqrt(np.sum(amps**2) / 2.0)) < 1e-9
    with pytest.raises(ValueError, match="f0"):
        periodic_band_rms(np.zeros(10), dt, 0.0, 0.1, 5.0)


def test_standing_robots_hand_follows_the_person_to_within_the_deadband():
    """The closed guidance loop, the robot standing: the person walks 6 cm;
    the robot's hand follows until the arm's force falls inside the
    deadband, so it ends within δ_f / K of the person's hand (plus the
    hand's sub-millimetre tracking error), and nothing chatters: with the
    default sensor noise the F/T agrees with the arm's force throughout to
    within its own white noise (1 N per channel; the norm of three exceeds
    6 σ with probability 6e-8 a sample)."""
    from handwalk.scenarios.run import collect_series, simulate
    from handwalk.scenarios.schema import GuidedConfig, RecordingConfig, Scenario

    g = GuidedConfig(forward_m=0.06, turn_deg=0.0, then_m=0.0, peak_speed_m_s=0.1, start_s=0.6)
    scenario = Scenario(name="stand_follow", duration_s=2.6, guided=g, recording=RecordingConfig(enabled=False))
    built, context, _ = simulate(scenario)
    series = collect_series(built, context)
    truth = series["guided"]
    error = np.linalg.norm(truth["p_person"] - series["hand_true"]["r"], axis=1)
    assert np.linalg.norm(series["hand_true"]["r"][-1] - series["hand_true"]["r"][0]) > 0.05
    assert error[-1] <= g.force_deadband_n / g.arm_stiffness_n_m + 1e-3
    after = series["t"] > g.tare_start_s + g.tare_duration_s
    # The sensor's noise and the hand's inertia (0.6 kg) at the servo's
    # accelerations are all that separate the two.
    residual = np.linalg.norm(truth["force_ft"][after] - truth["force_true"][after], axis=1)
    assert residual.max() < 6.0 * scenario.sensor_noise.force_n


@pytest.mark.parametrize(
    "body, key",
    [
        ("guided: {side: x}", "guided.side"),
        ("guided: {hand_held_in: shoulder}", "guided.hand_held_in"),
        ("guided: {damping_n_s_m: 0.0}", "guided.damping_n_s_m"),
        ("guided: {translation_axes: [1, 2, 0]}", "guided.translation_axes"),
        ("guided: {start_s: 0.1}", "guided.start_s"),
        ("guided: {}\nteleop: {}", "guided"),
    ],
)
def test_bad_guided_keys_are_named(tmp_path, body, key):
    from handwalk.errors import ScenarioError
    from handwalk.scenarios.schema import load_scenario

    path = tmp_path / "bad.yaml"
    path.write_text(f"name: bad\n{body}\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=f"bad.yaml: {key}:"):
        load_scenario(path)


def test_person_pace_falls_from_the_yield_force_to_a_stop():
    from handwalk.scenarios.world import PersonPath, person_pace

    path = PersonPath(yield_force_n=10.0, stop_force_n=25.0)
    forces = np.linspace(0.0, 40.0, 401)
    pace = np.array([person_pace(f, path) for f in forces])
    assert np.all(pace[forces <= 10.0] == 1.0) and np.all(pace[forces >= 25.0] == 0.0)
    assert np.all(np.diff(pace) <= 0.0)
    assert person_pace(17.5, path) == pytest.approx(0.5)
    assert person_pace(1e6, PersonPath(stop_force_n=math.inf)) == 1.0


def test_the_person_waits_for_a_robot_that_does_not_follow():
    """A robot whose hand does not follow (a huge admittance damper): the
    person sets off along 0.3 m and the arm stretches until its pull
    stops them, at ``stop_force_n`` / K of stretch, plus at most what the
    person walks in a reaction time at the path's peak speed (the felt pull
    lags by it). The person's clock stops: they have not arrived at the
    run's end. A person who does not yield (``stop_force_n`` infinite)
    walks the 0.3 m on time."""
    from handwalk.systems.person_walker import REACTION_S
    from handwalk.scenarios.run import collect_series, simulate
    from handwalk.scenarios.schema import GuidedConfig, RecordingConfig, Scenario

    ends = {}
    for stop in (25.0, math.inf):
        g = GuidedConfig(forward_m=0.3, turn_deg=0.0, then_m=0.0, peak_speed_m_s=0.3, start_s=0.6,
                         damping_n_s_m=1.0e6, stop_force_n=stop)
        scenario = Scenario(name="person_waits", duration_s=3.5, guided=g, recording=RecordingConfig(enabled=False))
        built, context, _ = simulate(scenario)
        series = collect_series(built, context)
        p_person = series["guided"]["p_person"]
        stretch = np.linalg.norm(p_person - series["hand_true"]["r"], axis=1)
        ends[stop] = (stretch, series["guided"]["person_clock_end_s"], scenario.duration_s,
                      float(np.linalg.norm(p_person[-1] - p_person[0])))
    stretch, clock, end, travel = ends[25.0]
    k = GuidedConfig().arm_stiffness_n_m
    lag = 0.3 * REACTION_S
    assert 25.0 / k - 1e-3 <= stretch[-1] <= stretch.max() <= 25.0 / k + lag
    assert travel < 0.3 - 0.1  # the person stopped well short of the path's end
    assert clock < end - 0.5  # and has waited
    stretch, clock, end, travel = ends[math.inf]
    # The person's carriage servo (PERSON_DRIVE_GAINS, 2e4 N/m) yields to
    # the arm's pull, at most K × 0.3 m = 90 N: 4.5 mm.
    assert travel == pytest.approx(0.3, abs=5e-3)
    assert clock == pytest.approx(end, abs=1e-9)


def test_a_short_guided_walk_follows_the_person_around_a_turn():
    """guided_walk shortened: the person leads 0.4 m forward, around 45° to
    the left and 0.2 m on. The robot follows without a fall or an IK
    emergency; its hand stays within the issue's 0.15 m of the person's
    throughout; the interaction force stays below the person's stop force
    plus the reaction-time overshoot (the arm's stiffness times the peak
    speed times the reaction time); the torso turns with the person (within
    15°, a step's turn); and the person arrives."""
    import dataclasses

    from handwalk.model.robot import diagrams_dir
    from handwalk.scenarios.run import run_scenario
    from handwalk.scenarios.schema import load_scenario
    from handwalk.scenarios.guided import person_path
    from handwalk.systems.person_walker import REACTION_S

    base = load_scenario(diagrams_dir() / "guided_walk.yaml")
    g = dataclasses.replace(base.guided, forward_m=0.4, turn_deg=45.0, then_m=0.2)
    path = person_path(g)
    s = dataclasses.replace(base, name="guided_short", guided=g, duration_s=g.start_s + path.duration_s + 3.0,
                            recording=dataclasses.replace(base.recording, enabled=False))
    result = run_scenario(s, out_dir=None, record=False)
    m, task = result.metrics, result.metrics["task"]
    assert not m["fell"] and m["ik_emergencies"] == 0
    assert m["steps"] >= 2
    assert task["follow_error_m"]["max"] <= 0.15
    overshoot = g.arm_stiffness_n_m * g.peak_speed_m_s * REACTION_S
    assert task["interaction_force_N"]["true"]["max"] <= g.stop_force_n + overshoot
    assert task["person_arrived"]
    R = result.series["R_WT"]
    yaw = math.degrees(math.atan2(R[-1, 1, 0], R[-1, 0, 0]))
    assert yaw == pytest.approx(45.0, abs=15.0)


def test_a_hand_led_to_the_edge_of_its_reach_waits_for_the_body():
    """With the torso pose connected, a pull that would carry the hand out of
    the arm's reach moves it no further outward: at the reach ellipsoid's
    surface the twist's outward component is zero (its tangential part is
    kept), and a pull back inward passes whole. A yaw torque that would
    turn the hand past the wrist's reach is cut the same way."""
    from handwalk.kinematics import arm_reach
    from handwalk.systems.hand_pose_vector import pack_pose

    side = "r"
    centre = arm_reach.nominal_reach_centre_T(side)
    semi = np.asarray(arm_reach.REACH_SEMI_AXES_M)
    R_TH = arm_reach.nominal_hand_rotation_T(side)
    torso = pack_pose(np.eye(3), np.array([0.0, 0.0, 0.7]))
    p_edge = torso[9:12] + centre + np.array([semi[0], 0.0, 0.0])  # straight ahead, on the surface
    hands = pack_hands(np.eye(3) @ R_TH, [0.3, 0.2, 0.9], R_TH, p_edge)
    for push, outward in (([12.0, 6.0, 0.0], False), ([-12.0, 6.0, 0.0], True)):
        system, simulator = _system_rig(side)
        system.GetInputPort("torso_pose").FixValue(simulator.get_mutable_context(), torso)
        _step(system, simulator, np.zeros(6), hands, 30)
        # The sensor frame is aligned with the hand's: push in the hand frame.
        reading = np.concatenate([np.zeros(3), R_TH.T @ np.asarray(push)])
        _step(system, simulator, reading, hands, 500)
        twist = system.GetOutputPort("twist_W").Eval(simulator.get_context())
        if outward:  # pulled back in: passed whole
            assert twist[3] < -0.1 and twist[4] > 0.05
        else:
            assert abs(twist[3]) < 1e-12 and twist[4] > 0.05
    # The wrist's reach: a hand turned to the edge, a torque turning it on.
    turned = pack_hands(np.eye(3) @ R_TH, [0.3, 0.2, 0.9],
                        rot_z(arm_reach.REACH_ANGLE_RAD) @ R_TH, torso[9:12] + centre)
    for torque, kept in ((3.0, False), (-3.0, True)):
        system, simulator = _system_rig(side)
        system.GetInputPort("torso_pose").FixValue(simulator.get_mutable_context(), torso)
        _step(system, simulator, np.zeros(6), turned, 30)
        R_WH = rot_z(arm_reach.REACH_ANGLE_RAD) @ R_TH
        reading = np.concatenate([R_WH.T @ np.array([0.0, 0.0, torque]), np.zeros(3)])
        _step(system, simulator, reading, turned, 500)
        rate = system.GetOutputPort("twist_W").Eval(simulator.get_context())[2]
        if kept:
            assert rate < -0.05
        else:
            assert abs(rate) < 1e-12
