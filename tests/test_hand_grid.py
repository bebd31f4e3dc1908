"""Any hand point: the fixed-hand experiment, closed loop, with the hands
commanded from t = 0 to points of the ±6 cm box around the nominal hand
point (and a turned yaw). The command jumps there at t = 0; the jump filter
brings the hands over and the robot steps in place.

A representative subset of the grid (corners reached by one hand, by both,
and a yaw turn); ``handwalk bench --only gaits`` runs the whole grid.
"""

import math

import numpy as np
import pytest

from handwalk.bench_gaits import HAND_P2P_TARGET_MM, hand_grid_scenario
from handwalk.scenarios.run import run_scenario
from handwalk.systems.hand_commands import moved_start_poses
from handwalk.systems.hand_pose_vector import HAND_SLOT

H = 0.06
CASES = [
    {"moving": ["r"], "offset_m": [-H, H, -H], "yaw_deg": 0.0},
    {"moving": ["l"], "offset_m": [H, -H, H], "yaw_deg": 0.0},
    # Forward, low, outward for the right hand: the sway to the left foot
    # would straighten the right elbow, and the plan sinks the torso
    # (fast_method.torso_lowering).
    {"moving": ["l", "r"], "offset_m": [H, -H, -H], "yaw_deg": 0.0},
    {"moving": ["r"], "offset_m": [0.0, 0.0, 0.0], "yaw_deg": -20.0},
]
STEPS = 2


def _case_id(c):
    return f"{'+'.join(c['moving'])}{c['offset_m']}yaw{c['yaw_deg']:g}"


@pytest.mark.parametrize("case", CASES, ids=_case_id)
def test_the_robot_steps_with_the_hands_anywhere_in_the_box(case):
    """No fall, no IK emergency, every planned step taken, both hands' p2p
    error (ground truth against the held command) within 5 mm, and the
    hands really at the commanded point at the end (within the same
    bound)."""
    s = hand_grid_scenario(case, steps=STEPS)
    result = run_scenario(s, out_dir=None, record=False)
    m = result.metrics
    assert not m["fell"]
    assert m["ik_emergencies"] == 0
    assert m["steps"] == STEPS
    for side in ("right", "left"):
        assert m["hand_error_mm"][side]["p2p"] <= HAND_P2P_TARGET_MM
    target = moved_start_poses(result.built.posture.hand_poses, case["moving"], case["offset_m"],
                               math.radians(case["yaw_deg"]))
    for s_ in ("l", "r"):
        p_end = result.series["hand_true"][s_][-1]
        assert np.linalg.norm(p_end - target[HAND_SLOT[s_]][9:12]) * 1e3 <= HAND_P2P_TARGET_MM
