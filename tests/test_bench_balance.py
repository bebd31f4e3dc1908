"""The balance bench's own arithmetic (no simulation)."""

import itertools

import numpy as np
import pytest

from handwalk.bench_balance import (PHASES, WALKING_GAITS, _range_walked, cop_margins_mm, push_cells, target_impulse,
                                    walking_push_cells, walking_push_summary)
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
    monkeypatch.setattr(bb, "walking_push_run", lambda g, d, p, fb: {"walking": (g, d, p, fb)})
    cells = bb.push_cells((0.0, 90.0), (0.5,))
    walks = [(True, 0.5, 1.0), (False, 1.0, 0.9)]
    walking = bb.walking_push_cells(("walk_side",), (45.0,), (0.0, 0.25))
    got_cells, got_walks, got_walking = bb._run_all(cells, 3, walks, workers=1, walking_args=walking)
    assert [c["cell"] for c in got_cells] == [(*c, 3) for c in cells]
    assert [w["walk"] for w in got_walks] == walks
    assert [w["walking"] for w in got_walking] == walking
    with pytest.raises(ValueError):
        bb._run_all(cells, 3, walks, workers=0)


def test_the_pushed_walks_are_independent_and_complete():
    gaits, directions, phases = ("walk_forward", "walk_turn"), (0.0, 90.0, 180.0), (0.0, 0.5)
    runs = walking_push_cells(gaits, directions, phases)
    assert len(runs) == len(set(runs))
    assert set(runs) == set(itertools.product(gaits, directions, phases, (True, False)))


@pytest.mark.parametrize("gait", WALKING_GAITS)
@pytest.mark.parametrize("feedback", [True, False])
def test_each_walk_is_pushed_inside_its_pushed_step_and_runs_to_its_end(gait, feedback):
    """The push starts at the phase's fraction of the pushed step (the
    walk's own start and period), ends before that step's cycle does, gives
    the direction's target impulse along it, and the walk runs to its own
    end, at least AFTER_PUSH_S beyond the push; the feedback is as asked."""
    from handwalk.bench_balance import AFTER_PUSH_S, PUSH_DURATION_S, PUSHED_STEP, _base, walking_push_scenario

    base = _base(gait)
    w = base.walking
    step_start = w.start_s + PUSHED_STEP * w.period_s
    assert PUSHED_STEP + 1 <= w.num_steps
    for phase in PHASES:
        for direction in (90.0, 225.0):
            scenario, t, impulse = walking_push_scenario(gait, direction, phase, feedback)
            assert t == pytest.approx(step_start + phase * w.period_s)
            assert t + PUSH_DURATION_S < step_start + w.period_s
            assert scenario.duration_s == max(base.duration_s, t + AFTER_PUSH_S) >= t + AFTER_PUSH_S
            assert impulse == pytest.approx(target_impulse(direction))
            force = np.array(scenario.push.force_n)
            assert np.linalg.norm(force) * PUSH_DURATION_S == pytest.approx(impulse)
            a = np.radians(direction)
            assert force[:2] / np.linalg.norm(force) == pytest.approx([np.cos(a), np.sin(a)], abs=1e-12)
            assert force[2] == 0.0 and scenario.compensator.feedback is feedback
            assert scenario.walking == w  # the walk itself is the shipped one


def _row(gait, d, p, fb, fell):
    return {"gait": gait, "direction_deg": d, "phase": p, "feedback": fb, "fell": fell}


def test_the_walking_summary_counts_and_compares_case_by_case():
    rows = [_row("a", 0.0, 0.0, True, False), _row("a", 0.0, 0.0, False, True),
            _row("a", 90.0, 0.0, True, False), _row("a", 90.0, 0.0, False, False),
            _row("b", 0.0, 0.5, True, True), _row("b", 0.0, 0.5, False, True)]
    out = walking_push_summary(rows)
    assert out["a"] == {"feedback": {"survived": 2, "runs": 2}, "no_feedback": {"survived": 1, "runs": 2}}
    assert out["b"] == {"feedback": {"survived": 0, "runs": 1}, "no_feedback": {"survived": 0, "runs": 1}}
    assert out["all"]["feedback"] == {"survived": 2, "runs": 3}
    assert out["feedback_survives_where_open_loop_does"]
    # The open loop survives a push the feedback falls from: the case decides, not the count.
    rows[2]["fell"] = True
    rows[4]["fell"] = False
    out = walking_push_summary(rows)
    assert out["all"]["feedback"]["survived"] == 2 and out["feedback_survives_where_open_loop_does"] is False
    # Nothing run both ways: no comparison to make.
    assert walking_push_summary([r for r in rows if r["feedback"]])["feedback_survives_where_open_loop_does"] is None


def test_the_bench_refuses_an_unknown_walk_before_it_runs_anything(monkeypatch):
    import handwalk.bench_balance as bb

    def never(*args, **kwargs):
        raise AssertionError("ran before checking the gaits")

    monkeypatch.setattr(bb, "_run_all", never)
    with pytest.raises(ValueError, match="walk_nowhere"):
        bb.balance_bench(None, walking_gaits=("walk_forward", "walk_nowhere"))


@pytest.mark.parametrize("threshold,target", [(17.3, 19.0), (31.0, 19.0), (0.4, 15.0), (45.0, 18.0)])
def test_a_monotone_cell_survives_what_the_bisection_finds_and_is_confirmed_below(threshold, target):
    """Survival monotone in the impulse (every push below ``threshold``
    survived): the search returns the bisection's largest survival, which
    lies within the last bracket of the threshold, having run the three
    impulses 1 N·s below it, all survived."""
    from handwalk.bench_balance import survival_search

    survived, fell, bisection, checks = survival_search(lambda i: i >= threshold, target, probes=5)
    runs = bisection + checks
    assert len(bisection) == 5 and bisection[0][0] == target and len({i for i, _ in runs}) == len(runs)
    assert survived == max((i for i, f in bisection if not f), default=0.0)
    assert survived < threshold and (fell is None or fell >= threshold)
    if fell is not None:
        assert fell - survived <= 2.0 * target / 2 ** 4 + 1e-9  # the bracket after five probes
    assert all(not f for _, f in checks)
    assert [i for i, _ in checks] == [round(survived - k, 3) for k in (1, 2, 3) if survived - k > 0.0]


def test_an_island_above_a_fall_does_not_count():
    """A synthetic cell shaped like the open loop's at 45° and phase 0
    (docs/measurements.md): survived up to 33.5 N·s, fell up to 35.5,
    survived again up to 38.5. The bisection lands on the island (36.81);
    the check below it finds a fall at 34.81, and the survival is the
    largest survived probe under the falls, once it is confirmed too."""
    from handwalk.bench_balance import survival_search

    def fell(i):
        return 33.5 < i < 35.5 or i >= 38.5

    survived, smallest_fall, bisection, checks = survival_search(fell, 19.0, probes=5)
    assert max(i for i, f in bisection if not f) == pytest.approx(36.812)
    assert survived == 33.25 and [i for i, _ in checks] == [35.812, 34.812, 32.25, 31.25, 30.25]
    assert smallest_fall == 34.812


def test_a_cell_that_falls_at_every_probe_survives_nothing():
    from handwalk.bench_balance import survival_search

    survived, fell, bisection, checks = survival_search(lambda i: True, 15.0, probes=4)
    assert survived == 0.0 and fell == min(i for i, _ in bisection) and len(bisection) == 4 and checks == []


def test_the_search_runs_no_push_of_zero_and_wants_a_positive_target():
    """Near zero the check below a survival stops at the smallest positive
    impulse (no push of 0 N·s is run), and a first probe of 0 or less is an
    error."""
    from handwalk.bench_balance import survival_search

    seen = []
    survived, _, _, checks = survival_search(lambda i: seen.append(i) or i >= 1.2, 0.9, probes=1,
                                             confirm_step=0.3)
    assert all(i > 0.0 for i in seen) and survived == pytest.approx(0.9)
    assert [i for i, _ in checks] == [0.6, 0.3]  # the third, 0.9 − 3 × 0.3, is no push
    for target in (0.0, -10.0):
        with pytest.raises(ValueError):
            survival_search(lambda i: False, target)
