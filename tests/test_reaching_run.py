"""The reaching scenario in closed loop, short: the rendered cameras, the
tracker, the servo and the walking controllers together for the first
half second, against ground truth."""

import dataclasses

import numpy as np
import pytest

from handwalk.model.robot import diagrams_dir
from handwalk.scenarios.run import run_scenario
from handwalk.scenarios.schema import load_scenario


@pytest.fixture(scope="module")
def short_reach():
    scenario = load_scenario(diagrams_dir() / "reaching.yaml")
    return run_scenario(dataclasses.replace(scenario, duration_s=0.5, settle_s=0.2), out_dir=None, record=False)


def _marker_depths_m(result) -> dict:
    """The hand's and the target marker's depth (m) in the left camera's
    frame at the end of the run, from the simulated plant (ground truth)."""
    from handwalk.scenarios.reaching import markers_in_left_camera, table_and_target

    plant, model = result.built.robot.plant, result.built.robot.model
    cfg = result.built.scenario.reaching
    p_LM = markers_in_left_camera(plant, plant.GetMyContextFromRoot(result.context), model, cfg.side,
                                  table_and_target(cfg))
    return {name: float(p[2]) for name, p in p_LM.items()}


def test_first_half_second_tracks_both_markers_and_leads_the_hand_to_the_target(short_reach):
    """Every camera frame of the first 0.5 s (15 Hz: 8 frames) sees and
    triangulates both markers within the stereo bound of the issue (10 mm
    at 1 m, growing as the depth squared: the hand is at about 0.5 m, the
    target at about 1.07 m, so 11.4 mm), and the
    servo already moves the commanded hand toward the target (forward, by
    about its speed limit times the time since the first frame), with no
    fall and no IK emergency."""
    m = short_reach.metrics
    assert m["fell"] is False and m["ik_emergencies"] == 0
    tri = m["task"]["triangulation_error_mm"]
    depth = _marker_depths_m(short_reach)
    for name in ("hand", "target"):
        assert tri[name]["frames"] == 8
        # Stereo depth error grows as z² (the disparity error's z² δ / (f b)):
        # the 10 mm at 1 m, at the marker's own depth.
        assert tri[name]["rms"] < 10.0 * max(depth[name], 1.0) ** 2, (tri[name], depth[name])
    hand = short_reach.series["hand_cmd"]["r"]
    moved = hand[-1] - hand[0]
    assert moved[0] > 0.03  # 0.12 m/s for about 0.43 s, less the start of the jump filter
    assert abs(moved[1]) < 0.01 and abs(moved[2]) < 0.02
    assert m["task"]["grasped"] is False
