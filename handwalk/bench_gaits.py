"""Robustness benchmarks of the walking core outside the shipped scenarios:
any hand point, and the whole gait range.

- ``hand_grid``: the fixed-hand experiment (stepping in place, as
  ``fixed_hand``) with the right hand, the left hand or both commanded from
  t = 0 to each corner and face centre of a box of ±6 cm around the nominal
  hand point, and with the hands' yaw turned ±20°. The command jumps there
  at t = 0 and the jump filter brings the hands over
  (:mod:`handwalk.walking.hand_filter`).
- ``gaits``: footstep-list walks across the gait range, step periods 0.6 to
  1.2 s, strides 0.25 m forward and 0.15 m back, side steps of 0.1 m and
  turns of 20° per step, the hands carried along the walking frame.

One row per case: fell, steps (and the estimator's count beside it where
the metrics give both), IK emergencies, and each hand's error RMS and p2p
(mm, ground truth against the command the controllers hold it at).
"""

from __future__ import annotations

import dataclasses
import itertools

#: Half-size of the hand-point box (m).
HAND_BOX_M = 0.06
#: Yaw turns of the hand (deg).
HAND_YAWS_DEG = (20.0, -20.0)
#: Which hands each hand-grid point is applied to.
HAND_SETS = (("r",), ("l",), ("l", "r"))
#: Steps of each hand-grid walk (in place, at fixed_hand's period).
HAND_GRID_STEPS = 2

#: The hand-grid target: every case walks with no fall, no IK emergency and
#: a hand p2p at most this (mm); the same for the gaits.
HAND_P2P_TARGET_MM = 5.0


def hand_grid_points(half: float = HAND_BOX_M) -> list[tuple[float, float, float]]:
    """The 8 corners and 6 face centres of the box ±``half`` (m)."""
    corners = [tuple(c) for c in itertools.product((-half, half), repeat=3)]
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = [0.0, 0.0, 0.0]
            p[axis] = sign * half
            faces.append(tuple(p))
    return corners + faces


def hand_grid_cases(half: float = HAND_BOX_M, hand_sets=HAND_SETS, yaws_deg=HAND_YAWS_DEG) -> list[dict]:
    """Every hand-grid case: ``{"moving", "offset_m", "yaw_deg"}``."""
    cases = [{"moving": list(m), "offset_m": list(p), "yaw_deg": 0.0}
             for m in hand_sets for p in hand_grid_points(half)]
    cases += [{"moving": list(m), "offset_m": [0.0, 0.0, 0.0], "yaw_deg": y} for m in hand_sets for y in yaws_deg]
    return cases


def hand_grid_scenario(case: dict, steps: int = HAND_GRID_STEPS):
    """``fixed_hand`` shortened to ``steps`` steps with the hands of
    ``case`` displaced and turned from t = 0; no recording, with the
    file's (realistic, default) sensor noise."""
    from handwalk.model.robot import diagrams_dir
    from handwalk.scenarios.schema import load_scenario, validate

    base = load_scenario(diagrams_dir() / "fixed_hand.yaml")
    w = base.walking
    hand = dataclasses.replace(base.hand_command, kind="fixed", moving=list(case["moving"]),
                               offset_m=list(case["offset_m"]), yaw_deg=float(case["yaw_deg"]))
    walking = dataclasses.replace(w, num_steps=steps)
    s = dataclasses.replace(
        base,
        name=f"{base.name}_grid",
        duration_s=w.start_s + steps * w.period_s + 0.8,
        hand_command=hand,
        walking=walking,
        recording=dataclasses.replace(base.recording, enabled=False),
    )
    validate(s)
    return s


def outcome_row(metrics: dict) -> dict:
    """What a robustness table reports of one run's metrics."""
    row = {
        "fell": metrics["fell"],
        **({"fall_time_s": metrics["fall_time_s"]} if "fall_time_s" in metrics else {}),
        "steps": metrics["steps"],
        **({"estimated_steps": metrics["estimated_steps"]} if "estimated_steps" in metrics else {}),
        "ik_emergencies": metrics["ik_emergencies"],
    }
    for side in ("right", "left"):
        e = metrics["hand_error_mm"][side]
        row[f"hand_{side}_rms_mm"] = round(e["rms"], 3)
        row[f"hand_{side}_p2p_mm"] = round(e["p2p"], 3)
    row["meets_target"] = (not row["fell"] and row["ik_emergencies"] == 0
                           and max(row["hand_right_p2p_mm"], row["hand_left_p2p_mm"]) <= HAND_P2P_TARGET_MM)
    return row


def _run(scenario) -> dict:
    from handwalk.scenarios.run import run_scenario

    return run_scenario(scenario, out_dir=None, record=False).metrics


def hand_grid(cases=None, steps: int = HAND_GRID_STEPS) -> dict:
    """The ``robustness.hand_grid`` table."""
    cases = hand_grid_cases() if cases is None else cases
    rows = []
    noise = None
    for case in cases:
        s = hand_grid_scenario(case, steps)
        noise = dataclasses.asdict(s.sensor_noise)
        rows.append({**case, "planned_steps": steps, **outcome_row(_run(s))})
    return {
        "base": "fixed_hand",
        "box_half_m": HAND_BOX_M,
        "sensor_noise": noise,
        "rows": rows,
        "all_meet_target": all(r["meets_target"] for r in rows),
    }


#: The gaits of the ``gaits`` table: overrides of the walking block (and, for
#: the shipped walks, the scenario file itself). The hands follow the walking
#: frame in every case.
GAITS = {
    "walk_fast": {"file": "walk_fast"},
    "walk_side": {"file": "walk_side"},
    "walk_turn": {"file": "walk_turn"},
    "period_0.6_forward_0.15": {"period_s": 0.6, "step_length_m": 0.15},
    "period_1.2_forward_0.2": {"period_s": 1.2, "step_length_m": 0.2},
    "forward_0.25": {"step_length_m": 0.25},
    "backward_0.15": {"step_length_m": -0.15},
    "side_right_0.1": {"lateral_step_m": -0.1, "first_swing": "r"},
    "turn_right_20": {"step_length_m": 0.1, "turn_deg": -20.0, "first_swing": "r"},
    "turn_in_place_20": {"turn_deg": 20.0, "first_swing": "l"},
}
#: Steps of each gait-table walk that is not a shipped file.
GAIT_STEPS = 6


def gait_scenario(name: str, spec: dict, steps: int = GAIT_STEPS):
    """The scenario of one ``GAITS`` entry: its file, or ``walk_forward``
    with the walking block overridden and the hands following the walk."""
    from handwalk.model.robot import diagrams_dir
    from handwalk.scenarios.schema import load_scenario, validate

    if "file" in spec:
        s = load_scenario(diagrams_dir() / f"{spec['file']}.yaml")
    else:
        base = load_scenario(diagrams_dir() / "walk_forward.yaml")
        overrides = {"step_length_m": 0.0, **spec, "num_steps": steps}
        walking = dataclasses.replace(base.walking, **overrides)
        s = dataclasses.replace(
            base,
            name=name,
            duration_s=walking.start_s + steps * walking.period_s + 1.0,
            hand_command=dataclasses.replace(base.hand_command, kind="follow_walk"),
            walking=walking,
        )
    s = dataclasses.replace(s, recording=dataclasses.replace(s.recording, enabled=False))
    validate(s)
    return s


def gaits(names=None) -> dict:
    """The ``robustness.gaits`` table."""
    rows = []
    noise = {}
    for name in (GAITS if names is None else names):
        s = gait_scenario(name, GAITS[name])
        noise[name] = dataclasses.asdict(s.sensor_noise)
        w = s.walking
        m = _run(s)
        rows.append({
            "gait": name,
            "period_s": w.period_s,
            "step_length_m": w.step_length_m,
            "lateral_step_m": w.lateral_step_m,
            "turn_deg": w.turn_deg,
            "planned_steps": w.num_steps,
            "hands": s.hand_command.kind,
            **outcome_row(m),
            # Where a hand error comes from: the dead reckoning's error, and
            # the hands measured through it (encoders and the estimate).
            "estimator_error_mm_p2p": round(m["estimator_error_mm"]["p2p"], 2),
            "hand_encoder_p2p_mm": round(max(m["hand_error_encoder_mm"][k]["p2p"] for k in ("left", "right")), 2),
            "pattern_arm_ik_failures": m.get("pattern_arm_ik_failures"),
            "pattern_generation_failures": m.get("pattern_generation_failures", 0),
        })
    # Every gait runs with its file's sensor noise: name it once if all agree.
    levels = list(noise.values())
    same = all(n == levels[0] for n in levels)
    return {"sensor_noise": levels[0] if same and levels else noise, "rows": rows,
            "all_meet_target": all(r["meets_target"] for r in rows)}


def run_gait_bench() -> dict:
    """Both tables, as bench.json's ``robustness`` entries."""
    return {"hand_grid": hand_grid(), "gaits": gaits()}
