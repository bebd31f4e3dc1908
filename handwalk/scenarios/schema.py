"""Typed scenario descriptions, loaded from YAML with ``yaml_load_typed``.

(No ``from __future__ import annotations`` here: Drake's YAML loader reads
the field types at run time.)

A scenario file names every choice a run makes: what the hands are commanded
to do, how the robot walks, how the simulated robot differs from the
controllers' model, the sensor noise and its seed, and what is recorded.
An unknown key or a bad value fails before anything is simulated, with a
one-line message that names the key and the file.
"""


import dataclasses
import math
import re
from pathlib import Path

from pydrake.common.yaml import yaml_load_typed

from handwalk.errors import ScenarioError
from handwalk.model.plant import ModelError

HAND_COMMAND_KINDS = ("fixed", "circle")
EMERGENCY_MODES = ("release", "limp")
SIDES = ("l", "r")


@dataclasses.dataclass
class HandCommandConfig:
    """The desired hand trajectory in world, the system's only input.

    kind: ``fixed`` holds both hands at their start poses; ``circle`` moves
        the ``moving`` hands around a circle in the world y–z plane.
    moving: which hands move (``l``, ``r``).
    offset_m: added to the start position of the moving hands, world (m).
    radius_m, period_s: the circle (m, s). It starts at its lowest point.
    emergency: the arm IK emergency mode of each hand, ``release`` (hand in
        the air) or ``limp`` (hand grasping something fixed to the world).
    """

    kind: str = "fixed"
    moving: list[str] = dataclasses.field(default_factory=lambda: ["r"])
    offset_m: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    radius_m: float = 0.05
    period_s: float = 2.5
    emergency: dict[str, str] = dataclasses.field(
        default_factory=lambda: {"l": "release", "r": "release"}
    )


@dataclasses.dataclass
class CompensatorConfig:
    """The 1 kHz balance compensator (see :mod:`handwalk.walking.balance`).

    feedback: switch the sensor feedback on or off (the pattern is then
        played open loop, hands still at the input).
    """

    feedback: bool = True
    mass_ratio: float = 3.0
    damping_ratio: float = 1.0
    stiffness: float = 2.0
    k_tilt: float = 1.0
    limit_m: float = 0.03


@dataclasses.dataclass
class SensorNoiseConfig:
    """Standard deviations of white sensor noise, sampled at 1 kHz."""

    encoder_rad: float = 0.0
    gyro_rad_s: float = 0.0
    imu_orientation_rad: float = 0.0
    force_n: float = 0.0
    torque_nm: float = 0.0


@dataclasses.dataclass
class RecordingConfig:
    """The offline Meshcat recording."""

    enabled: bool = True
    frame_rate_hz: float = 30.0


@dataclasses.dataclass
class Scenario:
    name: str = ""
    description: str = ""
    duration_s: float = 5.0
    settle_s: float = 0.5
    seed: int = 0
    hand_command: HandCommandConfig = dataclasses.field(default_factory=HandCommandConfig)
    compensator: CompensatorConfig = dataclasses.field(default_factory=CompensatorConfig)
    model_error: ModelError = dataclasses.field(default_factory=ModelError)
    ground_tilt_deg: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    sensor_noise: SensorNoiseConfig = dataclasses.field(default_factory=SensorNoiseConfig)
    recording: RecordingConfig = dataclasses.field(default_factory=RecordingConfig)


def _check(cond: bool, key: str, message: str) -> None:
    if not cond:
        raise ScenarioError(f"{key}: {message}")


def _finite(*values: float) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


def validate(s: Scenario) -> None:
    """Raises :class:`ScenarioError` naming the first bad key."""
    _check(bool(s.name), "name", "must be a non-empty string")
    _check(_finite(s.duration_s) and s.duration_s > 0.0, "duration_s", f"must be > 0, got {s.duration_s}")
    _check(
        _finite(s.settle_s) and 0.0 <= s.settle_s < s.duration_s,
        "settle_s", f"must be in [0, duration_s), got {s.settle_s}",
    )
    h = s.hand_command
    _check(h.kind in HAND_COMMAND_KINDS, "hand_command.kind", f"must be one of {HAND_COMMAND_KINDS}, got {h.kind!r}")
    _check(all(m in SIDES for m in h.moving), "hand_command.moving", f"sides must be 'l' or 'r', got {h.moving}")
    _check(len(h.offset_m) == 3 and _finite(*h.offset_m), "hand_command.offset_m", "must be 3 finite numbers")
    _check(_finite(h.radius_m) and h.radius_m >= 0.0, "hand_command.radius_m", f"must be >= 0, got {h.radius_m}")
    _check(_finite(h.period_s) and h.period_s > 0.0, "hand_command.period_s", f"must be > 0, got {h.period_s}")
    for side, mode in h.emergency.items():
        _check(side in SIDES, "hand_command.emergency", f"unknown hand {side!r}")
        _check(mode in EMERGENCY_MODES, f"hand_command.emergency.{side}", f"must be one of {EMERGENCY_MODES}, got {mode!r}")
    c = s.compensator
    for key in ("stiffness", "k_tilt", "limit_m"):
        v = getattr(c, key)
        _check(_finite(v) and v >= 0.0, f"compensator.{key}", f"must be >= 0, got {v}")
    _check(_finite(c.mass_ratio) and c.mass_ratio > 1.0, "compensator.mass_ratio", "must be > 1 (stability)")
    _check(_finite(c.damping_ratio) and c.damping_ratio > 0.0, "compensator.damping_ratio", "must be > 0")
    e = s.model_error
    _check(_finite(e.mass_scale) and 0.2 <= e.mass_scale <= 5.0, "model_error.mass_scale", "must be in [0.2, 5]")
    _check(_finite(e.gain_scale) and 0.01 <= e.gain_scale <= 10.0, "model_error.gain_scale", "must be in [0.01, 10]")
    _check(len(e.com_offset) == 3 and _finite(*e.com_offset), "model_error.com_offset", "must be 3 finite numbers")
    _check(_finite(e.torso_mass_kg) and e.torso_mass_kg >= 0.0, "model_error.torso_mass_kg", "must be >= 0")
    _check(len(s.ground_tilt_deg) == 2 and _finite(*s.ground_tilt_deg)
           and all(abs(a) <= 15.0 for a in s.ground_tilt_deg), "ground_tilt_deg", "must be 2 angles within ±15°")
    for f in dataclasses.fields(s.sensor_noise):
        v = getattr(s.sensor_noise, f.name)
        _check(_finite(v) and v >= 0.0, f"sensor_noise.{f.name}", f"must be >= 0, got {v}")
    _check(_finite(s.recording.frame_rate_hz) and 1.0 <= s.recording.frame_rate_hz <= 120.0,
           "recording.frame_rate_hz", "must be in [1, 120]")


def _name_bad_value(text: str, message: str) -> str:
    """Finds the key whose value a YAML conversion error quotes."""
    m = re.search(r"'([^']*)'", message)
    if m:
        for line in text.splitlines():
            k = re.match(rf"\s*([A-Za-z_][\w]*)\s*:\s*['\"]?{re.escape(m.group(1))}['\"]?\s*(#.*)?$", line)
            if k:
                return f"{k.group(1)}: {message}"
    return message


def load_scenario(path: str | Path) -> Scenario:
    """Loads and validates a scenario file.

    Raises :class:`ScenarioError` (one line, naming the file and the key) for
    a missing file, a YAML typo, an unknown key or a bad value.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    text = path.read_text()
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text)
    except (RuntimeError, ValueError, TypeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ScenarioError(f"{path.name}: {_name_bad_value(text, first)}") from None
    try:
        validate(scenario)
    except ScenarioError as exc:
        raise ScenarioError(f"{path.name}: {exc}") from None
    return scenario
