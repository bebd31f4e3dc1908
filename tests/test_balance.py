"""The torso position compliance law (handwalk.walking.balance)."""

import numpy as np
import pytest

from handwalk.walking.balance import ComplianceGains, compliance_step, lean_of
from handwalk.kinematics.rotations import rot_x, rot_y

G = ComplianceGains(k_zmp=4.0, k_tilt=4.0, leak_time_s=2.0, limit_m=0.03)


def test_zero_error_keeps_zero_offset():
    """With the ZMP on its reference and the torso upright, nothing moves."""
    d = compliance_step(np.zeros(2), np.zeros(2), np.zeros(2), 0.72, 1e-3, G)
    assert np.all(d == 0.0)


def test_offset_saturates_at_its_bound():
    """A persistent large ZMP error drives the offset to ±limit and no further."""
    d = np.zeros(2)
    for _ in range(5000):
        d = compliance_step(d, np.array([0.5, -0.5]), np.zeros(2), 0.72, 1e-3, G)
    assert d == pytest.approx([-G.limit_m, G.limit_m])


def test_offset_leaks_back_to_zero():
    """Once the error is gone, the offset decays with time constant τ."""
    d = np.array([0.02, -0.01])
    for _ in range(2000):  # 2 s = one time constant
        d = compliance_step(d, np.zeros(2), np.zeros(2), 0.72, 1e-3, G)
    assert d == pytest.approx(np.array([0.02, -0.01]) * np.exp(-1.0), rel=2e-3)


def test_forward_zmp_error_moves_the_torso_back():
    """A ZMP pressed ahead of its reference (centre of mass too far forward)
    moves the torso backward; a forward lean does the same."""
    d = compliance_step(np.zeros(2), np.array([0.01, 0.0]), np.zeros(2), 0.72, 1e-3, G)
    assert d[0] < 0.0 and d[1] == 0.0
    lean = lean_of(rot_y(0.05))  # pitch forward: the torso's z tips to +x
    assert lean[0] > 0.0
    d = compliance_step(np.zeros(2), np.zeros(2), lean, 0.72, 1e-3, G)
    assert d[0] < 0.0
    lean = lean_of(rot_x(0.05))  # roll: z tips to −y
    assert lean[1] < 0.0


def test_bad_gains_are_rejected():
    with pytest.raises(ValueError):
        ComplianceGains(leak_time_s=0.0)
