"""``handwalk sweep``: sweep files, variants, and runs on a Dask cluster.

The runs are ``stand`` cut to 0.15 s: long enough for the whole Diagram to
run, short enough for a test.
"""

import json
import math

import numpy as np
import pytest

from handwalk import cli
from handwalk.sweep import (
    apply_overrides,
    expand,
    load_sweep,
    parse_sweep,
    resolve_sweep,
    run_sweep,
    run_variant,
    sweeps_dir,
    variant_id,
)
from handwalk.sweep_report import boundary, survived_impulse_by_direction
from handwalk.scenarios.schema import load_scenario
from handwalk.model.robot import diagrams_dir

#: Metrics that time the run rather than describe it.
TIMING_KEYS = ("wall_time_s", "realtime_factor", "compensator_tick_us", "pattern_generation_ms")

SHORT = {"duration_s": 0.15, "settle_s": 0.05}


def _short_sweep(axes: dict, **extra):
    return parse_sweep({"name": "short", "base": "stand", "set": dict(SHORT), "axes": axes, **extra}, source="short.yaml")


def _physical(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in TIMING_KEYS}


@pytest.fixture(scope="module")
def cluster():
    """Two worker processes of one thread each, configured as ``handwalk
    sweep``'s own LocalCluster is (a task whose worker dies is failed at
    once; no task waits on a worker)."""
    import dask
    from distributed import LocalCluster

    from handwalk.sweep import CLUSTER_CONFIG

    with dask.config.set(CLUSTER_CONFIG):
        c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    yield c
    c.close()


# -- sweep files and variants (no simulation) -------------------------------


def test_shipped_sweeps_expand_to_valid_variants():
    names = sorted(p.stem for p in sweeps_dir().glob("*.yaml"))
    assert {"pushes", "hand_points", "model_errors", "noise_seeds"} <= set(names)
    counts = {n: len(expand(load_sweep(resolve_sweep(n)))) for n in names}
    assert counts["pushes"] == 6 * 8 * 4 * 2
    assert counts["hand_points"] == 5 * 5 * 3
    assert counts["model_errors"] == 60 * 2
    assert counts["noise_seeds"] == 20


@pytest.mark.parametrize("direction_deg", [0.0, 45.0, 90.0, 135.0, 180.0, 250.0, 315.0])
@pytest.mark.parametrize("impulse_ns", [5.0, 17.5])
def test_derived_push_keys_give_the_impulse_direction_and_time(direction_deg, impulse_ns):
    base = load_scenario(diagrams_dir() / "fixed_hand.yaml")
    step, phase, duration = 2, 0.3, 0.08
    s = apply_overrides(base, {"push.duration_s": duration, "push.impulse_ns": impulse_ns,
                               "push.direction_deg": direction_deg, "push.step": step, "push.phase": phase})
    f = np.asarray(s.push.force_n)
    assert f[2] == 0.0
    assert math.isclose(np.linalg.norm(f) * s.push.duration_s, impulse_ns, rel_tol=1e-12)
    angle = math.degrees(math.atan2(f[1], f[0])) % 360.0
    assert math.isclose(angle, direction_deg, abs_tol=1e-9) or math.isclose(angle, direction_deg % 360.0, abs_tol=1e-9)
    w = base.walking
    assert math.isclose(s.push.time_s, w.start_s + (step + phase) * w.period_s, rel_tol=1e-12)
    assert base.push is None  # the base is not changed


def test_overrides_set_nested_keys_and_list_elements():
    base = load_scenario(diagrams_dir() / "stand.yaml")
    s = apply_overrides(base, {"hand_command.offset_m.1": 0.03, "model_error.gain_scale": 2,
                               "hand_command.emergency.r": "limp", "seed": 7})
    assert s.hand_command.offset_m == [0.0, 0.03, 0.0]
    assert s.model_error.gain_scale == 2.0 and isinstance(s.model_error.gain_scale, float)
    assert s.hand_command.emergency["r"] == "limp" and s.seed == 7
    assert variant_id(s) != variant_id(base)
    assert variant_id(s) == variant_id(apply_overrides(base, {"seed": 7, "model_error.gain_scale": 2.0,
                                                              "hand_command.offset_m.1": 0.03,
                                                              "hand_command.emergency.r": "limp"}))


def test_random_samples_are_seeded_and_within_their_distributions():
    def sample(seed):
        spec = parse_sweep({"base": "stand", "set": dict(SHORT), "random": {"samples": 25, "seed": seed, "axes": {
            "model_error.mass_scale": {"uniform": [0.8, 1.2]},
            "model_error.com_offset.0": {"normal": [0.0, 0.01]},
            "seed": {"integers": [3, 9]},
            "hand_command.emergency.r": {"choice": ["release", "limp"]},
        }}}, source="random.yaml")
        return expand(spec)

    a, b, c = sample(5), sample(5), sample(6)
    assert [v.id for v in a] == [v.id for v in b]
    assert [v.id for v in a] != [v.id for v in c]
    assert all(0.8 <= v.scenario.model_error.mass_scale <= 1.2 for v in a)
    assert all(3 <= v.scenario.seed <= 9 and isinstance(v.scenario.seed, int) for v in a)
    assert {v.scenario.hand_command.emergency["r"] for v in a} == {"release", "limp"}


BAD_SWEEPS = [
    ("axes:\n  model_error.mas_scale: [1.0, 1.1]\n", "model_error.mas_scale"),
    ("axes:\n  model_error.mass_scale: [1.0, 9.0]\n", "model_error.mass_scale"),
    ("axes:\n  compensator.feedback: [1.5]\n", "compensator.feedback"),
    ("axes:\n  push.phase: [0.5, 1.5]\n", "push.phase"),
    ("axes:\n  hand_command.offset_m.3: [0.1]\n", "hand_command.offset_m.3"),
    ("axes:\n  seed: {start: 0, stop: 3}\n", "seed"),
    ("random:\n  samples: 3\n  axes:\n    model_error.gain_scale: {gauss: [1, 2]}\n", "model_error.gain_scale"),
]


@pytest.mark.parametrize("body,key", BAD_SWEEPS)
def test_a_bad_axis_fails_with_exit_2_and_one_line_naming_it(tmp_path, capsys, body, key):
    path = tmp_path / "bad.yaml"
    path.write_text("base: stand\nset: {duration_s: 0.3, settle_s: 0.1}\n" + body)
    out = tmp_path / "out"
    assert cli.main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err and err.startswith("handwalk: error: bad.yaml")
    assert not out.exists()  # nothing ran, nothing was written


def test_no_workers_and_no_sweep_file_fail_with_exit_2(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["sweep", "pushes", "--out", str(out), "--workers", "0"]) == 2
    assert cli.main(["sweep", "no_such_sweep", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "--workers" in err[0] and "no_such_sweep" in err[1]
    assert not out.exists()


def test_boundary_is_where_falls_begin_on_either_side_of_the_reference():
    rates = [0.0, 0.5, 1.0, 1.0, 1.0, 0.75, 0.0]
    groups = [{"value": float(v), "success_rate": r} for v, r in zip(range(-2, 5), rates)]
    b = boundary(groups, reference=0.2)
    assert b == {"reference": 0.0, "all_survive": [0.0, 2.0], "falls_begin_below": -1.0, "falls_begin_above": 3.0}
    assert boundary(groups, reference=-2.0)["falls_at_reference"]


def test_survived_impulse_is_the_largest_before_the_first_fall():
    def record(fell):
        return {"status": "ok", "metrics": {"fell": fell, "ik_emergencies": 0}}

    # Direction 0: 10 and 20 survive, 30 falls, 40 survives (luck, not margin).
    pairs = [({"push.direction_deg": 0, "push.impulse_ns": i}, record(f)) for i, f in
             ((10.0, False), (20.0, False), (30.0, True), (40.0, False))]
    pairs += [({"push.direction_deg": 90, "push.impulse_ns": 10.0}, record(True)),
              ({"push.direction_deg": 90, "push.impulse_ns": 20.0}, {"status": "failed", "metrics": None})]
    m = survived_impulse_by_direction(pairs)
    assert m[0] == {"survived_up_to_ns": 20.0, "first_fall_ns": 30.0,
                    "held_hands_up_to_ns": 20.0, "first_lost_hands_ns": 30.0}
    assert m[90] == {"survived_up_to_ns": 0.0, "first_fall_ns": 10.0,
                     "held_hands_up_to_ns": 0.0, "first_lost_hands_ns": 10.0}


def test_held_hands_is_survival_without_an_arm_emergency():
    """A run that stays up by letting an arm go (an IK emergency) survives
    but does not hold its hands: the held impulse stops below it, the
    survived one does not."""

    def record(fell, emergencies):
        return {"status": "ok", "metrics": {"fell": fell, "ik_emergencies": emergencies}}

    pairs = [({"push.direction_deg": 0, "push.impulse_ns": i}, record(f, e)) for i, f, e in
             ((10.0, False, 0), (20.0, False, 2), (30.0, False, 0), (40.0, True, 3))]
    m = survived_impulse_by_direction(pairs)[0]
    assert (m["survived_up_to_ns"], m["first_fall_ns"]) == (30.0, 40.0)
    assert (m["held_hands_up_to_ns"], m["first_lost_hands_ns"]) == (10.0, 20.0)


def test_summary_of_a_random_sweep_bins_its_axis_and_finds_where_falls_begin():
    """Made-up outcomes: the robot falls exactly when the mass is scaled by
    more than 1.1, and only without feedback."""
    from handwalk.sweep_report import summarize

    spec = parse_sweep({"base": "stand", "set": dict(SHORT), "axes": {"compensator.feedback": [True, False]},
                        "random": {"samples": 40, "seed": 3,
                                   "axes": {"model_error.mass_scale": {"uniform": [0.8, 1.3]}}}}, source="r.yaml")
    variants = expand(spec)
    records = {}
    for v in variants:
        fell = v.params["model_error.mass_scale"] > 1.1 and not v.params["compensator.feedback"]
        records[v.id] = {"status": "ok", "metrics": {"fell": fell}}
    summary = summarize(spec, variants, records)
    assert summary["ran"] == 80 and summary["survived"] == 80 - sum(r["metrics"]["fell"] for r in records.values())
    off = summary["split_by"]["compensator.feedback"]["false"]["model_error.mass_scale"]
    on = summary["split_by"]["compensator.feedback"]["true"]["model_error.mass_scale"]
    assert len(off["groups"]) == 8 and sum(g["runs"] for g in off["groups"]) == 40
    for g in off["groups"]:
        lo, hi = g["bin"]
        assert g["success_rate"] == (1.0 if hi <= 1.1 else 0.0 if lo > 1.1 else g["success_rate"])
    # The base's mass scale is 1: every run survives from there up to the
    # bin holding 1.1, and falls begin in the next one.
    b = off["boundary"]
    assert b["all_survive"][0] == off["groups"][0]["value"] and b["falls_begin_below"] is None
    above = next(g for g in off["groups"] if g["value"] == b["falls_begin_above"])
    assert above["bin"][1] > 1.1 and above["success_rate"] < 1.0
    assert on["boundary"]["falls_begin_above"] is None and on["boundary"]["falls_begin_below"] is None


# -- runs on a cluster ------------------------------------------------------


def test_a_sweep_on_two_workers_matches_the_runs_one_by_one_and_survives_failures(cluster, tmp_path):
    """Four variants on two workers, one of which raises: the others' metrics
    equal the same runs one by one, and the raising one is recorded as
    failed. Then that one is rerun (``retry_failed``) and takes its worker
    down: recorded as failed (KilledWorker), and the sweep ends normally.
    (The worker is killed with only that task on the cluster: Dask fails
    every task a dying worker held, so a run sharing the worker would be
    lost with it.)"""
    spec = _short_sweep({"hand_command.offset_m.0": [0.0, 0.02], "hand_command.offset_m.2": [0.0, 0.02]})
    variants = expand(spec)
    assert len(variants) == 4
    faulty = variants[1].id
    outcome = run_sweep(spec, tmp_path, scheduler=cluster.scheduler_address, progress=False,
                        faults={faulty: "raise"})
    assert sorted(outcome.ran) == sorted(v.id for v in variants) and outcome.skipped == []
    assert outcome.records[faulty]["status"] == "failed" and "fault injected" in outcome.records[faulty]["error"]
    for v in (variants[0], variants[2], variants[3]):
        stored = json.loads((tmp_path / "runs" / f"{v.id}.json").read_text())
        assert stored["status"] == "ok" and stored["params"] == v.params
        assert _physical(stored["metrics"]) == _physical(json.loads(json.dumps(run_variant(v.scenario))))
    again = run_sweep(spec, tmp_path, scheduler=cluster.scheduler_address, progress=False,
                      retry_failed=True, faults={faulty: "exit"})
    assert again.ran == [faulty] and len(again.skipped) == 3
    assert again.records[faulty]["status"] == "failed" and "KilledWorker" in again.records[faulty]["error"]
    rows = (tmp_path / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 and rows[0].startswith("id,status,hand_command.offset_m.0,hand_command.offset_m.2")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["errors"] == 1
    assert (tmp_path / "success.png").stat().st_size > 0


def test_a_resumed_sweep_runs_only_what_is_missing(cluster, tmp_path):
    spec = _short_sweep({"hand_command.offset_m.1": [0.0, 0.02]})
    kept, failing = expand(spec)
    first = run_sweep(spec, tmp_path, scheduler=cluster.scheduler_address, progress=False, faults={failing.id: "raise"})
    assert sorted(first.ran) == sorted([kept.id, failing.id])
    kept_file = tmp_path / "runs" / f"{kept.id}.json"
    kept_bytes = kept_file.read_bytes()
    # Everything has a result (one failed): nothing runs, nothing changes.
    again = run_sweep(spec, tmp_path, scheduler="tcp://127.0.0.1:1", progress=False)  # no cluster needed
    assert again.ran == [] and sorted(again.skipped) == sorted([kept.id, failing.id])
    assert kept_file.read_bytes() == kept_bytes
    assert again.records[failing.id]["status"] == "failed"
    # A lost result runs again; with retry_failed, so does the failed run.
    kept_file.unlink()
    retried = run_sweep(spec, tmp_path, scheduler=cluster.scheduler_address, progress=False, retry_failed=True)
    assert sorted(retried.ran) == sorted([kept.id, failing.id])
    assert all(retried.records[v]["status"] == "ok" for v in (kept.id, failing.id))
    assert _physical(json.loads(kept_bytes)["metrics"]) == _physical(retried.records[kept.id]["metrics"])
