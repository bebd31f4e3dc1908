"""The README's commands and example are real: the scenario example loads,
its commands parse, and CI runs the README's test command."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from handwalk.cli import _parser
from handwalk.scenarios.schema import load_scenario
from handwalk.sweep import expand, load_sweep

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _readme_yaml_blocks() -> list[str]:
    return re.findall(r"```yaml\n(.*?)```", README, re.S)


def test_the_readme_scenario_example_loads_and_validates(tmp_path):
    (example,) = [b for b in _readme_yaml_blocks() if b.startswith("name: reach_left")]
    path = tmp_path / "reach_left.yaml"
    path.write_text(example)
    s = load_scenario(path)
    assert s.name == "reach_left" and s.walking.num_steps == 6 and s.hand_command.moving == ["l"]


def test_the_readme_sweep_example_loads_and_expands(tmp_path):
    (example,) = [b for b in _readme_yaml_blocks() if "\naxes:" in b]
    path = tmp_path / "pushes.yaml"
    path.write_text(example)
    spec = load_sweep(path)
    variants = expand(spec)
    # 6 impulses x 8 directions x 4 phases x feedback on/off, every one validated.
    assert len(variants) == 6 * 8 * 4 * 2
    assert {v.scenario.duration_s for v in variants} == {6.0}


def test_every_readme_yaml_block_is_one_of_the_checked_examples():
    assert len(_readme_yaml_blocks()) == 2


def test_ci_runs_the_readmes_install_and_test_commands():
    """The README's test command installs, compiles the kernels (outside the
    tests' time) and runs the tests, and CI runs the same three steps."""
    ci = (ROOT / ".ci" / "run").read_text()
    assert "pip install -e '.[test]' && python -m handwalk.util.jit && python -m pytest -q" in README
    assert "pip install" in ci and "-e '.[test]'" in ci
    assert re.search(r"^python3? -m handwalk\.util\.jit$", ci, re.M)
    assert re.search(r"^python3? -m pytest -q$", ci, re.M)


@pytest.mark.parametrize("line", [
    "handwalk run fixed_hand --out out/fixed_hand",
    "handwalk live teleop_walk",
    "handwalk diagram fixed_hand --out fixed_hand.svg",
])
def test_the_readme_commands_parse(line):
    assert line in README
    args = _parser().parse_args(shlex.split(line)[1:])
    assert callable(args.func)
