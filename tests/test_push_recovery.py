"""A pushed walk: the fast stabilizer is what keeps the robot up, and the
hand stays at its input while the body recovers (closed-loop runs)."""

import dataclasses

import numpy as np
import pytest

from handwalk.model.robot import diagrams_dir
from handwalk.scenarios.metrics import error_stats_mm
from handwalk.scenarios.run import run_scenario
from handwalk.scenarios.schema import PushConfig, load_scenario, validate

PUSH_TIME_S = 3.0  # 1.5 s into the stepping: the end of step 1's swing
#: The impulse (N·s): with the default sensor noise 25 N·s no longer topples
#: the open loop, 30 N·s topples both; 28 falls at 5.3 s without the fast
#: stabilizer and is survived with it.
PUSH_N_S = 28.0
END_S = 6.8  # without the stabilizer the robot is down by 6.5 s
#: The bound on the right hand's error after the push (mm): the arm IK holds
#: the hand while the torso moves by up to the stabilizer's 8 cm.
HAND_BOUND_MM = 20.0
#: The issue's bound on the hand during the recovery from 20 N·s forward (mm).
TARGET_HAND_MM = 10.0


def _pushed(impulse_n_s: float, stabilizer: bool):
    base = load_scenario(diagrams_dir() / "fixed_hand.yaml")
    c = base.compensator
    c = dataclasses.replace(c, stabilizer=dataclasses.replace(c.stabilizer, enabled=stabilizer))
    scenario = dataclasses.replace(
        base, duration_s=END_S, compensator=c,
        push=PushConfig(time_s=PUSH_TIME_S, duration_s=0.1, force_n=[impulse_n_s / 0.1, 0.0, 0.0]),
    )
    validate(scenario)
    return run_scenario(scenario, out_dir=None, record=False)


@pytest.fixture(scope="module")
def with_stabilizer():
    return _pushed(PUSH_N_S, stabilizer=True)


@pytest.fixture(scope="module")
def recovering():
    """The issue's recovery case: 20 N·s forward, the fast stabilizer on."""
    return _pushed(20.0, stabilizer=True)


def test_a_forward_push_topples_the_robot_without_the_fast_stabilizer():
    """28 N·s forward with only the slow compliance: the robot falls."""
    assert _pushed(PUSH_N_S, stabilizer=False).metrics["fell"]


def test_the_fast_stabilizer_recovers_from_the_same_push(with_stabilizer):
    m = with_stabilizer.metrics
    assert not m["fell"]
    assert m["steps"] >= 5  # it kept stepping


def test_the_hand_stays_at_its_input_during_the_recovery(recovering):
    """The right hand's true position (ground truth) after a 20 N·s push
    stays within HAND_BOUND_MM of the command, though the torso moved."""
    s = recovering.series
    after = s["t"] >= PUSH_TIME_S
    stats = error_stats_mm(s["hand_cmd"]["r"][after], s["hand_true"]["r"][after])
    assert stats["max"] < HAND_BOUND_MM
    torso_travel = np.ptp(s["p_WT"][after, 0]) * 1e3
    assert torso_travel > 2.0 * stats["max"]  # the body did move: the bound is the arm's doing


def test_the_hand_stays_within_the_target_true_and_believed(recovering):
    """After the same push the true hand stays within the issue's 10 mm of
    its input, and so does the hand as the controllers see it (the
    encoders' arm on the dead-reckoned torso), the compensator's own share:
    what the true hand adds to it is the dead reckoning's error."""
    s = recovering.series
    after = s["t"] >= PUSH_TIME_S
    true = error_stats_mm(s["hand_cmd"]["r"][after], s["hand_true"]["r"][after])
    believed = error_stats_mm(s["hand_cmd"]["r"][after], s["hand_encoder"]["r"][after])
    assert true["max"] < TARGET_HAND_MM
    assert believed["max"] < TARGET_HAND_MM


@pytest.mark.parametrize("phase", [0.0, 0.25, 0.5, 0.75])
def test_the_hand_stays_within_the_target_at_every_phase_of_the_step(phase):
    """20 N·s forward at each of the robustness bench's four phases of the
    step cycle (:func:`handwalk.bench_balance.push_run`): the true hand
    stays within the issue's 10 mm of its input after the push. At 0.5 and
    0.75 the stance foot rocks onto its toe and spins about it by some
    degrees; the estimator's rolling contact (the torso placed about the
    foot's CoP) keeps the dead reckoning, and so the hand, within the
    bound, where a foot assumed to keep its landed pose would not."""
    from handwalk.bench_balance import push_run

    run = push_run(0.0, phase, 20.0, True)
    assert not run["fell"]
    assert run["hand_error_after_push_mm"]["max"] < TARGET_HAND_MM
    assert run["hand_error_encoder_after_push_mm"]["max"] < TARGET_HAND_MM


@pytest.mark.parametrize("direction_deg", [90.0, 270.0], ids=["left", "right"])
def test_a_sideways_push_just_after_lift_off_is_survived_either_way(direction_deg):
    """The issue's sideways target, 15 N·s, just after a foot lifts (phase
    0.25 of the bench's step, whose right foot swings), to the left (toward
    the stance foot, the cell the earlier stabilizer gains fell in) and to
    the right: no fall in the 2.5 s after the push."""
    from handwalk.bench_balance import push_run

    run = push_run(direction_deg, 0.25, 15.0, True)
    assert not run["fell"], run


def _pushed_forward(phase: float, after_s: float, **step_limits):
    """``fixed_hand`` pushed 30 N·s forward (0.1 s) at ``phase`` of step 2's
    cycle (bench_balance's PUSHED_STEP), run ``after_s`` past the push;
    ``step_limits`` set keys of ``compensator.stabilizer.step_limits``."""
    from handwalk.bench_balance import push_time

    base = load_scenario(diagrams_dir() / "fixed_hand.yaml")
    t_push = push_time(phase, base)
    stabilizer = base.compensator.stabilizer
    stabilizer = dataclasses.replace(stabilizer, step_limits=dataclasses.replace(stabilizer.step_limits, **step_limits))
    scenario = dataclasses.replace(
        base, duration_s=t_push + after_s,
        compensator=dataclasses.replace(base.compensator, stabilizer=stabilizer),
        push=PushConfig(time_s=t_push, duration_s=0.1, force_n=[30.0 / 0.1, 0.0, 0.0]),
    )
    validate(scenario)
    return run_scenario(scenario, out_dir=None, record=False)


def _pushed_in_double_support(readjust: bool, monkeypatch):
    """30 N·s forward as step 2's double support begins, its right foot
    about to swing; ``readjust`` False keeps the step adjustment to one
    choice per plan, at the plan's start (as it was)."""
    import math

    import handwalk.systems.step_adjustment as step_adjustment

    if not readjust:
        monkeypatch.setattr(step_adjustment, "READJUST_MARGIN_S", math.inf)
    return _pushed_forward(0.0, 1.9)


@pytest.mark.parametrize("readjust", [True, False], ids=["chosen_again", "chosen_once"])
def test_a_push_in_the_double_support_moves_the_foot_about_to_swing(readjust, monkeypatch):
    """The forward target push (30 N·s) in the double support: chosen again
    before the lift-off, step 2's own footprint moves forward (the walk
    shift) and the robot keeps stepping; chosen once, at the plan's start,
    the first foot to move is step 3's, a step later, and the robot falls
    (by 1.6 s after the push)."""
    result = _pushed_in_double_support(readjust, monkeypatch)
    if readjust:
        assert not result.metrics["fell"]
        assert _true_step_x(result) > 0.03  # the deadband
    else:
        assert result.metrics["fell"]


def _true_step_x(result) -> float:
    """How far forward (m) the foot of the pushed step (bench_balance's
    PUSHED_STEP) really landed from where it lifted: the ground truth's sole
    origin just before the lift-off and just after the touchdown."""
    from handwalk.bench_balance import PUSHED_STEP

    step = result.built.systems["footsteps"].plans[PUSHED_STEP].steps[0]
    s, k = result.series, 0 if step.side == "l" else 1
    lifted = s["p_WS"][np.searchsorted(s["t_contact"], step.t_lift - 0.02), k]
    landed = s["p_WS"][np.searchsorted(s["t_contact"], step.t_touchdown + 0.05), k]
    return float(landed[0] - lifted[0])


@pytest.mark.parametrize("in_the_air", [True, False], ids=["moved_in_the_air", "next_step_only"])
def test_a_push_in_the_swing_moves_the_landing_while_the_foot_is_in_the_air(in_the_air):
    """The forward target push (30 N·s) at mid-swing: with the landing
    moved in the air the robot keeps stepping, and the true swing sole
    lands ahead of where it lifted from by more than the deadband; with the
    first move a step later (the scenario's ``step_limits.swing_gain`` 0)
    the robot falls."""
    result = _pushed_forward(0.5, 2.0) if in_the_air else _pushed_forward(0.5, 2.0, swing_gain=0.0)
    if in_the_air:
        assert not result.metrics["fell"]
        assert _true_step_x(result) > 0.03  # the deadband
    else:
        assert result.metrics["fell"]
