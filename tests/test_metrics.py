"""Run metrics (handwalk.scenarios.metrics) and the model-error knobs."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from handwalk.kinematics.rotations import rot_x
from handwalk.model import spec
from handwalk.model.plant import ModelError, add_simulated_robot, apply_mass_error
from handwalk.scenarios import metrics as M


def test_error_stats_separate_bias_from_oscillation():
    """A constant 1 mm offset has RMS 1 mm and no peak-to-peak width; a ±2 mm
    oscillation on one axis has a 4 mm width."""
    t = np.linspace(0.0, 2.0, 2001)
    cmd = np.column_stack([np.sin(t), np.zeros_like(t), np.ones_like(t)])  # a moving command
    bias = cmd + np.array([0.001, 0.0, 0.0])
    e = M.error_stats_mm(cmd, bias)
    assert e["rms"] == pytest.approx(1.0) and e["max"] == pytest.approx(1.0)
    assert e["p2p"] == pytest.approx(0.0, abs=1e-9)
    wobble = cmd + np.column_stack([np.zeros_like(t), 0.002 * np.sin(20 * t), np.zeros_like(t)])
    assert M.error_stats_mm(cmd, wobble)["p2p"] == pytest.approx(4.0, rel=1e-3)


def test_fall_detection_from_height_tilt_and_contact():
    N = 10
    upright = np.broadcast_to(np.eye(3), (N, 3, 3))
    p = np.tile([0.0, 0.0, 0.68], (N, 1))
    none = np.zeros(N)
    assert M.fall_detected(upright, p, none)[0] is False
    low = p.copy()
    low[6:, 2] = 0.3
    assert M.fall_detected(upright, low, none) == (True, 6)
    tilted = upright.copy()
    tilted[4:] = rot_x(np.radians(50.0))
    assert M.fall_detected(tilted, p, none) == (True, 4)
    knee_down = none.copy()
    knee_down[3] = 1.0
    assert M.fall_detected(upright, p, knee_down)[0] is True


def test_mass_error_scales_and_shifts_the_simulated_robot_only():
    """apply_mass_error writes into the plant context: total mass scales,
    every CoM shifts by the offset, and a torso payload adds its mass."""
    builder = DiagramBuilder()
    robot = add_simulated_robot(builder)
    plant = robot.plant
    ctx = plant.CreateDefaultContext()
    m0 = plant.CalcTotalMass(ctx)
    com0 = plant.CalcCenterOfMassPositionInWorld(ctx)
    err = ModelError(mass_scale=1.1, com_offset=[0.02, 0.0, 0.0], torso_mass_kg=5.0, torso_com_offset=[0.1, 0.0, 0.2])
    apply_mass_error(plant, ctx, robot.model, err)
    assert plant.CalcTotalMass(ctx) == pytest.approx(1.1 * m0 + 5.0)
    com = plant.CalcCenterOfMassPositionInWorld(ctx)
    # At the zero posture every link frame is parallel to the world.
    expected = (1.1 * m0 * (com0 + [0.02, 0.0, 0.0]) + 5.0 * np.array([0.1, 0.0, 0.2])) / (1.1 * m0 + 5.0)
    np.testing.assert_allclose(com, expected, atol=1e-9)
    assert plant.CalcTotalMass(plant.CreateDefaultContext()) == pytest.approx(spec.total_mass())
