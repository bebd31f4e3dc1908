"""The balance bench: pushes, softer and heavier robots, and the CoP margin,
with the compensator's feedback on and off.

All but the last item is stepping in place with the right hand fixed in
world (``fixed_hand``). Each figure comes from independent runs: one run is
one call of :func:`push_run`, :func:`walk_run` or :func:`walking_push_run`
on plain arguments, returning a JSON-able dict, so that a sweep can hand
the runs to parallel workers. The bisection of one (direction, phase,
setting) cell is sequential; the cells are independent (:func:`push_cells`).

Push directions are world axes: 0° along world +x (the robot's forward
where it starts), 90° along +y (its left).

- **Pushes**: a 0.1 s constant force on the torso in each of 8 directions
  (0° forward, 90° to the left), at 4 phases of the step cycle (fractions of
  the step period after a step's start, the start being the beginning of its
  double support), bisected on the impulse (N·s): the largest impulse
  survived (no fall within :data:`AFTER_PUSH_S`) with the
  :data:`CONFIRM_PROBES` impulses below it survived too
  (:func:`survival_search`).
- **Servo and mass ranges**: 10 steps with every servo's gains, or every
  link's mass, scaled.
- **CoP margin**: the true CoP's distance inside the support polygon (mm),
  at touchdowns (the :data:`TOUCHDOWN_WINDOW_S` after a foot lands) and in
  single support, separately, of every walk run.
- **Pushes while walking**: the shipped walks of :data:`WALKING_GAITS`
  (forward, sideways, turning), each pushed once at each direction's target
  impulse, at the same 4 phases of the same step, and run to the walk's
  end (:func:`walking_push_run`): the stepping-in-place targets, asked of a
  robot that is going somewhere. The directions stay world axes: by the
  pushed step ``walk_turn`` has taken two of its 20° turns, and ``walk_side`` and
  ``walk_turn`` swing their left foot first, so in the pushed step they
  stand on the foot that ``fixed_hand`` swings.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from handwalk.util.atomic import save_figure, write_json

#: Push directions (deg): 0 forward (+x), 90 to the left (+y).
DIRECTIONS_DEG = (0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0)
#: Push times as fractions of the step period after the start of a step.
PHASES = (0.0, 0.25, 0.5, 0.75)
#: The step whose cycle is pushed (0-based); its predecessors settle the gait.
PUSHED_STEP = 2
PUSH_DURATION_S = 0.1
#: How long after the push a run goes on; a robot still up then survived.
AFTER_PUSH_S = 2.5
#: The targets (N·s): forward, backward, sideways; an ellipse in between.
TARGET_FORWARD, TARGET_BACKWARD, TARGET_SIDEWAYS = 30.0, 25.0, 15.0
#: The servo-gain and mass scales walked.
GAIN_SCALES = (0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.5, 2.0)
MASS_SCALES = (0.8, 0.9, 1.0, 1.1, 1.2)
#: The CoP margin counts as "at touchdown" for this long after a landing (s).
TOUCHDOWN_WINDOW_S = 0.1
#: The shipped walks pushed while walking (scenario names under diagrams/).
WALKING_GAITS = ("walk_forward", "walk_side", "walk_turn")


def target_impulse(direction_deg: float) -> float:
    """The target impulse (N·s) in a direction: the ellipse through the
    forward or backward target on x and the sideways target on y."""
    a = math.radians(direction_deg)
    along = TARGET_FORWARD if math.cos(a) >= 0.0 else TARGET_BACKWARD
    return 1.0 / math.hypot(math.cos(a) / along, math.sin(a) / TARGET_SIDEWAYS)


def _scenario_path(name: str) -> Path:
    """The file of the shipped scenario ``name`` (under diagrams/)."""
    from handwalk.model.robot import diagrams_dir

    return diagrams_dir() / f"{name}.yaml"


def _base(name: str = "fixed_hand"):
    """The shipped scenario ``name`` (under diagrams/)."""
    from handwalk.scenarios.schema import load_scenario

    return load_scenario(_scenario_path(name))


def push_time(phase: float, base=None) -> float:
    """The push's start (s) at ``phase`` of step :data:`PUSHED_STEP`'s cycle."""
    w = (base or _base()).walking
    return w.start_s + (PUSHED_STEP + phase) * w.period_s


def _with_feedback(scenario, feedback: bool):
    c = dataclasses.replace(scenario.compensator, feedback=feedback)
    return dataclasses.replace(scenario, compensator=c)


def cop_margins_mm(series: dict) -> dict:
    """The true CoP's smallest margin inside the support polygon (mm), at
    touchdowns and in single support, from a run's series (ground truth);
    ``None`` where no sample falls in that class."""
    from handwalk.systems.contact_monitor import FOOT_COLUMN, FOOT_SUPPORT_N

    t, contact, margin = series["t_contact"], series["contact"], series["support_margin"]
    loaded = np.column_stack([contact[:, FOOT_COLUMN[s]] > FOOT_SUPPORT_N for s in "lr"])
    single = loaded.sum(axis=1) == 1
    landing = np.zeros(len(t), dtype=bool)
    for k in range(2):
        for i in np.nonzero(loaded[1:, k] & ~loaded[:-1, k])[0] + 1:
            landing |= (t >= t[i]) & (t < t[i] + TOUCHDOWN_WINDOW_S)
    out = {}
    for name, mask in (("touchdown", landing), ("single_support", single & ~landing)):
        m = margin[mask & np.isfinite(margin)]
        out[name] = round(float(m.min()) * 1e3, 2) if len(m) else None
    return out


def _outcome(scenario, after_s: float | None = None) -> dict:
    """Runs ``scenario`` (no recording): fall, steps, the hand error, the CoP
    margins and, after ``after_s`` (s) if given, the three after-push
    figures of :func:`after_push_errors_mm`."""
    from handwalk.scenarios.run import run_scenario
    from handwalk.scenarios.schema import validate

    validate(scenario)
    result = run_scenario(scenario, out_dir=None, record=False)
    m, series = result.metrics, result.series
    out = {
        "fell": m["fell"],
        **({"fall_time_s": m["fall_time_s"]} if "fall_time_s" in m else {}),
        "steps": m["steps"],
        "hand_error_right_mm": {k: round(v, 2) for k, v in m["hand_error_mm"]["right"].items()},
        "cop_margin_mm": cop_margins_mm(series),
    }
    if after_s is not None and not m["fell"]:
        keep = series["t"] >= after_s
        out.update(after_push_errors_mm(series, keep))
    return out


def after_push_errors_mm(series: dict, keep: np.ndarray) -> dict:
    """The right hand's error after a push (mm: RMS, max, p2p) three ways,
    from a run's series over the samples ``keep``, named as metrics.json
    names the same figures over the whole run with ``_after_push``:

    - ``hand_error_after_push_mm``: the true hand against its input (ground
      truth), the figure the issue's 10 mm bound is on;
    - ``hand_error_encoder_after_push_mm``: the hand the controllers
      believe, from the encoders and the dead-reckoned torso, against its
      input: what the compensator holds;
    - ``estimator_error_after_push_mm``: the dead-reckoned torso
      position against the true one. The arms place the hand from that
      estimate, so its position error reaches the true hand as it is (the
      attitude's error adds its rotation of the arm), and a foot that slips
      after its pose was fixed leaves it for the rest of the run.
    """
    from handwalk.scenarios.metrics import error_stats_mm

    def rounded(commanded, actual):
        return {k: round(v, 2) for k, v in error_stats_mm(commanded[keep], actual[keep]).items()}

    return {
        "hand_error_after_push_mm": rounded(series["hand_cmd"]["r"], series["hand_true"]["r"]),
        "hand_error_encoder_after_push_mm": rounded(series["hand_cmd"]["r"], series["hand_encoder"]["r"]),
        "estimator_error_after_push_mm": rounded(series["p_WT"], series["p_WT_est"]),
    }


def _pushed(base, direction_deg: float, phase: float, impulse_n_s: float, feedback: bool,
            end_s: Callable[[float], float]):
    """``base`` with the feedback on or off, pushed at the torso for
    :data:`PUSH_DURATION_S` with ``impulse_n_s`` (N·s) in ``direction_deg``
    (world) at ``phase`` of step :data:`PUSHED_STEP`'s cycle, and ended at
    ``end_s(t_push)`` (s) for the push's start t_push (s); and t_push."""
    from handwalk.scenarios.schema import PushConfig

    t_push = push_time(phase, base)
    f = impulse_n_s / PUSH_DURATION_S
    a = math.radians(direction_deg)
    push = PushConfig(time_s=t_push, duration_s=PUSH_DURATION_S, force_n=[f * math.cos(a), f * math.sin(a), 0.0])
    return dataclasses.replace(_with_feedback(base, feedback), duration_s=end_s(t_push), push=push), t_push


def push_run(direction_deg: float, phase: float, impulse_n_s: float, feedback: bool) -> dict:
    """One pushed run: ``fixed_hand`` pushed at the torso for
    :data:`PUSH_DURATION_S` with ``impulse_n_s`` (N·s) in ``direction_deg``
    at ``phase`` of the step cycle, ended :data:`AFTER_PUSH_S` later."""
    scenario, t_push = _pushed(_base(), direction_deg, phase, impulse_n_s, feedback, lambda t: t + AFTER_PUSH_S)
    return {"impulse_n_s": impulse_n_s, "push_time_s": round(t_push, 3),
            **_outcome(scenario, after_s=t_push)}


def walking_push_scenario(gait: str, direction_deg: float, phase: float, feedback: bool):
    """The shipped walk ``gait`` (a scenario name, :data:`WALKING_GAITS`)
    pushed as :func:`push_run` pushes, with the direction's
    :func:`target_impulse`, and run to the walk's end (its own duration, or
    :data:`AFTER_PUSH_S` after the push if that is later); and the push's
    start (s) and impulse (N·s)."""
    base = _base(gait)
    impulse = target_impulse(direction_deg)
    scenario, t_push = _pushed(base, direction_deg, phase, impulse, feedback,
                               lambda t: max(base.duration_s, t + AFTER_PUSH_S))
    return scenario, t_push, impulse


def walking_push_run(gait: str, direction_deg: float, phase: float, feedback: bool) -> dict:
    """One push while walking (:func:`walking_push_scenario`). A walk that
    recovers from the push but falls some steps later counts as a fall."""
    scenario, t_push, impulse = walking_push_scenario(gait, direction_deg, phase, feedback)
    return {"gait": gait, "direction_deg": direction_deg, "phase": phase, "feedback": feedback,
            "impulse_n_s": round(impulse, 2), "push_time_s": round(t_push, 3),
            **_outcome(scenario, after_s=t_push)}


def walking_push_cells(gaits=WALKING_GAITS, directions=DIRECTIONS_DEG,
                       phases=PHASES) -> list[tuple[str, float, float, bool]]:
    """The independent runs of the pushes while walking: (gait, direction,
    phase, feedback), each gait's in :func:`push_cells`' order."""
    return [(g, *cell) for g in gaits for cell in push_cells(directions, phases)]


def walking_push_summary(rows: list[dict]) -> dict:
    """Per gait and overall, how many pushed walks survive with the feedback
    and without it, out of how many; and whether the feedback survives every
    push that the open loop survives (the same gait, direction and phase;
    None where no case was run both ways)."""
    def count(mine):
        return {"survived": sum(not r["fell"] for r in mine), "runs": len(mine)}

    out: dict = {}
    for gait in sorted({r["gait"] for r in rows}) + [None]:
        mine = [r for r in rows if gait is None or r["gait"] == gait]
        out[gait or "all"] = {key: count([r for r in mine if r["feedback"] == fb])
                              for key, fb in (("feedback", True), ("no_feedback", False))}
    by_case = {(r["gait"], r["direction_deg"], r["phase"], r["feedback"]): r["fell"] for r in rows}
    both = [case for (*case, fb) in by_case if not fb and (*case, True) in by_case]
    out["feedback_survives_where_open_loop_does"] = all(
        not by_case[(*case, True)] for case in both if not by_case[(*case, False)]) if both else None
    return out


#: A bisection's survival counts once the impulses below it, this far apart
#: (N·s) ...
CONFIRM_STEP_N_S = 1.0
#: ... this many of them, are survived too.
CONFIRM_PROBES = 3


def survival_search(fell, target: float, probes: int = 5, confirm_probes: int = CONFIRM_PROBES,
                    confirm_step: float = CONFIRM_STEP_N_S):
    """The largest impulse a cell survives, by bisection and then confirmed
    from below. ``fell(impulse)`` runs one push and says whether it fell.

    The bisection: the first probe is ``target`` (> 0), the bracket [0, 2 ×
    target], each probe halves it. It presumes survival monotone in the
    impulse, and near its limit a humanoid's is not: a push the robot
    survives can lie above one it falls from (an *island*). So a survival
    counts only once the ``confirm_probes`` positive impulses below it,
    ``confirm_step`` apart, are survived too; where one falls (they are run
    going down, and the first fall ends the check), the next candidate is
    the largest survived probe below that fall, confirmed the same way.
    Impulses are rounded to 1e-3 N·s, and none is run twice.

    Returns the confirmed survival (0 if none), the smallest impulse that
    fell (None if none did), and the (impulse, fell) of the bisection's
    probes and of the confirmation's, each in the order run.
    """
    if not target > 0.0:
        raise ValueError(f"the first probe must be a positive impulse, got {target}")
    if probes < 1:
        raise ValueError(f"probes must be >= 1, got {probes}")
    if confirm_probes < 0 or not confirm_step > 0.0:
        raise ValueError(f"confirm_probes must be >= 0 and confirm_step > 0, got {confirm_probes}, {confirm_step}")
    outcomes: dict[float, bool] = {}
    bisection, confirmation = [], []

    def run(impulse: float, into: list) -> bool:
        if impulse not in outcomes:
            outcomes[impulse] = bool(fell(impulse))
            into.append((impulse, outcomes[impulse]))
        return outcomes[impulse]

    low, high = 0.0, 2.0 * target
    probe = target
    for _ in range(probes):
        if run(round(probe, 3), bisection):
            high = probe
        else:
            low = probe
        probe = 0.5 * (low + high)

    def survived_below(limit: float) -> list[float]:
        return [i for i, f in outcomes.items() if not f and i < limit]

    first_fall = min((i for i, f in outcomes.items() if f), default=math.inf)
    candidates = survived_below(first_fall)
    confirmed = 0.0
    while candidates:
        candidate = max(candidates)
        below = (round(candidate - k * confirm_step, 3) for k in range(1, confirm_probes + 1))
        fall = next((i for i in below if i > 0.0 and run(i, confirmation)), None)  # the first, going down
        if fall is None:
            confirmed = candidate
            break
        candidates = survived_below(fall)
    smallest_fall = min((i for i, f in outcomes.items() if f), default=None)
    return confirmed, smallest_fall, bisection, confirmation


def survived_impulse(direction_deg: float, phase: float, feedback: bool, probes: int = 5) -> dict:
    """One cell's survival (:func:`survival_search`, the first probe at
    :func:`target_impulse`): the confirmed largest impulse survived and the
    smallest that fell, the bisection's own two (its largest survived probe
    below its smallest fall), and every run in the order run."""
    target = target_impulse(direction_deg)
    runs = []

    def fell(impulse: float) -> bool:
        outcome = push_run(direction_deg, phase, impulse, feedback)
        runs.append(outcome)
        return outcome["fell"]

    survived, smallest_fall, bisection, _ = survival_search(fell, target, probes)
    bisection_fall = min((i for i, f in bisection if f), default=None)
    ceiling = math.inf if bisection_fall is None else bisection_fall
    return {"direction_deg": direction_deg, "phase": phase, "feedback": feedback,
            "target_n_s": round(target, 2), "survived_n_s": survived, "fell_n_s": smallest_fall,
            "bisection_survived_n_s": max((i for i, f in bisection if not f and i < ceiling), default=0.0),
            "bisection_fell_n_s": bisection_fall, "bisection_runs": len(bisection), "runs": runs}


def push_cells(directions=DIRECTIONS_DEG, phases=PHASES) -> list[tuple[float, float, bool]]:
    """The independent cells of the push sweep: (direction, phase, feedback)."""
    return [(d, p, fb) for fb in (True, False) for p in phases for d in directions]


def walk_run(feedback: bool, gain_scale: float = 1.0, mass_scale: float = 1.0) -> dict:
    """``fixed_hand`` (10 steps) with the servo gains or the link masses
    scaled: whether it walked all its steps, and its CoP margins."""
    base = _with_feedback(_base(), feedback)
    error = dataclasses.replace(base.model_error, gain_scale=gain_scale, mass_scale=mass_scale)
    outcome = _outcome(dataclasses.replace(base, model_error=error))
    outcome["walked"] = not outcome["fell"] and outcome["steps"] >= base.walking.num_steps
    return {"gain_scale": gain_scale, "mass_scale": mass_scale, "feedback": feedback, **outcome}


def _range_walked(rows: list[dict], key: str) -> list[float] | None:
    """The contiguous range of ``key`` around 1.0 in which every run walked."""
    rows = sorted(rows, key=lambda r: r[key])
    values = [r[key] for r in rows]
    if 1.0 not in values:
        return None
    i = values.index(1.0)
    if not rows[i]["walked"]:
        return None
    lo = hi = i
    while lo > 0 and rows[lo - 1]["walked"]:
        lo -= 1
    while hi < len(rows) - 1 and rows[hi + 1]["walked"]:
        hi += 1
    return [values[lo], values[hi]]


def plot_survived(cells: list[dict], path: Path) -> Path:
    """Polar plot of the survived impulse against the push direction, one
    curve per phase, feedback on (solid) and off (dashed), with the targets."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6.5, 6.5))
    ax = fig.add_subplot(projection="polar")
    try:
        directions = sorted({c["direction_deg"] for c in cells})
        closed = directions + directions[:1]
        theta = np.radians(closed)
        ax.plot(np.radians(np.arange(0, 361, 5)), [target_impulse(a) for a in range(0, 361, 5)],
                color="0.5", lw=1.0, label="target")
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for k, phase in enumerate(sorted({c["phase"] for c in cells})):
            for feedback, style in ((True, "-"), (False, "--")):
                by_dir = {c["direction_deg"]: c["survived_n_s"] for c in cells
                          if c["phase"] == phase and c["feedback"] == feedback}
                if len(by_dir) != len(directions):
                    continue
                ax.plot(theta, [by_dir[d] for d in closed], style, marker="o", ms=3, color=colors[k % len(colors)],
                        label=f"phase {phase:g}, feedback {'on' if feedback else 'off'}")
        ax.set_theta_zero_location("N")  # forward up
        ax.set_title("largest push survived (N·s, 0.1 s), by direction\n0° forward, 90° left")
        ax.legend(loc="lower left", bbox_to_anchor=(-0.15, -0.22), fontsize=7, ncol=2)
        fig.tight_layout()
        return save_figure(path, fig)
    finally:
        plt.close(fig)


def balance_bench(
    out_dir: Path | None = None,
    directions=DIRECTIONS_DEG,
    phases=PHASES,
    probes: int = 5,
    gain_scales=GAIN_SCALES,
    mass_scales=MASS_SCALES,
    workers: int = 2,
    walking_gaits=WALKING_GAITS,
) -> dict:
    """The push sweep, the servo-gain and mass ranges, the CoP margins and
    the pushes while walking (in ``walking_gaits``, at ``directions`` and
    ``phases``), feedback on and off; with ``out_dir``, the polar plot
    ``pushes.png``.

    The cells' bisections, the walks and the pushed walks are independent
    runs: ``workers`` processes (a Dask LocalCluster, as for ``handwalk
    sweep``) run them side by side; 1 runs them here, one by one."""
    cell_args = push_cells(directions, phases)
    walk_args = [(fb, g, 1.0) for fb in (True, False) for g in gain_scales]
    walk_args += [(fb, 1.0, m) for fb in (True, False) for m in mass_scales]
    unknown = [g for g in walking_gaits if not _scenario_path(g).is_file()]
    if unknown:
        raise ValueError(f"no shipped walk named {', '.join(unknown)} (scenarios under diagrams/)")
    walking_args = walking_push_cells(walking_gaits, directions, phases)
    cells, walk_rows, walking_rows = _run_all(cell_args, probes, walk_args, workers, walking_args)

    def feedback_at_least_open_loop(key: str) -> bool:
        """Whether every cell's ``key`` with the feedback is at least the open loop's."""
        by_cell = {fb: {(c["direction_deg"], c["phase"]): c[key] for c in cells if c["feedback"] == fb}
                   for fb in (True, False)}
        return all(v >= by_cell[False][k] for k, v in by_cell[True].items() if k in by_cell[False])

    n_gain = 2 * len(gain_scales)
    walks = {"gain_scale": walk_rows[:n_gain], "mass_scale": walk_rows[n_gain:]}
    out: dict = {
        "scenario": "fixed_hand",
        "push_duration_s": PUSH_DURATION_S,
        "pushed_step": PUSHED_STEP,
        "probes_per_cell": probes,
        "confirm_probes": CONFIRM_PROBES,
        "confirm_step_n_s": CONFIRM_STEP_N_S,
        "pushes": cells,
        "feedback_at_least_open_loop": feedback_at_least_open_loop("survived_n_s"),
        # The same on the bisections alone, before their confirmation.
        "bisection_feedback_at_least_open_loop": feedback_at_least_open_loop("bisection_survived_n_s"),
        "feedback_meets_targets": all(
            c["survived_n_s"] >= c["target_n_s"] - 1e-9 for c in cells if c["feedback"]
        ),
        "walks": walks,
        "walking_pushes": {"gaits": list(walking_gaits), **walking_push_summary(walking_rows),
                           "runs": walking_rows},
    }
    for feedback in (True, False):
        key = "feedback" if feedback else "no_feedback"
        for name, rows in walks.items():
            mine = [r for r in rows if r["feedback"] == feedback]
            out[f"{key}_{name}_walked"] = _range_walked(mine, name)
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        plot_survived(cells, out_dir / "pushes.png")
    return out


def _run_all(cell_args, probes: int, walk_args, workers: int,
             walking_args=()) -> tuple[list[dict], list[dict], list[dict]]:
    """Every cell's :func:`survived_impulse`, every :func:`walk_run` and
    every :func:`walking_push_run`, in order, on ``workers`` processes (1:
    in this one)."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if workers == 1:
        return ([survived_impulse(d, p, fb, probes) for d, p, fb in cell_args],
                [walk_run(fb, gain_scale=g, mass_scale=m) for fb, g, m in walk_args],
                [walking_push_run(*a) for a in walking_args])
    from handwalk.sweep import dask_client

    with dask_client(workers, None) as (client, _):
        cells = client.map(survived_impulse, *zip(*cell_args), [probes] * len(cell_args), pure=False) \
            if cell_args else []
        walks = client.map(walk_run, *zip(*walk_args), pure=False) if walk_args else []
        walking = client.map(walking_push_run, *zip(*walking_args), pure=False) if walking_args else []
        return client.gather(cells), client.gather(walks), client.gather(walking)


if __name__ == "__main__":  # a reduced run: python -m handwalk.bench_balance OUT [directions] [phases] [probes] [gains] [masses] [gaits]
    import sys

    def _floats(k, default):
        return tuple(float(x) for x in sys.argv[k].split(",") if x) if len(sys.argv) > k else default

    out = Path(sys.argv[1])
    dirs, phs = _floats(2, DIRECTIONS_DEG), _floats(3, PHASES)
    n = int(sys.argv[4]) if len(sys.argv) > 4 else 5
    gains, masses = _floats(5, GAIN_SCALES), _floats(6, MASS_SCALES)
    gaits = tuple(x for x in sys.argv[7].split(",") if x) if len(sys.argv) > 7 else WALKING_GAITS
    write_json(out / "bench_balance.json", balance_bench(out, dirs, phs, n, gains, masses, walking_gaits=gaits))
