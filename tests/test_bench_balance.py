"""The balance bench's own arithmetic (no simulation)."""

import numpy as np
import pytest

from handwalk.bench_balance import _range_walked, cop_margins_mm, push_cells, target_impulse
from handwalk.systems.contact_monitor import FOOT_COLUMN, FOOT_SUPPORT_N, MONITOR_SIZE


def test_targets_by_direction():
    assert target_impulse(0.0) == pytest.approx(30.0)
    assert target_impulse(180.0) == pytest.approx(25.0)
    assert target_impulse(90.0) == pytest.approx(15.0) and target_impulse(270.0) == pytest.approx(15.0)
    assert 15.0 < target_impulse(45.0) < 30.0 and 15.0 < target_impulse(135.0) < 25.0


def test_cop_margin_classes():
    """A synthetic log at 100 Hz: double support, the right foot lifts (single
    support), lands at 0.5 s; the touchdown window takes the 0.1 s after the
    landing and single support the rest of the one-foot samples."""
    t = np.arange(0.0, 1.0, 0.01)
    contact = np.zeros((len(t), MONITOR_SIZE))
    contact[:, FOOT_COLUMN["l"]] = 2 * FOOT_SUPPORT_N
    right = (t < 0.2) | (t >= 0.5)
    contact[right, FOOT_COLUMN["r"]] = 2 * FOOT_SUPPORT_N
    margin = np.full(len(t), 0.05)
    margin[(t >= 0.3) & (t < 0.35)] = 0.02  # single support
    margin[(t >= 0.55) & (t < 0.58)] = 0.004  # just after the landing
    margin[t >= 0.8] = 0.001  # late double support: neither class
    out = cop_margins_mm({"t_contact": t, "contact": contact, "support_margin": margin})
    assert out == {"touchdown": pytest.approx(4.0), "single_support": pytest.approx(20.0)}


def test_range_walked_is_contiguous_around_nominal():
    rows = [{"s": s, "walked": w} for s, w in ((0.3, True), (0.4, False), (0.5, True), (1.0, True), (2.0, True))]
    assert _range_walked(rows, "s") == [0.5, 2.0]
    assert _range_walked([{"s": 1.0, "walked": False}], "s") is None


def test_the_cells_are_independent_and_complete():
    cells = push_cells((0.0, 90.0), (0.0, 0.5))
    assert len(cells) == len(set(cells)) == 8


def test_after_push_errors_split_the_hand_error_by_its_source():
    """A made-up series: the dead-reckoned torso is off by a constant d, the
    arm places the hand from it, so the true hand is off by d from where
    the controllers believe it, which sits b from the input. Each figure
    is the norm of its own offset over the samples kept."""
    from handwalk.bench_balance import after_push_errors_mm

    rng = np.random.default_rng(3)
    n = 50
    cmd = rng.uniform(-0.5, 0.5, (n, 3))
    b, d = np.array([0.001, -0.002, 0.0]), np.array([0.004, 0.003, 0.0])
    p_WT = rng.uniform(-0.1, 0.1, (n, 3))
    series = {"hand_cmd": {"r": cmd}, "hand_encoder": {"r": cmd + b}, "hand_true": {"r": cmd + b - d},
              "p_WT": p_WT, "p_WT_est": p_WT + d}
    keep = np.arange(n) >= 10
    out = after_push_errors_mm(series, keep)
    assert out["hand_error_encoder_after_push_mm"]["max"] == pytest.approx(1e3 * np.linalg.norm(b), abs=0.01)
    assert out["estimator_error_after_push_mm"]["max"] == pytest.approx(1e3 * np.linalg.norm(d), abs=0.01)
    assert out["hand_error_after_push_mm"]["max"] == pytest.approx(1e3 * np.linalg.norm(b - d), abs=0.01)
    assert all(v["p2p"] == pytest.approx(0.0, abs=0.01) for v in out.values())  # constant offsets


def test_the_bench_gathers_cells_and_walks_in_argument_order(monkeypatch):
    """One worker runs every cell's bisection and every walk in the order of
    their arguments, which the bench splits into gain and mass rows."""
    import handwalk.bench_balance as bb

    monkeypatch.setattr(bb, "survived_impulse", lambda d, p, fb, probes: {"cell": (d, p, fb, probes)})
    monkeypatch.setattr(bb, "walk_run", lambda fb, gain_scale, mass_scale: {"walk": (fb, gain_scale, mass_scale)})
    cells = bb.push_cells((0.0, 90.0), (0.5,))
    walks = [(True, 0.5, 1.0), (False, 1.0, 0.9)]
    got_cells, got_walks = bb._run_all(cells, 3, walks, workers=1)
    assert [c["cell"] for c in got_cells] == [(*c, 3) for c in cells]
    assert [w["walk"] for w in got_walks] == walks
    with pytest.raises(ValueError):
        bb._run_all(cells, 3, walks, workers=0)
