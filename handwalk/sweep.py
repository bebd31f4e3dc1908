"""``handwalk sweep``: many variants of one scenario, run as Dask tasks.

A sweep file (YAML) names a base scenario and what to vary::

    name: pushes
    description: "torso pushes of every size, direction and phase"
    base: fixed_hand           # a shipped scenario, or a path from this file
    set:                       # changed in every variant (dotted keys)
      duration_s: 6.0
    axes:                      # a grid: every combination of the values
      push.impulse_ns: [10.0, 20.0, 30.0]
      push.direction_deg: {start: 0, stop: 315, num: 8}
      compensator.feedback: [true, false]
    random:                    # and/or seeded random samples
      samples: 20
      seed: 1
      axes:
        model_error.mass_scale: {uniform: [0.8, 1.25]}
        model_error.com_offset.0: {normal: [0.0, 0.03]}
        seed: {integers: [0, 1000]}

A key is any scenario key by its dotted name (``model_error.gain_scale``,
``hand_command.offset_m``), an element of a list by its index
(``hand_command.offset_m.0``, the x of the offset) or an entry of a mapping
(``hand_command.emergency.r``). Grid values are a list or a range
``{start, stop, num}`` (both ends included; integers if start, stop and
every value are). Random distributions:
``uniform: [low, high]``, ``normal: [mean, std]``, ``integers: [low, high]``
(both included) and ``choice: [a, b, ...]``. With both ``axes`` and
``random``, every random sample is run at every grid point.

Push keys a user thinks in, which the sweep turns into the scenario's
``push.time_s`` and ``push.force_n`` (a push is added to a base without one):

- ``push.impulse_ns``: the horizontal impulse (N·s); the force is the impulse
  over ``push.duration_s``;
- ``push.direction_deg``: where the push points in the ground plane, degrees
  from the world +x axis (forward) towards +y (left); 0 if not given;
- ``push.step`` and ``push.phase``: the push begins ``phase`` (a fraction in
  [0, 1): 0 at the step's double support, ``walking.double_support_ratio`` at
  lift-off) into step ``step`` (0 is the first) of the walk:
  ``time_s = walking.start_s + (step + phase) * walking.period_s``.

Every variant is an ordinary :class:`Scenario`, validated before anything
runs. Its result file, ``DIR/runs/<id>.json``, is named by a hash of the
variant's whole scenario, so a rerun with the same ``--out`` runs only the
variants that have none. A run that raises, or whose worker dies, is recorded
as failed with its error, and the sweep goes on.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import hashlib
import itertools
import json
import logging
import math
import os
import typing
from pathlib import Path

import numpy as np
import yaml

from handwalk.errors import ScenarioError, UserInputError
from handwalk.scenarios.schema import PushConfig, Scenario, load_scenario, validate
from handwalk.util.atomic import write_json

log = logging.getLogger(__name__)

#: The derived push keys (see the module docstring).
PUSH_KEYS = ("push.impulse_ns", "push.direction_deg", "push.step", "push.phase")
#: The random distributions a sweep file can name.
DISTRIBUTIONS = ("uniform", "normal", "integers", "choice")
#: Test hook of :func:`run_variant`: what a faulty variant does instead of running.
FAULTS = ("raise", "exit")


class SweepError(UserInputError):
    """A sweep file that cannot be read, or a variant that is not a valid scenario."""


@dataclasses.dataclass(frozen=True)
class RandomSpec:
    samples: int
    seed: int
    axes: dict  # dotted key -> (distribution, parameters)


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file."""

    name: str
    description: str
    base: Path  # the base scenario file
    fixed: dict  # dotted key -> value, for every variant
    grid: dict  # dotted key -> list of values
    random: RandomSpec | None = None
    source: str = ""  # the sweep file's name, for messages

    @property
    def axes(self) -> list[str]:
        """Every varied key, grid axes first."""
        return list(self.grid) + (list(self.random.axes) if self.random else [])

    @property
    def random_axes(self) -> list[str]:
        return list(self.random.axes) if self.random else []


@dataclasses.dataclass(frozen=True)
class Variant:
    """One run of a sweep: its varied values and the scenario they make."""

    id: str
    params: dict  # axis -> value
    scenario: Scenario


# -- reading a sweep file ---------------------------------------------------


def resolve_base(name: str, relative_to: Path | None = None) -> Path:
    """The scenario file of ``name``: a path (relative to ``relative_to``'s
    folder if not absolute) or the name of a shipped scenario."""
    from handwalk.model.robot import diagrams_dir

    path = Path(name)
    candidates = [path] if path.is_absolute() else [(relative_to.parent / path) if relative_to else path, path]
    for c in candidates:
        if c.is_file():
            return c
    shipped = diagrams_dir() / f"{name}.yaml"
    if shipped.is_file():
        return shipped
    raise SweepError(f"base: {name!r} is no scenario file and no shipped scenario")


def sweeps_dir() -> Path:
    """The installed folder of shipped sweep files."""
    from handwalk.model.robot import diagrams_dir

    return diagrams_dir() / "sweeps"


def resolve_sweep(arg: str) -> Path:
    """The sweep file ``arg`` names: a path, or a shipped sweep's name."""
    from handwalk.model.robot import named_yaml

    path = named_yaml(arg, sweeps_dir())
    if path is not None:
        return path
    names = ", ".join(sorted(p.stem for p in sweeps_dir().glob("*.yaml")))
    raise SweepError(f"{arg}: no such sweep file or shipped sweep (shipped: {names})")


def _grid_values(key: str, spec, where: str) -> list:
    if isinstance(spec, list):
        if not spec:
            raise SweepError(f"{where}: axis {key}: the list of values is empty")
        return list(spec)
    if isinstance(spec, dict):
        if set(spec) != {"start", "stop", "num"}:
            raise SweepError(f"{where}: axis {key}: a range is {{start, stop, num}}, got keys {sorted(spec)}")
        start, stop, num = spec["start"], spec["stop"], spec["num"]
        if not (_is_number(start) and _is_number(stop)):
            raise SweepError(f"{where}: axis {key}: range start and stop must be numbers")
        if not (isinstance(num, int) and not isinstance(num, bool) and num >= 1):
            raise SweepError(f"{where}: axis {key}: range num must be an integer >= 1, got {num!r}")
        values = [float(round(v, 12)) for v in np.linspace(start, stop, num)]
        if isinstance(start, int) and isinstance(stop, int) and all(v.is_integer() for v in values):
            return [int(v) for v in values]  # a range of integers, such as seeds
        return values
    raise SweepError(f"{where}: axis {key}: values must be a list or a range {{start, stop, num}}, got {spec!r}")


def _distribution(key: str, spec, where: str) -> tuple[str, list]:
    if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in DISTRIBUTIONS):
        raise SweepError(f"{where}: random axis {key}: must be one of {{{', '.join(DISTRIBUTIONS)}: ...}}, got {spec!r}")
    kind, args = next(iter(spec.items()))
    if not isinstance(args, list) or not args:
        raise SweepError(f"{where}: random axis {key}: {kind} takes a list, got {args!r}")
    if kind != "choice":
        if len(args) != 2 or not all(_is_number(a) for a in args):
            raise SweepError(f"{where}: random axis {key}: {kind} takes two numbers, got {args!r}")
        if kind == "integers" and not all(float(a).is_integer() for a in args):
            raise SweepError(f"{where}: random axis {key}: integers takes two integers, got {args!r}")
        if kind in ("uniform", "integers") and args[1] < args[0]:
            raise SweepError(f"{where}: random axis {key}: {kind} needs low <= high, got {args!r}")
        if kind == "normal" and args[1] < 0:
            raise SweepError(f"{where}: random axis {key}: normal needs std >= 0, got {args[1]!r}")
    return kind, args


def parse_sweep(data, source: str = "sweep", relative_to: Path | None = None) -> SweepSpec:
    """A :class:`SweepSpec` from the sweep file's parsed YAML ``data``.
    Raises :class:`SweepError` (one line, naming the key) for a bad file."""
    where = source
    if not isinstance(data, dict):
        raise SweepError(f"{where}: a sweep file is a mapping with base, axes and/or random")
    unknown = set(data) - {"name", "description", "base", "set", "axes", "random"}
    if unknown:
        raise SweepError(f"{where}: unknown key {sorted(unknown)[0]!r} (keys: name, description, base, set, axes, random)")
    if "base" not in data or not isinstance(data["base"], str):
        raise SweepError(f"{where}: base: name the base scenario (a shipped name or a path)")
    fixed = data.get("set") or {}
    grid_in = data.get("axes") or {}
    random_in = data.get("random")
    for key, value in (("set", fixed), ("axes", grid_in)):
        if not isinstance(value, dict):
            raise SweepError(f"{where}: {key}: must be a mapping of dotted keys")
    if not grid_in and not random_in:
        raise SweepError(f"{where}: nothing to vary: give axes, random, or both")
    grid = {str(k): _grid_values(str(k), v, where) for k, v in grid_in.items()}
    random = None
    if random_in is not None:
        if not isinstance(random_in, dict) or set(random_in) - {"samples", "seed", "axes"}:
            raise SweepError(f"{where}: random: must be a mapping of samples, seed and axes")
        samples, seed, axes = random_in.get("samples"), random_in.get("seed", 0), random_in.get("axes")
        if not (isinstance(samples, int) and not isinstance(samples, bool) and samples >= 1):
            raise SweepError(f"{where}: random.samples: must be an integer >= 1, got {samples!r}")
        if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
            raise SweepError(f"{where}: random.seed: must be an integer >= 0, got {seed!r}")
        if not isinstance(axes, dict) or not axes:
            raise SweepError(f"{where}: random.axes: must name at least one key and its distribution")
        both = set(axes) & set(grid)
        if both:
            raise SweepError(f"{where}: axis {sorted(both)[0]} is both a grid and a random axis")
        random = RandomSpec(samples, seed, {str(k): _distribution(str(k), v, where) for k, v in axes.items()})
    base = resolve_base(data["base"], relative_to)
    name = data.get("name") or (relative_to.stem if relative_to else "sweep")
    return SweepSpec(str(name), str(data.get("description", "")), base, dict(fixed), grid, random, source)


def load_sweep(path: str | Path) -> SweepSpec:
    """Reads a sweep file; raises :class:`SweepError` (one line) if it is bad."""
    path = Path(path)
    if not path.is_file():
        raise SweepError(f"{path}: no such sweep file")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise SweepError(f"{path.name}: YAML syntax error{where}: {getattr(exc, 'problem', None) or exc}") from None
    except UnicodeDecodeError:
        raise SweepError(f"{path.name}: not a UTF-8 text file") from None
    return parse_sweep(data, source=path.name, relative_to=path)


# -- setting a scenario's keys by their dotted names ------------------------


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _coerce(value, tp, key: str):
    """``value`` as the type ``tp`` of the scenario field ``key``."""
    origin = typing.get_origin(tp)
    if origin is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return None if value is None else _coerce(value, args[0], key)
    if tp is bool:
        if not isinstance(value, bool):
            raise SweepError(f"{key}: must be true or false, got {value!r}")
        return value
    if tp is float:
        if not _is_number(value):
            raise SweepError(f"{key}: must be a number, got {value!r}")
        return float(value)
    if tp is int:
        if not (_is_number(value) and float(value).is_integer()):
            raise SweepError(f"{key}: must be an integer, got {value!r}")
        return int(value)
    if tp is str:
        if not isinstance(value, str):
            raise SweepError(f"{key}: must be a string, got {value!r}")
        return value
    if origin is list:
        if not isinstance(value, list):
            raise SweepError(f"{key}: must be a list, got {value!r}")
        (item,) = typing.get_args(tp)
        return [_coerce(v, item, f"{key}.{i}") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise SweepError(f"{key}: must be a mapping, got {value!r}")
        _, item = typing.get_args(tp)
        return {str(k): _coerce(v, item, f"{key}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise SweepError(f"{key}: must be a mapping of {tp.__name__}'s keys, got {value!r}")
        obj = tp()
        for k, v in value.items():
            _set_in(obj, [str(k)], v, f"{key}.{k}")
        return obj
    raise SweepError(f"{key}: cannot be set by a sweep")


def _field_type(obj, name: str, key: str):
    hints = typing.get_type_hints(type(obj))
    if name not in hints:
        names = ", ".join(f.name for f in dataclasses.fields(obj))
        raise SweepError(f"{key}: {type(obj).__name__} has no key {name!r} (keys: {names})")
    return hints[name]


def _set_in(obj, parts: list[str], value, key: str) -> None:
    """Sets ``obj``'s element at the path ``parts`` to ``value`` (in place)."""
    head, rest = parts[0], parts[1:]
    if dataclasses.is_dataclass(obj):
        tp = _field_type(obj, head, key)
        if not rest:
            setattr(obj, head, _coerce(value, tp, key))
            return
        child = getattr(obj, head)
        if child is None:  # an optional part the base leaves out, e.g. push
            inner = [a for a in typing.get_args(tp) if a is not type(None)]
            child = inner[0]()
            setattr(obj, head, child)
        _set_in(child, rest, value, key)
    elif isinstance(obj, list):
        if not head.isdigit() or int(head) >= len(obj):
            raise SweepError(f"{key}: {head!r} is no index of a list of {len(obj)}")
        if rest:
            _set_in(obj[int(head)], rest, value, key)
        else:
            item = obj[int(head)]
            obj[int(head)] = _coerce(value, type(item), key) if type(item) in (bool, int, float, str) else value
    elif isinstance(obj, dict):
        if rest:
            raise SweepError(f"{key}: {head!r} holds a plain value")
        obj[head] = value if not obj else _coerce(value, type(next(iter(obj.values()))), key)
    else:
        raise SweepError(f"{key}: {head!r} is not a key of a plain value")


def _get_in(obj, parts: list[str]):
    for part in parts:
        if obj is None:
            return None
        obj = obj[int(part)] if isinstance(obj, list) else obj.get(part) if isinstance(obj, dict) else getattr(obj, part)
    return obj


def base_value(scenario: Scenario, key: str):
    """The value of ``key`` in ``scenario`` (a derived push key: what the
    scenario's push amounts to, 0 without a push)."""
    if key in PUSH_KEYS:
        p = scenario.push
        if p is None:
            return 0.0
        if key == "push.impulse_ns":
            return math.hypot(p.force_n[0], p.force_n[1]) * p.duration_s
        if key == "push.direction_deg":
            return math.degrees(math.atan2(p.force_n[1], p.force_n[0]))
        w = scenario.walking
        since_start = (p.time_s - w.start_s) / w.period_s
        return float(math.floor(since_start)) if key == "push.step" else since_start - math.floor(since_start)
    return _get_in(scenario, key.split("."))


def _apply_push_keys(scenario: Scenario, derived: dict, where: str) -> None:
    """Turns the derived push keys into ``push.time_s`` and ``push.force_n``."""
    if scenario.push is None:
        scenario.push = PushConfig()
    p = scenario.push
    for key, value in derived.items():
        if not _is_number(value):
            raise SweepError(f"{where}{key}: must be a number, got {value!r}")
    if "push.impulse_ns" in derived or "push.direction_deg" in derived:
        if "push.impulse_ns" not in derived:
            raise SweepError(f"{where}push.direction_deg: needs push.impulse_ns (the push's size)")
        impulse = float(derived["push.impulse_ns"])
        if impulse < 0.0:
            raise SweepError(f"{where}push.impulse_ns: must be >= 0 (the direction gives the sign), got {impulse}")
        if not (_is_number(p.duration_s) and p.duration_s > 0.0):
            raise SweepError(f"{where}push.duration_s: must be > 0, got {p.duration_s}")
        angle = math.radians(float(derived.get("push.direction_deg", 0.0)))
        force = impulse / p.duration_s
        p.force_n = [force * math.cos(angle), force * math.sin(angle), 0.0]
    if "push.step" in derived or "push.phase" in derived:
        step, phase = derived.get("push.step", 0), derived.get("push.phase", 0.0)
        if not (float(step).is_integer() and step >= 0):
            raise SweepError(f"{where}push.step: must be an integer >= 0, got {step!r}")
        if not 0.0 <= phase < 1.0:
            raise SweepError(f"{where}push.phase: must be in [0, 1), got {phase!r}")
        w = scenario.walking
        if not w.enabled:
            raise SweepError(f"{where}push.step: the base scenario does not walk (walking.enabled is false)")
        if step >= w.num_steps:
            raise SweepError(f"{where}push.step: the walk has {w.num_steps} steps, got step {int(step)}")
        p.time_s = w.start_s + (int(step) + float(phase)) * w.period_s


def apply_overrides(base: Scenario, values: dict, where: str = "") -> Scenario:
    """A validated copy of ``base`` with every dotted key of ``values`` set.
    Raises :class:`SweepError` naming the key (and ``where``)."""
    scenario = copy.deepcopy(base)
    derived = {k: v for k, v in values.items() if k in PUSH_KEYS}
    for key, value in values.items():
        if key in PUSH_KEYS:
            continue
        try:
            _set_in(scenario, key.split("."), value, key)
        except SweepError as exc:
            raise SweepError(f"{where}{exc}") from None
    if derived:
        _apply_push_keys(scenario, derived, where)
    try:
        validate(scenario)
    except ScenarioError as exc:
        raise SweepError(f"{where}{exc}") from None
    return scenario


def variant_id(scenario: Scenario) -> str:
    """A stable name for a variant: a hash of its whole scenario."""
    text = json.dumps(dataclasses.asdict(scenario), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _random_values(spec: RandomSpec) -> list[dict]:
    rng = np.random.default_rng(spec.seed)
    columns = {}
    for key, (kind, args) in spec.axes.items():
        if kind == "uniform":
            columns[key] = [float(v) for v in rng.uniform(args[0], args[1], spec.samples)]
        elif kind == "normal":
            columns[key] = [float(v) for v in rng.normal(args[0], args[1], spec.samples)]
        elif kind == "integers":
            columns[key] = [int(v) for v in rng.integers(int(args[0]), int(args[1]), spec.samples, endpoint=True)]
        else:
            columns[key] = [args[int(i)] for i in rng.integers(0, len(args), spec.samples)]
    return [{k: col[i] for k, col in columns.items()} for i in range(spec.samples)]


def _short(params: dict) -> str:
    return "{" + ", ".join(f"{k}: {v!r}" for k, v in params.items()) + "}"


def expand(spec: SweepSpec) -> list[Variant]:
    """Every variant of the sweep, each validated as a scenario. Raises
    :class:`SweepError` (one line, naming the axis and the value) for the
    first bad one, before anything runs."""
    base = load_scenario(spec.base)
    grid_points = [dict(zip(spec.grid, combo)) for combo in itertools.product(*spec.grid.values())] or [{}]
    samples = _random_values(spec.random) if spec.random else [{}]
    variants, seen = [], set()
    for point in grid_points:
        for sample in samples:
            params = {**point, **sample}
            # From the base again, so that derived push keys in ``set`` and
            # in the axes are resolved together.
            scenario = apply_overrides(base, {**spec.fixed, **params}, where=f"{spec.source}: variant {_short(params)}: ")
            vid = variant_id(scenario)
            if vid in seen:
                continue  # the same run twice (e.g. a direction of a zero push)
            seen.add(vid)
            variants.append(Variant(vid, params, scenario))
    return variants


# -- running ----------------------------------------------------------------


def run_variant(scenario: Scenario, fault: str | None = None) -> dict:
    """The Dask task: runs ``scenario`` (no output files, no recording) and
    returns its metrics. ``fault`` is a test hook: ``"raise"`` raises a
    RuntimeError instead of running, ``"exit"`` ends the worker's process."""
    if fault == "raise":
        raise RuntimeError("fault injected by the sweep's test hook")
    if fault == "exit":
        os._exit(13)
    logging.getLogger("drake").setLevel(logging.ERROR)
    from handwalk.scenarios.run import run_scenario

    return run_scenario(scenario, out_dir=None, record=False).metrics


def key_metrics(metrics: dict) -> dict:
    """The columns of results.csv a run contributes (mm, s)."""
    hands = metrics.get("hand_error_mm", {})
    out = {
        "fell": metrics["fell"],
        "fall_time_s": metrics.get("fall_time_s"),
        "steps": metrics["steps"],
    }
    for name in ("right", "left"):
        stats = hands.get(name, {})
        out[f"hand_{name}_rms_mm"] = _round(stats.get("rms"))
        out[f"hand_{name}_p2p_mm"] = _round(stats.get("p2p"))
    out["zmp_margin_mm_min"] = metrics.get("zmp_margin_mm_min")
    out["ik_emergencies"] = metrics.get("ik_emergencies")
    out["sim_time_s"] = metrics.get("sim_time_s")
    out["wall_time_s"] = metrics.get("wall_time_s")
    return out


def _round(v, digits: int = 4):
    return None if v is None else round(float(v), digits)


def _finite_json(value):
    """``value`` with every non-finite float replaced by None (JSON has none)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_json(v) for v in value]
    return value


def result_path(out: Path, vid: str) -> Path:
    return Path(out) / "runs" / f"{vid}.json"


def read_result(out: Path, vid: str) -> dict | None:
    """The stored result of variant ``vid``, or None if there is none."""
    path = result_path(out, vid)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def write_result(out: Path, variant: Variant, metrics: dict | None, error: str | None) -> dict:
    record = {
        "id": variant.id,
        "params": variant.params,
        "status": "failed" if error is not None else "ok",
        "error": error,
        "metrics": _finite_json(metrics),
    }
    write_json(result_path(out, variant.id), record)
    return record


def _error_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


@dataclasses.dataclass
class SweepOutcome:
    variants: list  # of Variant
    records: dict  # id -> result record
    ran: list  # ids run now
    skipped: list  # ids found in the output folder


#: The scheduler settings of handwalk's own LocalCluster (and the ones to
#: give a cluster of your own): no retries of a task whose worker died, and
#: no tasks queued on a worker beyond the one it runs.
CLUSTER_CONFIG = {"distributed.scheduler.allowed-failures": 0, "distributed.scheduler.worker-saturation": 1.0}


@contextlib.contextmanager
def dask_client(workers: int, scheduler: str | None):
    """A Dask client and the LocalCluster it runs on, closed on leaving the
    ``with``: a new cluster of ``workers`` processes with one thread each,
    or (cluster None) the cluster whose scheduler is at ``scheduler``."""
    client, cluster = _open_client(workers, scheduler)
    try:
        yield client, cluster
    finally:
        try:
            client.close()
        finally:
            if cluster is not None:
                cluster.close()


def _open_client(workers: int, scheduler: str | None):
    import dask
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.WARNING)  # no INFO lines under the progress bar
    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserInputError(f"--scheduler {scheduler}: cannot connect ({_error_line(exc)})") from None
    # A task whose worker dies is failed at once rather than retried on the
    # next worker (which a crashing run would take down too), and a worker
    # holds only the task it runs (saturation 1: no queue on the worker), so
    # a dying worker fails no other variant with it.
    with dask.config.set(CLUSTER_CONFIG):
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True,
            dashboard_address=None, silence_logs=logging.ERROR,
        )
    return Client(cluster), cluster


class _Progress:
    """done, failed, running and the ETA on the terminal (rich)."""

    def __init__(self, total: int, enabled: bool):
        self.enabled = enabled and total > 0
        if not self.enabled:
            return
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self._bar = Progress(
            TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
            TextColumn("failed {task.fields[failed]}  running {task.fields[running]}"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
        )
        self._bar.start()
        self._task = self._bar.add_task("sweep", total=total, failed=0, running=0)

    def update(self, done: int, failed: int, running: int) -> None:
        if self.enabled:
            self._bar.update(self._task, completed=done, failed=failed, running=running)

    def close(self) -> None:
        if self.enabled:
            self._bar.stop()


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    workers: int = 2,
    scheduler: str | None = None,
    progress: bool = True,
    retry_failed: bool = False,
    faults: dict | None = None,
) -> SweepOutcome:
    """Runs every variant of ``spec`` that has no result in ``out`` as a Dask
    task, writes each result as it arrives, then the report
    (:func:`handwalk.sweep_report.write_report`).

    ``retry_failed`` also reruns the variants recorded as failed. ``faults``
    (variant id -> one of :data:`FAULTS`) is a test hook for
    :func:`run_variant`.
    """
    from handwalk.sweep_report import write_report

    if scheduler is None and workers < 1:
        raise UserInputError(f"--workers must be at least 1, got {workers}")
    out = Path(out)
    variants = expand(spec)
    records, todo = {}, []
    for v in variants:
        record = read_result(out, v.id)
        if record is not None and (record.get("status") == "ok" or not retry_failed):
            records[v.id] = record
        else:
            todo.append(v)
    skipped = list(records)
    write_json(out / "variants.json", {
        "sweep": spec.name, "base": spec.base.stem, "axes": spec.axes,
        "variants": [{"id": v.id, **v.params} for v in variants],
    })
    if todo:
        _run_on_dask(todo, out, workers, scheduler, progress, faults or {}, records)
    write_report(spec, variants, records, out)
    return SweepOutcome(variants, records, [v.id for v in todo], skipped)


def _run_on_dask(todo, out: Path, workers: int, scheduler, progress: bool, faults: dict, records: dict) -> None:
    from distributed import as_completed

    with dask_client(workers, scheduler) as (client, _):
        bar = _Progress(len(todo), progress)
        try:
            slots = max(1, sum(client.nthreads().values()))
            futures = {
                client.submit(run_variant, v.scenario, faults.get(v.id), key=f"handwalk-variant-{v.id}", pure=False): v
                for v in todo
            }
            done = failed = 0
            for future in as_completed(futures):
                v = futures[future]
                if future.status == "finished":
                    record = write_result(out, v, future.result(), None)
                else:
                    exc = future.exception()
                    record = write_result(out, v, None, _error_line(exc))
                    failed += 1
                    log.warning("variant %s %s failed: %s", v.id, _short(v.params), record["error"])
                records[v.id] = record
                done += 1
                bar.update(done, failed, min(slots, len(todo) - done))
                future.release()
        finally:
            bar.close()
