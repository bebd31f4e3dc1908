"""Scenario files and the CLI: bad input fails early, in one line, with exit 2."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from handwalk.cli import main
from handwalk.errors import ScenarioError
from handwalk.model.robot import diagrams_dir, named_yaml
from handwalk.scenarios.schema import Scenario, SensorNoiseConfig, load_scenario
from handwalk.systems.sensors import SensorNoise
from handwalk.walking.balance import ComplianceGains, StabilizerGains
from handwalk.walking.step_adjustment import StepAdjustmentLimits

SHIPPED = sorted(diagrams_dir().glob("*.yaml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_scenario_loads_and_validates(path):
    s = load_scenario(path)
    assert isinstance(s, Scenario) and s.name == path.stem


def _write(tmp_path, text: str):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, key",
    [
        ("name: x\nduration_s: 1\nhand_comand: {kind: fixed}\n", "hand_comand"),
        ("name: x\nduration_s: 1\nhand_command: {knd: fixed}\n", "knd"),
        ("name: x\nduration_s: oops\n", "duration_s"),
        ("name: x\nduration_s: -1\n", "duration_s"),
        ("name: x\nduration_s: 1\nhand_command: {kind: wave}\n", "hand_command.kind"),
        ("name: x\nduration_s: 1\nhand_command: {emergency: {r: explode}}\n", "hand_command.emergency.r"),
        ("name: x\nduration_s: 1\nmodel_error: {mass_scale: .nan}\n", "model_error.mass_scale"),
        ("name: x\nduration_s: [1.0\n", "YAML syntax error at line"),
        ("name: x\nseed: -1\n", "seed"),
        ("name: x\nhand_command: {moving: [r, r]}\n", "hand_command.moving"),
        ("name: x\ncompensator: {stabilizer: {step_limits: {lateral_m: -0.1}}}\n",
         "compensator.stabilizer.step_limits.lateral_m"),
        ("name: x\ncompensator: {stabilizer: {step_limits: {swing_gain: .inf}}}\n",
         "compensator.stabilizer.step_limits.swing_gain"),
        ("name: x\ncompensator: {stabilizer: {step_limits: {lateral: 0.1}}}\n", "lateral"),
        ("# nothing but a comment\n", "holds no scenario"),
    ],
)
def test_bad_scenarios_name_the_key_and_the_file(tmp_path, text, key):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(_write(tmp_path, text))
    message = str(exc.value)
    assert "\n" not in message
    assert "bad.yaml" in message and key in message


@pytest.mark.parametrize("seed", range(5))
def test_the_gain_and_noise_keys_are_the_math_types_fields(tmp_path, seed):
    """Seeded random values written under every ComplianceGains field
    (``compensator``), every StabilizerGains field (``compensator.stabilizer``),
    every StepAdjustmentLimits field (``compensator.stabilizer.step_limits``)
    and every sensor_noise key load into exactly those gains, limits and
    that SensorNoise."""
    rng = np.random.default_rng(seed)
    compliance = {f.name: float(rng.uniform(1.5, 40.0)) for f in dataclasses.fields(ComplianceGains)}
    stabilizer = {f.name: float(rng.uniform(0.01, 1.0)) for f in dataclasses.fields(StabilizerGains)}
    step_limits = {f.name: float(rng.uniform(0.0, 2.0)) for f in dataclasses.fields(StepAdjustmentLimits)}
    noise = {f.name: float(rng.uniform(0.0, 1.0)) for f in dataclasses.fields(SensorNoiseConfig)}
    noise["encoder_counts_per_rev"] = int(rng.integers(0, 2**20))
    text = yaml.safe_dump({"name": "keys", "compensator": {**compliance, "stabilizer": {**stabilizer,
                                                                                       "step_limits": step_limits}},
                           "sensor_noise": noise})
    s = load_scenario(_write(tmp_path, text))
    assert s.compensator.compliance_gains() == ComplianceGains(**compliance)
    assert s.compensator.stabilizer.gains() == StabilizerGains(**stabilizer)
    assert s.compensator.stabilizer.step_limits.limits() == StepAdjustmentLimits(**step_limits)
    built = SensorNoise(**dataclasses.asdict(s.sensor_noise))
    assert {k: getattr(built, k) for k in noise} == noise


def test_the_step_limits_reach_the_built_step_adjustment(tmp_path):
    """``compensator.stabilizer.step_limits`` in a scenario's YAML is what
    the step adjustment of its built diagram places steps by; without the
    block it uses the defaults."""
    from handwalk.scenarios.build import build_scenario

    base = (diagrams_dir() / "fixed_hand.yaml").read_text(encoding="utf-8")
    assert build_scenario(load_scenario(_write(tmp_path, base))).systems["step_adjustment"].limits \
        == StepAdjustmentLimits()
    data = yaml.safe_load(base)
    data["compensator"].setdefault("stabilizer", {})["step_limits"] = {"lateral_m": 0.12, "swing_gain": 0.0}
    built = build_scenario(load_scenario(_write(tmp_path, yaml.safe_dump(data))))
    assert built.systems["step_adjustment"].limits == StepAdjustmentLimits(lateral_m=0.12, swing_gain=0.0)


def test_a_name_is_a_shipped_file_and_a_path_is_itself(tmp_path):
    """named_yaml passes a .yaml/.yml name or an existing path through
    unchanged, finds every shipped scenario by its stem, and names nothing
    for an unknown stem."""
    for path in SHIPPED:
        assert named_yaml(path.stem, diagrams_dir()) == diagrams_dir() / path.name
    assert named_yaml("missing.yml", diagrams_dir()) == Path("missing.yml")
    assert named_yaml(str(tmp_path), diagrams_dir()) == tmp_path
    assert named_yaml("no_such_scenario", diagrams_dir()) is None


def test_non_utf8_file_is_a_scenario_error(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(ScenarioError, match="not a UTF-8 text file"):
        load_scenario(p)


def test_output_path_that_is_a_file_fails_before_simulating(tmp_path, capsys):
    blocker = tmp_path / "out"
    blocker.write_text("not a folder")
    assert main(["run", "stand", "--out", str(blocker)]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.yaml")


def test_cli_exits_2_with_one_line_on_bad_input(tmp_path, capsys):
    """A typo'd scenario fails before anything is simulated: exit code 2, a
    single line on stderr, and no output files written."""
    bad = _write(tmp_path, "name: x\nduraton_s: 1\n")
    out = tmp_path / "out"
    assert main(["run", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "duraton_s" in err
    assert not out.exists()
    assert main(["run", str(tmp_path / "missing.yaml"), "--out", str(out)]) == 2
    assert main(["run", "no_such_scenario", "--out", str(out)]) == 2
    assert main(["frobnicate"]) == 2
    capsys.readouterr()
    assert main(["bench", "--out", str(out), "--repeats", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--repeats" in err
    assert not out.exists()


def test_cli_list_names_every_shipped_scenario():
    result = subprocess.run(
        [sys.executable, "-m", "handwalk.cli", "list"], capture_output=True, text=True, check=True
    )
    for path in SHIPPED:
        assert path.stem in result.stdout
