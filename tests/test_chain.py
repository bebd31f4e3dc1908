"""The compiled coordinate-axis chains agree with the generic kernel."""

from __future__ import annotations

import math

import numpy as np
import pytest

from handwalk.kinematics import chain


@pytest.mark.parametrize("make", [chain.arm_chain, chain.leg_chain])
@pytest.mark.parametrize("side", ["l", "r"])
def test_compiled_chain_is_the_generic_kernel_bit_for_bit(make, side):
    """compile_axis_chain gives exactly axis_chain_forward's rotation, tip,
    joint axes and joint origins, on seeded random angles, for one sample
    (plain floats) and for a batch (arrays); both are the chain's forward
    kinematics."""
    c = chain.AxisChain.of(make(side))
    forward = chain.compile_axis_chain(c.axis, c.axis_sign, c.offsets, c.p_tip)
    rng = np.random.default_rng(11)
    for q in rng.uniform(-3.0, 3.0, (50, len(c.axis))):
        s = [g * math.sin(x) for g, x in zip(c.axis_sign, q)]
        cos = [math.cos(x) for x in q]
        assert forward(s, cos) == chain.axis_chain_forward(c.axis, c.axis_sign, c.offsets, c.p_tip, s, cos)
    Q = rng.uniform(-3.0, 3.0, (20, len(c.axis)))
    S = [g * np.sin(Q[:, i]) for i, g in enumerate(c.axis_sign)]
    C = [np.cos(Q[:, i]) for i in range(len(c.axis))]
    got = forward(S, C)
    expected = chain.axis_chain_forward(c.axis, c.axis_sign, c.offsets, c.p_tip, S, C)
    for a, b in zip(got[0] + got[1], expected[0] + expected[1]):
        np.testing.assert_array_equal(a, b)
    R, p = make(side).forward(Q)
    np.testing.assert_allclose(np.stack(got[0], axis=-1).reshape(-1, 3, 3), R, atol=1e-12)
    np.testing.assert_allclose(np.stack(got[1], axis=-1), p, atol=1e-12)
