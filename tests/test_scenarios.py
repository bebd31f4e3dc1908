"""Whole scenarios, short: the full Diagram standing and walking.

Durations are kept short for the test suite; the long runs are in
``handwalk bench`` and ``handwalk run``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from handwalk.model.robot import diagrams_dir
from handwalk.scenarios.run import run_scenario
from handwalk.scenarios.schema import load_scenario


def _scenario(name: str, **changes):
    s = load_scenario(diagrams_dir() / f"{name}.yaml")
    for key, value in changes.items():
        setattr(s, key, value)
    return s


@pytest.fixture(scope="module")
def stand():
    return run_scenario(_scenario("stand", duration_s=1.5, settle_s=0.3), out_dir=None, record=False)


def test_stand_does_not_fall_and_tracks_the_circle(stand):
    """Standing under the PD servos while the right hand traces its circle:
    no fall, and the ground-truth hand error stays under 1 mm RMS."""
    m = stand.metrics
    assert m["fell"] is False
    assert m["hand_error_mm"]["right"]["rms"] < 1.0
    assert m["hand_error_mm"]["left"]["rms"] < 1.0
    assert m["ik_emergencies"] == 0
    # The circle really moved the hand: 5 cm radius, so the commanded
    # position spans 10 cm in z over a full period.
    z = stand.series["hand_cmd"]["r"][:, 2]
    assert z.max() - z.min() > 0.05


def test_ground_truth_reaches_the_controllers_only_through_the_sensors():
    """In the walking Diagram, every path upstream from a controller input
    to the simulated plant passes through a sensor system (encoders, IMU,
    F/T): no controller reads the plant's true state directly."""
    from handwalk.scenarios.build import build_scenario

    built = build_scenario(_scenario("fixed_hand"))
    sensors = built.systems["sensors"]
    boundary = {id(sensors.encoders), id(sensors.imu), id(sensors.force_torque)}
    plant = built.robot.plant
    sources = {}
    for (dst, dst_port), (src, src_port) in built.diagram.connection_map().items():
        sources.setdefault(id(dst), []).append(src)
    controllers = [built.systems[k] for k in
                   ("compensator", "estimator", "measured_zmp", "pattern_generator", "footsteps", "hand_command")]
    for controller in controllers:
        stack, seen = [controller], set()
        while stack:
            system = stack.pop()
            for src in sources.get(id(system), []):
                assert src is not plant, f"{controller.get_name()} reads the plant through {system.get_name()}"
                if id(src) in boundary or id(src) in seen:
                    continue
                seen.add(id(src))
                stack.append(src)


def test_stand_writes_metrics_plot_and_an_offline_recording(tmp_path):
    """``handwalk run`` output: metrics.json in the DESIGN schema, a plot,
    and a self-contained Meshcat recording (no external script sources)."""
    out = tmp_path / "stand"
    run_scenario(_scenario("stand", duration_s=0.3, settle_s=0.1), out_dir=out, record=True)
    m = json.loads((out / "metrics.json").read_text())
    for key in ("scenario", "sim_time_s", "wall_time_s", "realtime_factor", "fell", "steps",
                "settle_s", "hand_error_mm", "hand_error_encoder_mm", "compensator_tick_us", "ik_emergencies"):
        assert key in m
    assert set(m["hand_error_mm"]["right"]) == {"rms", "max", "p2p"}
    assert "pattern_generation_ms" not in m  # standing: no pattern generator, so absent
    assert (out / "hand_tracking.png").stat().st_size > 10_000
    html = (out / "recording.html").read_text()
    assert "<html" in html.lower() and "meshcat" in html.lower()
    assert "src=\"http" not in html and "localhost:" not in html


@pytest.fixture(scope="module")
def short_walk():
    """Ten steps in place with the right hand fixed in world (the paper's
    Sec. 7.1 experiment, ended just after the last touchdown)."""
    s = _scenario("fixed_hand", duration_s=10.0, settle_s=0.5)
    assert s.walking.start_s + s.walking.num_steps * s.walking.period_s < s.duration_s
    assert s.walking.num_steps == 10
    return run_scenario(s, out_dir=None, record=False)


def test_short_closed_loop_walk_completes_without_falling(short_walk):
    m = short_walk.metrics
    assert m["fell"] is False
    assert m["steps"] == 10
    assert m["pattern_generation_ms"]["count"] == 10


def test_every_generated_window_follows_the_desired_zmp_within_2_mm(short_walk):
    """Sec. 3 online: with 1.5 s of standing before the first step, the
    multibody ZMP of every generated window (Eq. 1 on the nominal model) is
    within 2 mm of the desired ZMP, start residual included."""
    m = short_walk.metrics
    assert m["pattern_zmp_error_mm_max"] <= 2.0
    assert m["pattern_zmp_error_correctable_mm_max"] <= 2.0
    assert m["pattern_arm_ik_failures"] == 0


def test_fixed_hand_stays_within_the_paper_bound_while_stepping(short_walk):
    """Sec. 7.1: the hand fixed in world while the robot steps. The paper's
    real robot oscillated 20-30 mm; our target is p2p ≤ 5 mm, RMS ≤ 2 mm."""
    e = short_walk.metrics["hand_error_mm"]["right"]
    assert e["p2p"] <= 5.0 and e["rms"] <= 2.0
    # ...while the torso really swayed under it.
    y = short_walk.series["p_WT"][:, 1]
    assert y.max() - y.min() > 0.08


def test_estimator_tracks_ground_truth_while_stepping(short_walk):
    """Dead reckoning on flat ground without slip: over 10 steps the torso
    position from footprints, encoders and IMU stays within 2 mm of the
    truth."""
    assert short_walk.metrics["estimator_error_mm"]["max"] < 2.0


def test_with_the_default_sensor_noise_the_learnt_floor_is_level_and_no_arm_emergency_engages(short_walk):
    """fixed_hand runs with the scenario's default sensor errors (noise,
    quantization, F/T offsets) on its level floor: the floor the estimator
    learnt (told only the soles' positions and headings) is exactly level,
    and no arm IK emergency engaged over the ten steps."""
    from handwalk.scenarios.schema import SensorNoiseConfig

    s = short_walk.built.scenario
    assert s.sensor_noise == SensorNoiseConfig() and SensorNoiseConfig().imu_orientation_rad > 0.0
    assert not any(s.ground_tilt_deg)
    estimator = short_walk.built.systems["estimator"]
    plane = estimator.GetOutputPort("ground_plane").Eval(estimator.GetMyContextFromRoot(short_walk.context))
    np.testing.assert_array_equal(plane[:3], [0.0, 0.0, 1.0])
    assert short_walk.metrics["ik_emergencies"] == 0


def test_out_of_reach_hand_engages_the_emergency_once_without_nans(caplog):
    """A hand commanded 1 m out of reach: no exception and no NaN; the
    release emergency engages, is logged once and is counted in metrics,
    and the robot keeps standing."""
    s = _scenario("stand", duration_s=0.4, settle_s=0.1)
    s.hand_command.kind = "fixed"
    s.hand_command.offset_m = [1.0, 0.0, 0.0]
    with caplog.at_level("WARNING", logger="handwalk.systems.compensator"):
        result = run_scenario(s, out_dir=None, record=False)
    m = result.metrics
    assert m["ik_emergencies"] == 1
    assert sum("emergency mode release" in r.getMessage() for r in caplog.records) == 1
    assert m["fell"] is False
    assert np.all(np.isfinite(result.series["joints"]))


def test_a_hard_push_topples_the_standing_robot_and_the_fall_is_detected():
    """A 60 N·s push on the torso (300 N for 0.2 s) at t = 0.3 s: the
    ground-truth fall detector fires, after the push began."""
    from handwalk.scenarios.schema import PushConfig

    s = _scenario("stand", duration_s=2.0, settle_s=0.1)
    s.push = PushConfig(time_s=0.3, duration_s=0.2, force_n=[300.0, 0.0, 0.0])
    m = run_scenario(s, out_dir=None, record=False).metrics
    assert m["fell"] is True
    assert m["fall_time_s"] > 0.3


@pytest.mark.parametrize("name, falls", [
    ("fixed_hand_model_error", False),
    ("fixed_hand_model_error_no_feedback", True),
])
def test_model_error_pair(name, falls):
    """Sec. 4: with every link's CoM 7.0 cm off the controllers' model (one
    error shared by the pair) the robot completes its 10 steps only with the
    sensor feedback on; without it, it falls within a few steps of walking."""
    s = _scenario(name)
    assert s.model_error.com_offset == pytest.approx((0.07, 0.0, 0.0))
    if falls:
        # The fall must come within six steps of walking: the run ends just
        # after that bound (a fallen robot's many contacts are slow to simulate).
        s.duration_s = s.walking.start_s + 6 * s.walking.period_s + 0.2
    m = run_scenario(s, out_dir=None, record=False).metrics
    assert m["fell"] is falls
    if falls:
        assert s.walking.start_s < m["fall_time_s"] < s.walking.start_s + 6 * s.walking.period_s
    else:
        assert m["steps"] == 10
        assert m["hand_error_mm"]["right"]["p2p"] <= 5.0


@pytest.mark.parametrize("tilt_deg", [(3.0, 0.0), (0.0, -3.0)], ids=["roll_3", "pitch_-3"])
def test_on_a_tilted_floor_every_touchdown_is_a_planned_step_and_the_floor_is_learnt(tilt_deg):
    """fixed_hand, two steps, on a floor tilted 3° in roll or pitch, with the
    default sensor noise. The robot starts with its soles flat on the floor
    but the estimator knows only their positions and headings: it learns
    the floor from the start, so the compensator never lifts a foot off a
    slope it does not know (it did, on roll: the robot rocked from one
    foot to the other before the first step, two landings no plan had).
    The ground truth counts exactly the planned touchdowns, the estimator
    the same; no fall, no IK emergency; and the learnt floor's normal is
    within 5 mrad (the IMU's 2 mrad orientation noise, the leg chain's
    encoders) of the true one."""
    import math

    from handwalk.scenarios.metrics import ground_truth_touchdowns

    s = _scenario("fixed_hand", ground_tilt_deg=list(tilt_deg))
    s.walking.num_steps = 2
    s.duration_s = s.walking.start_s + 2 * s.walking.period_s + 0.6
    result = run_scenario(s, out_dir=None, record=False)
    m = result.metrics
    assert not m["fell"] and m["ik_emergencies"] == 0
    touchdowns = ground_truth_touchdowns(result.series["t_contact"], result.series["foot_fz"])
    assert len(touchdowns) == m["steps"] == m["estimated_steps"] == 2
    assert all(result.series["t_contact"][n] > s.walking.start_s for n, _ in touchdowns)
    estimator = result.built.systems["estimator"]
    plane = estimator.GetOutputPort("ground_plane").Eval(estimator.GetMyContextFromRoot(result.context))
    roll, pitch = (math.radians(a) for a in tilt_deg)
    from pydrake.math import RollPitchYaw

    n_true = RollPitchYaw(roll, pitch, 0.0).ToRotationMatrix().matrix()[:, 2]
    assert math.acos(min(1.0, float(np.dot(plane[:3], n_true)))) < 5e-3
