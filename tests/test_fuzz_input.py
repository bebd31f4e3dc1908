"""Fuzzed bad input, seeded: scenario files and hand command streams.

A scenario file, however wrong, either validates or fails with one line
(ScenarioError; exit 2 from the CLI), never a traceback. A hand command
stream with NaN, inf or unreachable points is rejected at the compensator's
port or caught by the arm IK emergency: the simulated plant never sees a
NaN.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from handwalk.cli import main
from handwalk.errors import ScenarioError
from handwalk.model.robot import diagrams_dir
from handwalk.scenarios.schema import MAX_SCENARIO_BYTES, Scenario, load_scenario

SHIPPED = sorted(diagrams_dir().glob("*.yaml"))
BASES = [yaml.safe_load(p.read_text()) for p in SHIPPED]

def fuzz(max_examples: int) -> settings:
    """Seeded (derandomized), bounded, and with no example database."""
    return settings(max_examples=max_examples, derandomize=True, database=None, deadline=None, print_blob=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                           HealthCheck.filter_too_much])


def _schema_tree() -> dict:
    """Every key a scenario can hold, with its default (optional sections
    filled in with their own defaults)."""
    from handwalk.scenarios.schema import PushConfig

    tree = dataclasses.asdict(Scenario())
    tree["push"] = dataclasses.asdict(PushConfig())
    return tree


def _key_paths(tree: dict, prefix=()) -> list[tuple]:
    paths = []
    for key, value in tree.items():
        paths.append(prefix + (key,))
        if isinstance(value, dict):
            paths.extend(_key_paths(value, prefix + (key,)))
    return paths


KEY_PATHS = _key_paths(_schema_tree())


def _value_at(tree: dict, path: tuple):
    for key in path:
        tree = tree[key]
    return tree


NUMERIC_PATHS = [p for p in KEY_PATHS
                 if isinstance(_value_at(_schema_tree(), p), float) and not isinstance(_value_at(_schema_tree(), p), bool)]
EXTREMES = [0.0, 1e-12, 1e-3, 0.05, 0.25, 0.3, 0.8, 1.0, 3.0, 5.0, 10.0, 15.0, 30.0, 120.0, 200.0, 1e6]

junk = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**40), max_value=10**40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 5e-324, 0.0, -0.0, 2**63, 2**32, -1]),
    st.text(max_size=12),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=5),
    st.lists(st.integers(min_value=-5, max_value=5), max_size=4),
    st.dictionaries(st.text(max_size=6), st.integers(), max_size=3),
)


def _set(tree: dict, path: tuple, value) -> None:
    node = tree
    for key in path[:-1]:
        if not isinstance(node.get(key), dict):
            node[key] = {}
        node = node[key]
    node[path[-1]] = value


def _delete(tree: dict, path: tuple) -> None:
    node = tree
    for key in path[:-1]:
        node = node.get(key)
        if not isinstance(node, dict):
            return
    node.pop(path[-1], None)


@st.composite
def mutated_scenarios(draw) -> str:
    """A shipped scenario with a few keys set to junk, deleted, or added."""
    tree = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(min_value=1, max_value=4))):
        op = draw(st.sampled_from(["set", "set", "delete", "extra"]))
        path = draw(st.sampled_from(KEY_PATHS))
        if op == "set":
            _set(tree, path, draw(junk))
        elif op == "delete":
            _delete(tree, path)
        else:
            _set(tree, path[:-1] + (draw(st.text(min_size=1, max_size=8)),), draw(junk))
    return yaml.safe_dump(tree, allow_unicode=True)


@st.composite
def broken_yaml(draw) -> str:
    """Valid scenario text cut short, spliced with YAML's special characters,
    or plain noise."""
    text = draw(st.sampled_from(SHIPPED)).read_text()
    kind = draw(st.sampled_from(["cut", "splice", "noise"]))
    if kind == "cut":
        return text[: draw(st.integers(min_value=0, max_value=len(text)))]
    if kind == "splice":
        at = draw(st.integers(min_value=0, max_value=len(text)))
        piece = draw(st.text(alphabet=":-[]{}&*!|>'\"%@`#,?\t\n ", min_size=1, max_size=6))
        return text[:at] + piece + text[at:]
    return draw(st.text(max_size=200))


def _load_or_one_line_error(tmp_path, text: str):
    path = tmp_path / "fuzz.yaml"
    path.write_text(text, encoding="utf-8")
    try:
        return load_scenario(path)
    except ScenarioError as exc:
        message = str(exc)
        assert message and "\n" not in message, repr(message)
        assert "fuzz.yaml" in message
        return None


def _check_valid(scenario: Scenario) -> None:
    """What validation promises the builder: finite numbers in range."""
    assert scenario.name and scenario.duration_s > 0.0 and math.isfinite(scenario.duration_s)
    assert 0.0 <= scenario.settle_s < scenario.duration_s
    for section in (scenario.hand_command, scenario.walking, scenario.compensator, scenario.model_error):
        for f in dataclasses.fields(section):
            v = getattr(section, f.name)
            for x in (v if isinstance(v, list) else [v]):
                if isinstance(x, float):
                    assert math.isfinite(x), f"{f.name} = {x}"


def _validates_or_fails_in_one_line(tmp_path, text: str) -> None:
    """A file either loads into a valid scenario or fails in one line."""
    scenario = _load_or_one_line_error(tmp_path, text)
    if scenario is not None:
        _check_valid(scenario)


@fuzz(80)
@given(text=mutated_scenarios())
def test_mutated_scenarios_validate_or_fail_in_one_line(tmp_path, text):
    _validates_or_fails_in_one_line(tmp_path, text)


@fuzz(120)
@given(text=broken_yaml())
def test_broken_yaml_validates_or_fails_in_one_line(tmp_path, text):
    _validates_or_fails_in_one_line(tmp_path, text)


@st.composite
def extreme_scenarios(draw) -> str:
    """A shipped scenario with a few numbers moved to extremes, near and at
    the edges of what validation allows."""
    tree = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        path = draw(st.sampled_from(NUMERIC_PATHS))
        _set(tree, path, draw(st.sampled_from(EXTREMES)) * draw(st.sampled_from([1, -1])))
    return yaml.safe_dump(tree)


@fuzz(8)
@given(text=extreme_scenarios())
def test_what_validates_builds(tmp_path, text):
    """A scenario that validates is one the builder accepts."""
    from handwalk.scenarios.build import build_scenario

    scenario = _load_or_one_line_error(tmp_path, text)
    assume(scenario is not None)
    build_scenario(scenario)


@fuzz(40)
@given(text=st.one_of(mutated_scenarios(), broken_yaml()))
def test_handwalk_run_on_fuzzed_files_exits_2_in_one_line_or_simulates(tmp_path, capsys, monkeypatch, text):
    """Through the CLI: a bad file exits 2 with one line on stderr; a good
    one reaches the simulation (stubbed here: the subject is the input)."""
    import handwalk.scenarios.run as run_module

    reached = []
    monkeypatch.setattr(run_module, "run_scenario", lambda *a, **k: reached.append(a) or _Stopped())
    path = tmp_path / "fuzz.yaml"
    path.write_text(text, encoding="utf-8")
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    captured = capsys.readouterr()
    if reached:
        assert code == 0 and captured.err == ""
    else:
        assert code == 2
        assert len(captured.err.strip().splitlines()) == 1 and captured.err.startswith("handwalk: error: ")


class _Stopped:
    metrics = {"scenario": "fuzz"}


@pytest.mark.parametrize("make", [
    lambda: "name: huge\n" + "# " + "x" * (MAX_SCENARIO_BYTES + 10) + "\n",
    lambda: "name: huge\nground_tilt_deg: [" + ", ".join(["0.0"] * 300_000) + "]\n",
    # An alias bomb: nine levels of ten references each.
    lambda: "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 9)) + "name: bomb\n",
    lambda: "name: deep\nhand_command: " + "[" * 300 + "]" * 300 + "\n",
    lambda: "\x00\x01name: x\n",
])
def test_huge_and_hostile_files_fail_in_one_line(tmp_path, make):
    path = tmp_path / "fuzz.yaml"
    path.write_text(make(), encoding="utf-8")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert "\n" not in str(exc.value)


# -- hand command streams ---------------------------------------------------

def _bad_command(rng, good: np.ndarray, kind: str) -> np.ndarray:
    from handwalk.systems.hand_pose_vector import HAND_SLOT

    bad = good.copy()
    side = HAND_SLOT[rng.choice(["l", "r"])]
    entry = side.start + int(rng.integers(12))
    if kind == "nan":
        bad[entry] = np.nan
    elif kind == "inf":
        bad[entry] = rng.choice([np.inf, -np.inf])
    elif kind == "huge":
        bad[entry] = rng.choice([1e300, -1e300])
    elif kind == "not_a_rotation":
        bad[side.start: side.start + 9] *= rng.uniform(2.0, 1e3)
    elif kind == "out_of_reach":
        direction = rng.normal(size=3)
        bad[side.start + 9: side.start + 12] += rng.uniform(1.0, 5.0) * direction / np.linalg.norm(direction)
    return bad


def test_a_fuzzed_hand_command_stream_never_reaches_the_plant_as_nan():
    """In the whole standing Diagram, a seeded stream of hand commands, one
    in three bad (NaN, ±inf, ±1e300, scaled rotations, points metres out of
    reach): every non-finite or non-rotation command is rejected at the
    compensator's port and counted, the last valid one kept; the unreachable
    ones go to the arm IK's emergency; the plant's state stays finite."""
    from pydrake.systems.framework import LeafSystem

    from handwalk.scenarios.run import simulate
    from handwalk.systems.compensator import REJECTED
    from handwalk.systems.hand_pose_vector import HAND_COMMAND_SIZE

    rng = np.random.default_rng(14)
    ticks = 301  # the compensator ticks at 0, 1, ..., 300 ms within AdvanceTo(0.3005)
    stream: list[np.ndarray] = []
    kinds: list[str] = []

    class Stream(LeafSystem):
        """Sample k of ``stream`` during [k ms, (k + 1) ms)."""

        def __init__(self):
            super().__init__()
            self.DeclareVectorOutputPort("desired_hand_poses", HAND_COMMAND_SIZE, self._calc)

        def _calc(self, context, output):
            output.SetFromVector(stream[min(int(round(context.get_time() * 1e3 - 0.25)), ticks - 1)])

    def add_stream(builder, posture):
        start = posture.hand_poses
        for k in range(ticks):
            good = start.copy()
            good[21:24] += 0.01 * np.sin(k / 50.0)  # the right hand moves a little
            kind = "good" if k < 5 or rng.uniform() > 1 / 3 else str(rng.choice(
                ["nan", "inf", "huge", "not_a_rotation", "out_of_reach"]))
            if k >= ticks - 20:
                kind = "nan"  # a bad tail: the last valid command is sample ticks − 21
            stream.append(good if kind == "good" else _bad_command(rng, good, kind))
            kinds.append(kind)
        return builder.AddSystem(Stream())

    s = load_scenario(diagrams_dir() / "stand.yaml")
    s.duration_s, s.settle_s = 0.3005, 0.1
    built, context, _ = simulate(s, hand_command=add_stream)
    comp = built.systems["compensator"]
    comp_ctx = comp.GetMyContextFromRoot(context)
    counters = comp.GetOutputPort("counters").Eval(comp_ctx)

    def rejected(v):
        # The port's rule: finite, and each hand's R block a rotation.
        from handwalk.kinematics.rotations import is_rotation
        from handwalk.systems.hand_pose_vector import HAND_SLOT
        from handwalk.walking.compensator_tick import ROTATION_TOLERANCE

        rotations = [v[HAND_SLOT[s].start : HAND_SLOT[s].start + 9] for s in ("l", "r")]
        return not (np.isfinite(v).all() and all(is_rotation(R, ROTATION_TOLERANCE) for R in rotations))

    expected = sum(rejected(v) for v in stream)
    assert expected > 60 and kinds.count("out_of_reach") > 5
    assert counters[REJECTED] == expected
    last_valid = max(k for k, v in enumerate(stream) if not rejected(v))
    target = comp_ctx.get_discrete_state(comp._hand_target).get_value()
    # The compensator receives the stream through the jump filter, which
    # passes faults on untouched and smooths only small jumps: the command
    # kept is the last valid one the compensator received (logged).
    received = built.logs["hand_command"].FindLog(context).data().T
    np.testing.assert_array_equal(target, received[last_valid])
    assert np.abs(target - stream[last_valid]).max() < 0.005
    state = built.logs["state"].FindLog(context).data()
    assert np.isfinite(state).all()
    assert np.isfinite(comp.GetOutputPort("desired_state").Eval(comp_ctx)).all()
