"""The report of a sweep: results.csv, summary.json and the plots.

A run *survives* if it ran and the robot did not fall. Success rates are
over the runs that ran (a failed run, one that raised or whose worker died,
is counted apart as an error). Along an ordered numeric axis the boundary is
where falls begin: starting at the axis value nearest the base scenario's
own value, the range of values at which every run survived, and the first
value on either side of it at which some run fell. The runs at one axis
value are pooled over every other axis, except that the report is also
split by each true/false axis (``compensator.feedback``: on and off).

For a sweep over ``push.impulse_ns`` and ``push.direction_deg`` the survived
impulse by direction is the largest impulse up to which every run in that
direction survived (over every phase and other axis); its polar plot has a
curve per value of each true/false axis. Beside it, the impulse up to which
every run also *held its hands* (:func:`held_hands`): a robot that stays up
because its arm IK gave a hand up has not kept the paper's rule (the
first impulse that did not hold them counts falls too).
"""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np

from handwalk.util.atomic import save_figure, write_json, write_text

#: Axes with no order in which falls could "begin": a boundary is not reported.
UNORDERED_AXES = ("seed", "push.direction_deg", "push.phase", "push.step")
#: Bins of a continuous random axis.
RANDOM_BINS = 8


def survived(record: dict) -> bool:
    return record["status"] == "ok" and not record["metrics"]["fell"]


def held_hands(record: dict) -> bool:
    """Survived with no arm IK emergency: the arm IK never gave a hand up
    (released or limp) because its input left the arm's reach. Not an error
    bound: a held hand can still be millimetres off its input."""
    return survived(record) and record["metrics"]["ik_emergencies"] == 0


def table_rows(spec, variants, records: dict) -> list[dict]:
    """One row per variant: its id, status, axis values, key metrics, error."""
    from handwalk.sweep import key_metrics

    rows = []
    for v in variants:
        r = records.get(v.id)
        row = {"id": v.id, "status": r["status"] if r else "missing"}
        for axis in spec.axes:
            value = v.params.get(axis)
            row[axis] = json.dumps(value) if isinstance(value, (list, dict)) else value
        metrics = key_metrics(r["metrics"]) if r and r["status"] == "ok" else {}
        for name in key_metrics_columns():
            row[name] = metrics.get(name)
        row["error"] = r.get("error") if r else None
        rows.append(row)
    return rows


def key_metrics_columns() -> list[str]:
    from handwalk.sweep import key_metrics

    sample = {"fell": False, "steps": 0}
    return list(key_metrics(sample))


def write_csv(path, rows: list[dict]) -> None:
    buffer = io.StringIO()
    if rows:
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if v is None else v for k, v in row.items()})
    write_text(path, buffer.getvalue())


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _groups(spec, axis: str, pairs: list[tuple[dict, dict | None]]) -> list[dict]:
    """Runs grouped by their value of ``axis``: for a grid axis by value (in
    increasing order if numeric), for a continuous random axis by bin."""
    values = [p[axis] for p, _ in pairs]
    keyed: dict = {}
    continuous = axis in spec.random_axes and all(_is_number(v) for v in values) and len(set(values)) > RANDOM_BINS
    if continuous:
        lo, hi = min(values), max(values)
        edges = np.linspace(lo, hi, RANDOM_BINS + 1)
        for params, record in pairs:
            k = min(int(np.searchsorted(edges, params[axis], side="right")) - 1, RANDOM_BINS - 1)
            keyed.setdefault(k, []).append(record)
        order = sorted(keyed)
        labels = {k: round(float(0.5 * (edges[k] + edges[k + 1])), 6) for k in order}
        bins = {k: [round(float(edges[k]), 6), round(float(edges[k + 1]), 6)] for k in order}
    else:
        for params, record in pairs:
            keyed.setdefault(json.dumps(params[axis]), []).append(record)
        decoded = {k: json.loads(k) for k in keyed}
        order = sorted(keyed, key=lambda k: decoded[k]) if all(_is_number(v) for v in decoded.values()) else list(keyed)
        labels, bins = decoded, {}
    out = []
    for k in order:
        recs = [r for r in keyed[k] if r is not None]
        ran = [r for r in recs if r["status"] == "ok"]
        alive = sum(survived(r) for r in ran)
        group = {"value": labels[k], "runs": len(recs), "errors": len(recs) - len(ran), "survived": alive,
                 "success_rate": round(alive / len(ran), 4) if ran else None}
        if k in bins:
            group["bin"] = bins[k]
        out.append(group)
    return out


def boundary(groups: list[dict], reference: float) -> dict:
    """Where falls begin along an ordered axis, from the value nearest
    ``reference``: the range of values at which every run survived, and the
    nearest value on each side at which one fell (None: no fall that way)."""
    values = [g["value"] for g in groups]
    i = int(np.argmin([abs(v - reference) for v in values]))
    all_survive = [g["success_rate"] == 1.0 for g in groups]
    out = {"reference": values[i]}
    if not all_survive[i]:
        return {**out, "all_survive": None, "falls_at_reference": True}
    lo = hi = i
    while lo > 0 and all_survive[lo - 1]:
        lo -= 1
    while hi < len(groups) - 1 and all_survive[hi + 1]:
        hi += 1
    return {
        **out,
        "all_survive": [values[lo], values[hi]],
        "falls_begin_below": values[lo - 1] if lo > 0 else None,
        "falls_begin_above": values[hi + 1] if hi < len(groups) - 1 else None,
    }


def _bool_axes(spec) -> list[str]:
    return [a for a, vs in spec.grid.items() if all(isinstance(v, bool) for v in vs) and len(set(vs)) > 1]


def axis_summaries(spec, base, pairs, axes) -> dict:
    from handwalk.sweep import base_value

    out = {}
    for axis in axes:
        groups = _groups(spec, axis, pairs)
        entry = {"groups": groups}
        ordered = axis not in UNORDERED_AXES and all(_is_number(g["value"]) for g in groups)
        ref = base_value(base, axis)
        if ordered and _is_number(ref) and any(g["success_rate"] is not None for g in groups):
            entry["boundary"] = boundary([g for g in groups if g["success_rate"] is not None], float(ref))
        out[axis] = entry
    return out


def survived_impulse_by_direction(pairs) -> dict:
    """Direction (deg) -> the largest impulse (N·s) up to which every run in
    that direction survived (0 if the smallest fell) and the smallest that
    fell (None if none did); and the same for the runs that held their
    hands (:func:`held_hands`)."""
    by_dir: dict = {}
    for params, r in pairs:
        if r is not None and r["status"] == "ok":
            by_dir.setdefault(params["push.direction_deg"], []).append((params["push.impulse_ns"], r))
    out = {}
    for d in sorted(by_dir):
        survived_up_to, first_fall = _largest_before_first_failure(by_dir[d], survived)
        held_up_to, first_lost = _largest_before_first_failure(by_dir[d], held_hands)
        out[d] = {"survived_up_to_ns": survived_up_to, "first_fall_ns": first_fall,
                  "held_hands_up_to_ns": held_up_to, "first_lost_hands_ns": first_lost}
    return out


def _largest_before_first_failure(runs, passed) -> tuple[float, float | None]:
    """Of ``runs`` ((impulse, record) pairs): the largest impulse below the
    smallest whose record fails ``passed`` (0 if none passed), and that
    smallest impulse (None if every record passed)."""
    failures = [i for i, r in runs if not passed(r)]
    first = min(failures) if failures else None
    below = [i for i, r in runs if passed(r) and (first is None or i < first)]
    return (max(below) if below else 0.0), first


def summarize(spec, variants, records: dict) -> dict:
    from handwalk.scenarios.schema import load_scenario

    base = load_scenario(spec.base)
    pairs = [(v.params, records.get(v.id)) for v in variants]
    done = [r for _, r in pairs if r is not None]
    ran = [r for r in done if r["status"] == "ok"]
    summary = {
        "sweep": spec.name,
        "description": spec.description,
        "base": spec.base.stem,
        "variants": len(variants),
        "ran": len(ran),
        "errors": len(done) - len(ran),
        "missing": len(variants) - len(done),
        "survived": sum(survived(r) for r in ran),
        "success_rate": round(sum(survived(r) for r in ran) / len(ran), 4) if ran else None,
        "axes": axis_summaries(spec, base, pairs, spec.axes),
    }
    splits = {}
    for flag in _bool_axes(spec):
        others = [a for a in spec.axes if a != flag]
        splits[flag] = {json.dumps(value): axis_summaries(spec, base, [p for p in pairs if p[0][flag] is value], others)
                        for value in dict.fromkeys(spec.grid[flag])}
    if splits:
        summary["split_by"] = splits
    if {"push.impulse_ns", "push.direction_deg"} <= set(spec.grid):
        summary["push_map"] = _push_maps(spec, pairs)
    return summary


def _push_maps(spec, pairs) -> dict:
    flags = _bool_axes(spec)
    if not flags:
        return {"all": survived_impulse_by_direction(pairs)}
    flag = flags[0]
    return {f"{flag}={json.dumps(value)}": survived_impulse_by_direction([p for p in pairs if p[0][flag] is value])
            for value in dict.fromkeys(spec.grid[flag])}


def plot_success(path, summary: dict) -> None:
    """Success rate against each axis, a curve per value of the first
    true/false axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    split = next(iter(summary.get("split_by", {}).items()), None)
    curves = {f"{split[0]}={k}": v for k, v in split[1].items()} if split else {"all runs": summary["axes"]}
    axes = [a for a in summary["axes"] if split is None or a != split[0]] or list(summary["axes"])
    fig, plots = plt.subplots(len(axes), 1, figsize=(6.5, 2.6 * len(axes)), squeeze=False)
    for ax, axis in zip(plots[:, 0], axes):
        for label, tables in curves.items():
            groups = tables.get(axis, summary["axes"][axis])["groups"]
            xs = [g["value"] for g in groups]
            ys = [np.nan if g["success_rate"] is None else g["success_rate"] for g in groups]
            if all(_is_number(x) for x in xs):
                ax.plot(xs, ys, "o-", label=label)
            else:
                ax.plot(range(len(xs)), ys, "o-", label=label)
                ax.set_xticks(range(len(xs)), [str(x) for x in xs], rotation=20, fontsize=7)
        ax.set_xlabel(axis)
        ax.set_ylabel("survived")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    plots[0, 0].legend(fontsize=8)
    plots[0, 0].set_title(f"sweep {summary['sweep']}: share of runs without a fall")
    fig.tight_layout()
    save_figure(path, fig)
    plt.close(fig)


def plot_push_map(path, push_map: dict) -> None:
    """Polar plot: the survived impulse (N·s) by push direction (solid), and
    the impulse survived with the hands held (dotted, the same colour)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(5.5, 5.5))
    ax = fig.add_subplot(projection="polar")
    for label, by_dir in push_map.items():
        dirs = sorted(by_dir, key=float)
        theta = [math.radians(float(d)) for d in dirs] + [math.radians(float(dirs[0]))]
        curves = {key: [by_dir[d][key] for d in dirs] + [by_dir[dirs[0]][key]]
                  for key in ("survived_up_to_ns", "held_hands_up_to_ns")}
        (line,) = ax.plot(theta, curves["survived_up_to_ns"], "o-", label=label)
        ax.plot(theta, curves["held_hands_up_to_ns"], ":", color=line.get_color(), label=f"{label}, hands held")
    ax.set_title("survived impulse (N·s) by push direction\n(0° forward, 90° left)")
    ax.legend(loc="lower left", fontsize=8, bbox_to_anchor=(-0.1, -0.12))
    fig.tight_layout()
    save_figure(path, fig)
    plt.close(fig)


def write_report(spec, variants, records: dict, out) -> dict:
    """Writes results.csv, summary.json, success.png and (for a push sweep)
    push_map.png into ``out``; returns the summary."""
    from pathlib import Path

    out = Path(out)
    write_csv(out / "results.csv", table_rows(spec, variants, records))
    summary = summarize(spec, variants, records)
    if summary["ran"]:
        plot_success(out / "success.png", summary)
        summary["plots"] = ["success.png"]
        if "push_map" in summary:
            plot_push_map(out / "push_map.png", summary["push_map"])
            summary["plots"].append("push_map.png")
    write_json(out / "summary.json", summary)
    return summary
