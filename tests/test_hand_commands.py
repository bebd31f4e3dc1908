"""Hand command sources (handwalk.systems.hand_commands)."""

import numpy as np
from pydrake.systems.analysis import Simulator

from handwalk.scenarios.posture import initial_posture
from handwalk.systems.hand_commands import ProfileHandCommand, circle_offset, linear_offset
from handwalk.systems.hand_pose_vector import HAND_SLOT


def test_profile_is_the_start_plus_the_circle_and_the_linear_move():
    """After the update at tick k the state is the start pose with the
    moving hands' positions offset by circle_offset + linear_offset at
    k + 1 ms (what the controllers read at the next tick); the rotations and
    the other hand never change."""
    start = initial_posture().hand_poses
    offset = np.array([0.01, -0.02, 0.03])
    velocity = (0.2, -0.1, 0.05)
    source = ProfileHandCommand(start, ["r"], offset, radius_m=0.05, period_s=2.5,
                                velocity_m_s=velocity, move_start_s=0.1, move_duration_s=1.0)
    simulator = Simulator(source)
    context = simulator.get_context()
    for t in (0.0005, 0.0505, 0.1005, 0.3005, 0.9005, 1.2505, 1.5005):  # mid-tick
        simulator.AdvanceTo(t)
        k = np.floor(t * 1e3 + 1e-6) * 1e-3 + 1e-3  # the profile time of the last update
        expected = start.copy()
        expected[HAND_SLOT["r"].start + 9 : HAND_SLOT["r"].start + 12] += (
            offset + linear_offset(k, velocity, 0.1, 1.0) + circle_offset(k, 0.05, 2.5)
        )
        np.testing.assert_allclose(source.get_output_port().Eval(context), expected, atol=1e-15)
