"""The ends of the gait range, closed loop: the longest strides forward and
back and the sharpest turn in place, the hands carried along the walking
frame. The first plan of each walk arrives while the hands are still, so
the pattern generator plans them at the edge of the arms' reach
(:func:`handwalk.walking.fast_method.hands_within_reach`); every later plan
carries them on at their velocity.

``handwalk bench --only gaits`` runs the whole table, with longer walks.
"""

import pytest

from handwalk.bench_gaits import GAITS, HAND_P2P_TARGET_MM, gait_scenario
from handwalk.scenarios.run import run_scenario

STEPS = 2


@pytest.mark.parametrize("name", ["forward_0.25", "backward_0.15", "turn_in_place_20"])
def test_the_robot_walks_the_ends_of_the_gait_range(name):
    """No fall; every planned step taken, by the contact monitor's ground
    truth and by the estimator alike; every plan generated; no IK emergency;
    both hands' p2p error (ground truth against the command) within 5 mm."""
    s = gait_scenario(name, GAITS[name], steps=STEPS)
    m = run_scenario(s, out_dir=None, record=False).metrics
    assert not m["fell"]
    assert m["steps"] == STEPS and m["estimated_steps"] == STEPS
    assert m.get("pattern_generation_failures", 0) == 0
    assert m["ik_emergencies"] == 0
    for side in ("right", "left"):
        assert m["hand_error_mm"][side]["p2p"] <= HAND_P2P_TARGET_MM
