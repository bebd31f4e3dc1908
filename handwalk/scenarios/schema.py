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
import typing
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from handwalk.errors import ScenarioError
from handwalk.model.plant import ModelError
from handwalk.systems.compensator import CompensatorSettings
from handwalk.walking.balance import ComplianceGains, StabilizerGains
from handwalk.walking.step_adjustment import StepAdjustmentLimits

HAND_COMMAND_KINDS = ("fixed", "circle", "linear", "follow_walk")
EMERGENCY_MODES = ("release", "limp")
SIDES = ("l", "r")
# A scenario is a page of YAML; anything this large is not one (and would
# make the YAML parser the slow part).
MAX_SCENARIO_BYTES = 1_000_000


@dataclasses.dataclass
class HandCommandConfig:
    """The desired hand trajectory in world, the system's only input.

    kind: ``fixed`` holds both hands at their start poses; ``circle`` moves
        the ``moving`` hands around a circle in the world y–z plane;
        ``linear`` translates them at ``velocity_m_s`` (world) from
        ``move_start_s`` for ``move_duration_s``, with 0.5 s smooth ramps;
        ``follow_walk`` carries both hands along the planned walking frame
        (they keep their start pose relative to it, turning with the walk).
    moving: which hands move (``l``, ``r``).
    offset_m: added to the start position of the moving hands, world (m).
    yaw_deg: the moving hands' start orientation turned about the world
        vertical through the hand point (deg).
    max_speed_m_s, max_angular_speed_rad_s, jump_omega_rad_s: the jump
        filter between the command and the controllers
        (:mod:`handwalk.walking.hand_filter`): a change up to these speeds
        reaches the arms on the next tick; a faster one, a jump, is reached
        by a critically damped approach of natural frequency
        ``jump_omega_rad_s`` (within 1 % after 6.64/ω s).
    radius_m, period_s: the circle (m, s). It starts at its lowest point.
    emergency: the arm IK emergency mode of each hand, ``release`` (hand in
        the air) or ``limp`` (hand grasping something fixed to the world).
    """

    kind: str = "fixed"
    moving: list[str] = dataclasses.field(default_factory=lambda: ["r"])
    offset_m: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    radius_m: float = 0.05
    period_s: float = 2.5
    velocity_m_s: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    move_start_s: float = 0.0
    move_duration_s: float = 0.0
    emergency: dict[str, str] = dataclasses.field(
        default_factory=lambda: {"l": "release", "r": "release"}
    )
    yaw_deg: float = 0.0
    max_speed_m_s: float = 0.5
    max_angular_speed_rad_s: float = 2.0
    jump_omega_rad_s: float = 4.0


def build_from(math_type: type, block, **overrides):
    """A ``math_type`` (a dataclass) built from the same-named fields of the
    config block ``block``, whose YAML keys repeat the math type's; each of
    ``overrides`` replaces the value of its field."""
    values = {f.name: getattr(block, f.name) for f in dataclasses.fields(math_type) if f.name not in overrides}
    return math_type(**values, **overrides)


def gain_keys(gains_type: type, method: str) -> type:
    """A YAML block whose keys are the fields of a frozen gains dataclass.

    Returns a mutable dataclass (the typed loader sets its fields one by one)
    with ``gains_type``'s field names, types and defaults, and a method named
    ``method`` that builds the ``gains_type`` the keys hold. A config block
    derives from it, so that its gain keys are the math type's fields and not
    a copy of them.
    """
    hints = typing.get_type_hints(gains_type)

    def build(self):
        return build_from(gains_type, self)

    build.__name__ = method
    build.__doc__ = f"The :class:`{gains_type.__name__}` these keys hold."
    fields = [(f.name, hints[f.name], dataclasses.field(default=f.default)) for f in dataclasses.fields(gains_type)]
    return dataclasses.make_dataclass(f"{gains_type.__name__}Keys", fields, namespace={method: build})


@dataclasses.dataclass
class StepLimitsConfig(gain_keys(StepAdjustmentLimits, "limits")):
    """The step adjustment's gains and gait limits: the keys of
    :class:`handwalk.walking.step_adjustment.StepAdjustmentLimits` (with
    their defaults and units there), and ``limits()`` builds them."""


@dataclasses.dataclass
class StabilizerConfig(gain_keys(StabilizerGains, "gains")):
    """The fast DCM stabilizer: its gains are the keys of
    :class:`handwalk.walking.balance.StabilizerGains` (with their defaults
    and units there), and ``gains()`` builds them.

    enabled: switch it on or off (the slow compliance stays as it is).
    step_adjustment: with it, move the next footprint by the capture-point
        error (:mod:`handwalk.walking.step_adjustment`) when walking.
    step_limits: the step adjustment's gains and limits. They act only
        where the step adjustment runs: on a footstep list (no
        ``planner:``) with the feedback, the stabilizer and
        ``step_adjustment`` on.
    """

    enabled: bool = True
    step_adjustment: bool = True
    step_limits: StepLimitsConfig = dataclasses.field(default_factory=StepLimitsConfig)


@dataclasses.dataclass
class CompensatorConfig(gain_keys(ComplianceGains, "compliance_gains")):
    """The 1 kHz balance compensator (see :mod:`handwalk.walking.balance`):
    the slow compliance's gains are the keys of
    :class:`handwalk.walking.balance.ComplianceGains` (with their defaults
    and units there), and ``compliance_gains()`` builds them.

    feedback: switch the sensor feedback on or off (the pattern is then
        played open loop, hands still at the input).
    stabilizer: the fast stabilizer beside the slow compliance.
    velocity_filter_s: τ (s) of the low-pass of the arms' velocity
        feed-forward (:mod:`handwalk.systems.compensator`); 0: unfiltered.
    """

    feedback: bool = True
    velocity_filter_s: float = CompensatorSettings.velocity_filter_s
    stabilizer: StabilizerConfig = dataclasses.field(default_factory=StabilizerConfig)


@dataclasses.dataclass
class WalkingConfig:
    """A fixed footstep list for the pattern generator (until the torso
    planner chooses the footprints from the hand command).

    enabled: walk at all; otherwise the robot stands on a constant reference.
    start_s: when the first step's double support begins (s). The default
        1.5 s of standing is a realistic lead: the ZMP excursion a LIPM at
        rest needs to start swaying scales as e^{−ω start_s}, about 0.4 mm at
        1.5 s against 18 mm at 0.5 s, and no Eq. 5 correction that keeps
        the torso's current state can remove it.
    num_steps: how many steps.
    step_length_m: advance of the walking frame per step (m, negative
        backwards); 0 steps in place.
    lateral_step_m: sideways distance each foot moves at its step (m, + to
        the left): the foot on the side of the motion steps out, the other
        follows back to the stance width, so the stance never narrows.
    turn_deg: heading change per step (deg), from step ``turn_from`` on.
    first_swing: the foot that steps first, ``l`` or ``r``.
    period_s, double_support_ratio, clearance_m: the step timing and the swing
        foot's clearance (s, fraction, m).
    preview_steps: steps in each plan the generator receives (>= 2).
    """

    enabled: bool = False
    start_s: float = 1.5
    num_steps: int = 10
    step_length_m: float = 0.0
    lateral_step_m: float = 0.0
    turn_deg: float = 0.0
    turn_from: int = 0
    first_swing: str = "r"
    period_s: float = 0.8
    double_support_ratio: float = 0.2
    clearance_m: float = 0.04
    preview_steps: int = 3


@dataclasses.dataclass
class PushConfig:
    """A push on the torso: a constant world force (N) applied at the torso
    origin from ``time_s`` for ``duration_s`` (an impulse of force × duration)."""

    time_s: float = 1.0
    duration_s: float = 0.1
    force_n: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclasses.dataclass
class SensorNoiseConfig:
    """The sensors' errors, by default at datasheet levels (models/README.md,
    "Sensors"): white noise sampled at 1 kHz (standard deviations), the
    encoders' counts per turn, and each F/T channel's constant offset
    (standard deviation of a seeded draw, removed by the feet's tare). Any
    of them can be set to 0 (``encoder_counts_per_rev: 0``: no
    quantization). Each key is a field of
    :class:`handwalk.systems.sensors.SensorNoise`, which is built from them
    as they are."""

    encoder_rad: float = 2e-4
    encoder_counts_per_rev: int = 2**17
    gyro_rad_s: float = 5e-3
    imu_orientation_rad: float = 2e-3
    force_n: float = 1.0
    torque_nm: float = 0.05
    force_bias_n: float = 3.0
    torque_bias_nm: float = 0.15
    accelerometer_m_s2: float = 0.05


@dataclasses.dataclass
class EstimatorConfig:
    """The controllers' filters of the sensor readings.

    attitude_time_constant_s: τ of the gyro/IMU attitude filter (s); unset,
        it is the steady-state Kalman choice for ``sensor_noise``
        (:mod:`handwalk.kinematics.attitude`; 0.4 s at the defaults, and no
        filtering for a noise-free IMU orientation).
    zmp_time_constant_s: τ of the measured ZMP's first-order low-pass (s);
        it is also the filter's delay. 0: unfiltered.
    foot_tare: learn and remove each foot F/T sensor's offset while that
        foot is in the air.
    acceleration_model_error_m_s2: the part of the torso acceleration
        the accelerometer-driven prediction of the dead-reckoned position
        gets wrong beyond the IMU's noise (m/s², white): the plant's
        step-averaged acceleration, a support sole that rolls, a joint that
        gives. With the sensor noise it sets the gains of the torso
        position's tracker (:mod:`handwalk.systems.estimator`); larger
        follows the leg chain more closely, with more of its noise.
    """

    attitude_time_constant_s: typing.Optional[float] = None
    zmp_time_constant_s: float = 0.003
    foot_tare: bool = True
    acceleration_model_error_m_s2: float = 0.02


@dataclasses.dataclass
class RecordingConfig:
    """The offline Meshcat recording."""

    enabled: bool = True
    frame_rate_hz: float = 30.0


@dataclasses.dataclass
class GuidedConfig:
    """Force-guided walking (paper Sec. 7.3): a simulated person leads the
    robot by one hand (:func:`handwalk.scenarios.world.add_person`), and
    the hand command is the admittance of the tared wrist force
    (:mod:`handwalk.walking.force_guidance`).

    side: the guided hand, ``l`` or ``r``.
    hand_held_in: ``world`` (the paper: the hand stays at the command) or
        ``torso`` (the A/B: the hands ride on the torso, moved by its sway
        and balance compensation, and the command only leads the walk).
    forward_m, turn_deg, turn_radius_m, then_m: the person's path from the
        robot's hand, world +x first, positive turns to the left (m, deg).
    peak_speed_m_s: the minimum-jerk profile's peak speed (m/s).
    start_s: when the person starts walking (s).
    yield_force_n, stop_force_n: the arm's pull at which the person starts
        to slow down for the robot, and at which they wait (N;
        :func:`handwalk.scenarios.world.person_pace`). ``.inf`` for
        ``stop_force_n``: the person walks on time whatever the robot does.
    arm_stiffness_n_m, arm_damping_n_s_m, arm_torque_stiffness_nm_rad,
        arm_torque_damping_nm_s_rad: the person's arm impedance.
    damping_n_s_m, damping_nm_s_rad: the admittance's virtual dampers B_t,
        B_r (the hand moves at f / B_t, turns at τ / B_r).
    force_deadband_n, torque_deadband_nm, max_speed_m_s, max_rate_rad_s:
        its deadbands and saturations.
    filter_time_constant_s: the low-pass filter on the tared wrench (s),
        which keeps the hand's own inertia from destabilizing the admittance
        (:mod:`handwalk.walking.force_guidance`).
    translation_axes, rotation_axes: world axes the hand may move along and
        turn about (0/1 each).
    tare_start_s, tare_duration_s: the window over which the initial wrist
        reading is averaged and then subtracted (s).
    """

    side: str = "r"
    hand_held_in: str = "world"
    forward_m: float = 2.0
    turn_deg: float = 90.0
    turn_radius_m: float = 0.5
    then_m: float = 1.0
    peak_speed_m_s: float = 0.25
    start_s: float = 2.0
    yield_force_n: float = 10.0
    stop_force_n: float = 25.0
    arm_stiffness_n_m: float = 300.0
    arm_damping_n_s_m: float = 20.0
    arm_torque_stiffness_nm_rad: float = 8.0
    arm_torque_damping_nm_s_rad: float = 0.3
    damping_n_s_m: float = 30.0
    damping_nm_s_rad: float = 3.0
    force_deadband_n: float = 2.0
    torque_deadband_nm: float = 0.3
    max_speed_m_s: float = 0.4
    max_rate_rad_s: float = 0.6
    filter_time_constant_s: float = 0.1
    translation_axes: list[float] = dataclasses.field(default_factory=lambda: [1.0, 1.0, 0.0])
    rotation_axes: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 1.0])
    tare_start_s: float = 0.2
    tare_duration_s: float = 0.3


def validate_guided(g: GuidedConfig) -> None:
    """Raises :class:`ScenarioError` naming the first bad ``guided`` key."""
    _check(g.side in SIDES, "guided.side", f"must be 'l' or 'r', got {g.side!r}")
    _check(g.hand_held_in in ("world", "torso"), "guided.hand_held_in", f"must be 'world' or 'torso', got {g.hand_held_in!r}")
    for key in ("forward_m", "turn_radius_m", "then_m", "force_deadband_n", "torque_deadband_nm",
                "arm_stiffness_n_m", "arm_damping_n_s_m", "arm_torque_stiffness_nm_rad",
                "arm_torque_damping_nm_s_rad"):
        v = getattr(g, key)
        _check(_finite(v) and v >= 0.0, f"guided.{key}", f"must be >= 0, got {v}")
    _check(_finite(g.turn_deg) and abs(g.turn_deg) <= 180.0, "guided.turn_deg", "must be within ±180°")
    for key in ("peak_speed_m_s", "damping_n_s_m", "damping_nm_s_rad", "max_speed_m_s", "max_rate_rad_s",
                "tare_duration_s", "filter_time_constant_s"):
        v = getattr(g, key)
        _check(_finite(v) and v > 0.0, f"guided.{key}", f"must be > 0, got {v}")
    _check(g.peak_speed_m_s <= 1.0, "guided.peak_speed_m_s", "must be <= 1 m/s (a walking person)")
    _check(_finite(g.tare_start_s) and g.tare_start_s >= 1e-3, "guided.tare_start_s", "must be >= 0.001 s")
    _check(_finite(g.start_s) and g.start_s >= g.tare_start_s + g.tare_duration_s, "guided.start_s",
           "the person must start after the tare window")
    _check(_finite(g.yield_force_n) and g.yield_force_n >= 0.0, "guided.yield_force_n",
           f"must be >= 0, got {g.yield_force_n}")
    _check(not math.isnan(g.stop_force_n) and g.stop_force_n > g.yield_force_n, "guided.stop_force_n",
           f"must be above guided.yield_force_n ({g.yield_force_n}), got {g.stop_force_n}")
    for key in ("translation_axes", "rotation_axes"):
        axes = getattr(g, key)
        _check(len(axes) == 3 and all(a in (0, 1) for a in axes), f"guided.{key}", "must be three 0/1 flags")


@dataclasses.dataclass
class PlannerConfig:
    """The torso transition / footprint planner (Sec. 6), which replaces the
    footstep list: the robot decides where to step from the hand command.
    The step timing is ``walking``'s (``walking.enabled`` must be true).

    follow: the hands the torso follows (their midpoint and mean heading).
    predictor: the hand prediction over the next step, ``constant_velocity``
        (the paper) or ``filtered`` (filtered velocity and acceleration).
    filter_s, accel_horizon_s: the predictor's filter time constant and how
        long it carries an acceleration on (s).
    stride_forward_m, stride_back_m, side_out_m, side_in_m, turn_deg: step
        limits relative to the support sole (m, deg).
    start_lead_s: standing time from deciding to walk to the first step (s).
    arrival_m, arrival_deg: how close the walking frame must come to its
        target for the walk to stop (m, deg).
    """

    follow: list[str] = dataclasses.field(default_factory=lambda: ["l", "r"])
    predictor: str = "filtered"
    filter_s: float = 0.05
    accel_horizon_s: float = 0.5
    stride_forward_m: float = 0.2
    stride_back_m: float = 0.1
    side_out_m: float = 0.08
    side_in_m: float = 0.04
    turn_deg: float = 15.0
    start_lead_s: float = 0.5
    arrival_m: float = 0.02
    arrival_deg: float = 3.0


@dataclasses.dataclass
class TeleopConfig:
    """Teleoperation (Sec. 7.2): a scripted world twist [ω; v] (rad/s, m/s)
    at a control point, which replaces the hand command profile.

    driven: the hands that move with the control point.
    anchor: where the control point sits: ``midpoint`` of the two hands
        (offset in world axes) or a hand ``l``/``r`` (offset in its frame).
    offset_m: the control point's offset from the anchor (m).
    max_linear_m_s, max_angular_rad_s: the speed saturation.
    times_s, twists: the profile's knots (s; 6 numbers each), linear between.
    """

    driven: list[str] = dataclasses.field(default_factory=lambda: ["l", "r"])
    anchor: str = "midpoint"
    offset_m: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    max_linear_m_s: float = 0.3
    max_angular_rad_s: float = 0.6
    times_s: list[float] = dataclasses.field(default_factory=lambda: [0.0])
    twists: list[list[float]] = dataclasses.field(default_factory=lambda: [[0.0] * 6])


@dataclasses.dataclass
class ChairConfig:
    """A free office chair in front of the robot (Sec. 7.2, Fig. 6).

    mass_kg: its mass (kg). friction: the combined friction coefficient of
    its feet on the floor. gap_m: the backrest's rear face ahead of the
    hands' front at the start (m). y_m: its lateral position (m, world).
    """

    mass_kg: float = 6.0
    friction: float = 0.1
    gap_m: float = 0.005
    y_m: float = 0.0


@dataclasses.dataclass
class WorldConfig:
    """Objects around the robot (see :mod:`handwalk.scenarios.world`)."""

    chair: typing.Optional[ChairConfig] = None


@dataclasses.dataclass
class ReachingConfig:
    """Reaching while walking by stereo visual feedback (Sec. 7.4).

    side: the reaching hand (it carries the marker).
    table_top_m: the table's top face centre (m, world); table_size_m: the
        top's size and thickness (m). object_xy_m: where the object stands
        on it (m, world); object_edge_m, object_mass_kg: the box object's square side and mass.
    camera_width, camera_height, fov_y_deg, camera_rate_hz: the two head
        cameras (pixels, deg, Hz).
    neck_start_rad: the neck's pan and tilt at the start (rad).
    object_height_m: the object's height (m); its marker sits on its top.
    gain_per_s, max_speed_m_s: the visual servo (1/s, m/s) toward the
        pre-grasp point, ``pre_grasp_m`` back from the grasp along the hand's
        pointing axis (m); final_speed_m_s: the speed limit from there on.
    grasp_radius_m, grasp_frames: the hand grasps after this many
        consecutive camera frames within this distance of its grasp position
        (m). lift_height_m: then lifts (m).
    """

    side: str = "r"
    table_top_m: list[float] = dataclasses.field(default_factory=lambda: [1.25, -0.25, 0.72])
    table_size_m: list[float] = dataclasses.field(default_factory=lambda: [0.5, 0.6, 0.04])
    object_xy_m: list[float] = dataclasses.field(default_factory=lambda: [1.1, -0.25])
    object_edge_m: float = 0.05
    object_mass_kg: float = 0.2
    camera_width: int = 320
    camera_height: int = 240
    fov_y_deg: float = 60.0
    camera_rate_hz: float = 15.0
    neck_start_rad: list[float] = dataclasses.field(default_factory=lambda: [-0.4, 0.6])
    gain_per_s: float = 1.0
    max_speed_m_s: float = 0.12
    grasp_radius_m: float = 0.015
    grasp_frames: int = 4
    lift_height_m: float = 0.1
    object_height_m: float = 0.15
    pre_grasp_m: float = 0.08
    final_speed_m_s: float = 0.04


@dataclasses.dataclass
class Scenario:
    name: str = ""
    description: str = ""
    duration_s: float = 5.0
    settle_s: float = 0.5
    seed: int = 0
    hand_command: HandCommandConfig = dataclasses.field(default_factory=HandCommandConfig)
    compensator: CompensatorConfig = dataclasses.field(default_factory=CompensatorConfig)
    walking: WalkingConfig = dataclasses.field(default_factory=WalkingConfig)
    push: typing.Optional[PushConfig] = None
    model_error: ModelError = dataclasses.field(default_factory=ModelError)
    ground_tilt_deg: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    sensor_noise: SensorNoiseConfig = dataclasses.field(default_factory=SensorNoiseConfig)
    estimator: EstimatorConfig = dataclasses.field(default_factory=EstimatorConfig)
    recording: RecordingConfig = dataclasses.field(default_factory=RecordingConfig)
    guided: typing.Optional[GuidedConfig] = None
    planner: typing.Optional[PlannerConfig] = None
    teleop: typing.Optional[TeleopConfig] = None
    world: typing.Optional[WorldConfig] = None
    reaching: typing.Optional[ReachingConfig] = None
    ground_friction: float = 1.0


def _check(cond: bool, key: str, message: str) -> None:
    if not cond:
        raise ScenarioError(f"{key}: {message}")


def _finite(*values: float) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


def validate(s: Scenario) -> None:
    """Raises :class:`ScenarioError` naming the first bad key."""
    _check(bool(s.name), "name", "must be a non-empty string")
    _check(isinstance(s.seed, int) and 0 <= s.seed < 2**32, "seed", f"must be an integer in [0, 2^32), got {s.seed}")
    _check(_finite(s.duration_s) and s.duration_s > 0.0, "duration_s", f"must be > 0, got {s.duration_s}")
    _check(
        _finite(s.settle_s) and 0.0 <= s.settle_s < s.duration_s,
        "settle_s", f"must be in [0, duration_s), got {s.settle_s}",
    )
    h = s.hand_command
    _check(h.kind in HAND_COMMAND_KINDS, "hand_command.kind", f"must be one of {HAND_COMMAND_KINDS}, got {h.kind!r}")
    _check(all(m in SIDES for m in h.moving) and len(set(h.moving)) == len(h.moving),
           "hand_command.moving", f"sides must be distinct 'l' or 'r', got {h.moving}")
    _check(len(h.offset_m) == 3 and _finite(*h.offset_m), "hand_command.offset_m", "must be 3 finite numbers")
    _check(_finite(h.radius_m) and h.radius_m >= 0.0, "hand_command.radius_m", f"must be >= 0, got {h.radius_m}")
    _check(_finite(h.period_s) and h.period_s > 0.0, "hand_command.period_s", f"must be > 0, got {h.period_s}")
    _check(len(h.velocity_m_s) == 3 and _finite(*h.velocity_m_s) and max(map(abs, h.velocity_m_s)) <= 1.0,
           "hand_command.velocity_m_s", "must be 3 finite numbers within ±1 m/s")
    _check(_finite(h.move_start_s, h.move_duration_s) and h.move_start_s >= 0.0 and h.move_duration_s >= 0.0,
           "hand_command.move_start_s", "move_start_s and move_duration_s must be >= 0")
    _check(_finite(h.yaw_deg) and abs(h.yaw_deg) <= 90.0, "hand_command.yaw_deg", f"must be within ±90°, got {h.yaw_deg}")
    for key in ("max_speed_m_s", "max_angular_speed_rad_s", "jump_omega_rad_s"):
        v = getattr(h, key)
        _check(_finite(v) and v > 0.0, f"hand_command.{key}", f"must be > 0, got {v}")
    _check(h.kind != "follow_walk" or s.walking.enabled, "hand_command.kind",
           "follow_walk needs walking.enabled: true")
    for side, mode in h.emergency.items():
        _check(side in SIDES, "hand_command.emergency", f"unknown hand {side!r}")
        _check(mode in EMERGENCY_MODES, f"hand_command.emergency.{side}", f"must be one of {EMERGENCY_MODES}, got {mode!r}")
    c = s.compensator
    for key in ("stiffness", "k_tilt", "limit_m", "velocity_filter_s"):
        v = getattr(c, key)
        _check(_finite(v) and v >= 0.0, f"compensator.{key}", f"must be >= 0, got {v}")
    _check(_finite(c.mass_ratio) and c.mass_ratio > 1.0, "compensator.mass_ratio", "must be > 1 (stability)")
    _check(_finite(c.damping_ratio) and c.damping_ratio > 0.0, "compensator.damping_ratio", "must be > 0")
    st = c.stabilizer
    for key in ("k_dcm", "k_zmp", "leak", "limit_m"):
        v = getattr(st, key)
        _check(_finite(v) and v >= 0.0, f"compensator.stabilizer.{key}", f"must be >= 0, got {v}")
    _check(_finite(st.filter_s) and 0.0 < st.filter_s <= 1.0, "compensator.stabilizer.filter_s",
           f"must be in (0, 1] s, got {st.filter_s}")
    for f in dataclasses.fields(StepAdjustmentLimits):
        v = getattr(st.step_limits, f.name)
        _check(_finite(v) and v >= 0.0, f"compensator.stabilizer.step_limits.{f.name}", f"must be >= 0, got {v}")
    w = s.walking
    _check(_finite(w.start_s) and w.start_s >= 0.0, "walking.start_s", "must be >= 0")
    _check(isinstance(w.num_steps, int) and 0 <= w.num_steps <= 200, "walking.num_steps", "must be in [0, 200]")
    _check(_finite(w.step_length_m) and abs(w.step_length_m) <= 0.25, "walking.step_length_m",
           f"must be within ±0.25 m, got {w.step_length_m}")
    _check(_finite(w.lateral_step_m) and abs(w.lateral_step_m) <= 0.15, "walking.lateral_step_m",
           f"must be within ±0.15 m, got {w.lateral_step_m}")
    _check(_finite(w.turn_deg) and abs(w.turn_deg) <= 30.0, "walking.turn_deg", "must be within ±30°")
    _check(isinstance(w.turn_from, int) and w.turn_from >= 0, "walking.turn_from", "must be >= 0")
    _check(w.first_swing in SIDES, "walking.first_swing", f"must be 'l' or 'r', got {w.first_swing!r}")
    _check(_finite(w.period_s) and 0.3 <= w.period_s <= 3.0, "walking.period_s", "must be in [0.3, 3] s")
    _check(_finite(w.double_support_ratio) and 0.05 <= w.double_support_ratio <= 0.8,
           "walking.double_support_ratio", "must be in [0.05, 0.8]")
    _check(_finite(w.clearance_m) and 0.0 <= w.clearance_m <= 0.15, "walking.clearance_m", "must be in [0, 0.15] m")
    _check(isinstance(w.preview_steps, int) and w.preview_steps >= 2, "walking.preview_steps", "must be >= 2")
    if s.push is not None:
        p = s.push
        _check(_finite(p.time_s) and p.time_s >= 0.0, "push.time_s", "must be >= 0")
        _check(_finite(p.duration_s) and p.duration_s > 0.0, "push.duration_s", "must be > 0")
        _check(len(p.force_n) == 3 and _finite(*p.force_n), "push.force_n", "must be 3 finite numbers")
    e = s.model_error
    _check(_finite(e.mass_scale) and 0.2 <= e.mass_scale <= 5.0, "model_error.mass_scale", "must be in [0.2, 5]")
    _check(_finite(e.gain_scale) and 0.01 <= e.gain_scale <= 10.0, "model_error.gain_scale", "must be in [0.01, 10]")
    _check(len(e.com_offset) == 3 and _finite(*e.com_offset), "model_error.com_offset", "must be 3 finite numbers")
    _check(_finite(e.torso_mass_kg) and e.torso_mass_kg >= 0.0, "model_error.torso_mass_kg", "must be >= 0")
    _check(_finite(e.flex.stiffness) and (e.flex.stiffness == 0.0 or e.flex.stiffness >= 100.0),
           "model_error.flex.stiffness", f"must be 0 (rigid) or >= 100 N·m/rad, got {e.flex.stiffness}")
    _check(_finite(e.flex.damping) and e.flex.damping >= 0.0, "model_error.flex.damping",
           f"must be >= 0, got {e.flex.damping}")
    _check(len(s.ground_tilt_deg) == 2 and _finite(*s.ground_tilt_deg)
           and all(abs(a) <= 15.0 for a in s.ground_tilt_deg), "ground_tilt_deg", "must be 2 angles within ±15°")
    for f in dataclasses.fields(s.sensor_noise):
        v = getattr(s.sensor_noise, f.name)
        if f.name == "encoder_counts_per_rev":
            _check(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 2**32,
                   "sensor_noise.encoder_counts_per_rev", f"must be an integer in [0, 2^32], got {v}")
            continue
        _check(_finite(v) and v >= 0.0, f"sensor_noise.{f.name}", f"must be >= 0, got {v}")
    est = s.estimator
    _check(est.attitude_time_constant_s is None
           or (_finite(est.attitude_time_constant_s) and 0.0 <= est.attitude_time_constant_s <= 10.0),
           "estimator.attitude_time_constant_s", f"must be in [0, 10] s, got {est.attitude_time_constant_s}")
    _check(_finite(est.zmp_time_constant_s) and 0.0 <= est.zmp_time_constant_s <= 0.1,
           "estimator.zmp_time_constant_s", f"must be in [0, 0.1] s, got {est.zmp_time_constant_s}")
    _check(isinstance(est.foot_tare, bool), "estimator.foot_tare", f"must be true or false, got {est.foot_tare!r}")
    _check(_finite(est.acceleration_model_error_m_s2) and 0.0 < est.acceleration_model_error_m_s2 <= 1000.0,
           "estimator.acceleration_model_error_m_s2",
           f"must be in (0, 1000] m/s², got {est.acceleration_model_error_m_s2}")
    if s.planner is not None:
        _validate_planner(s)
    if s.teleop is not None:
        _validate_teleop(s.teleop)
    if s.world is not None and s.world.chair is not None:
        c = s.world.chair
        _check(_finite(c.mass_kg) and 1.0 <= c.mass_kg <= 30.0, "world.chair.mass_kg", "must be in [1, 30] kg")
        _check(_finite(c.friction) and 0.01 <= c.friction <= 1.0, "world.chair.friction", "must be in [0.01, 1]")
        _check(_finite(c.gap_m) and 0.0 <= c.gap_m <= 0.1, "world.chair.gap_m", "must be in [0, 0.1] m")
        _check(_finite(c.y_m) and abs(c.y_m) <= 0.5, "world.chair.y_m", "must be within ±0.5 m")
    if s.reaching is not None:
        _validate_reaching(s)
    _check(_finite(s.ground_friction) and 0.05 <= s.ground_friction <= 2.0, "ground_friction", "must be in [0.05, 2]")
    _check(_finite(s.recording.frame_rate_hz) and 1.0 <= s.recording.frame_rate_hz <= 120.0,
           "recording.frame_rate_hz", "must be in [1, 120]")
    if s.guided is not None:
        validate_guided(s.guided)
        _check(s.teleop is None, "guided", "the force guidance is the hand command: a guided scenario has no teleop")


def _validate_reaching(s: Scenario) -> None:
    r = s.reaching
    _check(r.side in SIDES, "reaching.side", f"must be 'l' or 'r', got {r.side!r}")
    _check(s.planner is not None and s.walking.enabled, "reaching", "needs a planner and walking.enabled: true")
    _check(r.side in s.planner.follow, "planner.follow", "must include the reaching hand")
    _check(len(r.table_top_m) == 3 and _finite(*r.table_top_m) and 0.3 <= r.table_top_m[2] <= 1.2,
           "reaching.table_top_m", "must be 3 finite numbers, the top between 0.3 and 1.2 m high")
    _check(len(r.table_size_m) == 3 and _finite(*r.table_size_m) and min(r.table_size_m) > 0.0,
           "reaching.table_size_m", "must be 3 positive sizes (m)")
    _check(len(r.object_xy_m) == 2 and _finite(*r.object_xy_m), "reaching.object_xy_m", "must be 2 finite numbers")
    _check(_finite(r.object_edge_m) and 0.02 <= r.object_edge_m <= 0.15, "reaching.object_edge_m", "must be in [0.02, 0.15] m")
    _check(_finite(r.object_mass_kg) and 0.01 <= r.object_mass_kg <= 2.0, "reaching.object_mass_kg", "must be in [0.01, 2] kg")
    for key in ("camera_width", "camera_height"):
        v = getattr(r, key)
        _check(isinstance(v, int) and 32 <= v <= 1920, f"reaching.{key}", "must be an integer in [32, 1920]")
    _check(_finite(r.fov_y_deg) and 10.0 <= r.fov_y_deg <= 120.0, "reaching.fov_y_deg", "must be in [10, 120]°")
    _check(_finite(r.camera_rate_hz) and 1.0 <= r.camera_rate_hz <= 60.0, "reaching.camera_rate_hz", "must be in [1, 60] Hz")
    _check(len(r.neck_start_rad) == 2 and _finite(*r.neck_start_rad), "reaching.neck_start_rad", "must be 2 angles")
    _check(_finite(r.gain_per_s) and 0.0 < r.gain_per_s <= 10.0, "reaching.gain_per_s", "must be in (0, 10] 1/s")
    _check(_finite(r.max_speed_m_s) and 0.0 < r.max_speed_m_s <= 0.5, "reaching.max_speed_m_s", "must be in (0, 0.5] m/s")
    _check(_finite(r.grasp_radius_m) and 0.001 <= r.grasp_radius_m <= 0.05, "reaching.grasp_radius_m", "must be in [0.001, 0.05] m")
    _check(isinstance(r.grasp_frames, int) and 1 <= r.grasp_frames <= 100, "reaching.grasp_frames",
           "must be an integer in [1, 100]")
    _check(_finite(r.object_height_m) and 0.02 <= r.object_height_m <= 0.3, "reaching.object_height_m",
           "must be in [0.02, 0.3] m")
    _check(_finite(r.pre_grasp_m) and 0.0 <= r.pre_grasp_m <= 0.3, "reaching.pre_grasp_m", "must be in [0, 0.3] m")
    _check(_finite(r.final_speed_m_s) and 0.0 < r.final_speed_m_s <= 0.5, "reaching.final_speed_m_s",
           "must be in (0, 0.5] m/s")
    _check(_finite(r.lift_height_m) and 0.0 <= r.lift_height_m <= 0.3, "reaching.lift_height_m", "must be in [0, 0.3] m")


PREDICTORS = ("constant_velocity", "filtered")
TELEOP_ANCHORS = ("midpoint", "l", "r")


def _validate_planner(s: Scenario) -> None:
    p = s.planner
    _check(s.walking.enabled, "planner", "needs walking.enabled: true (the planner drives the pattern generator)")
    _check(len(p.follow) > 0 and all(m in SIDES for m in p.follow) and len(set(p.follow)) == len(p.follow),
           "planner.follow", f"must be distinct 'l' or 'r', got {p.follow}")
    _check(p.predictor in PREDICTORS, "planner.predictor", f"must be one of {PREDICTORS}, got {p.predictor!r}")
    _check(_finite(p.filter_s) and 0.0 < p.filter_s <= 1.0, "planner.filter_s", "must be in (0, 1] s")
    _check(_finite(p.accel_horizon_s) and 0.0 <= p.accel_horizon_s <= 3.0, "planner.accel_horizon_s", "must be in [0, 3] s")
    _check(_finite(p.stride_forward_m) and 0.0 <= p.stride_forward_m <= 0.3, "planner.stride_forward_m", "must be in [0, 0.3] m")
    _check(_finite(p.stride_back_m) and 0.0 <= p.stride_back_m <= 0.2, "planner.stride_back_m", "must be in [0, 0.2] m")
    _check(_finite(p.side_out_m) and 0.0 <= p.side_out_m <= 0.15, "planner.side_out_m", "must be in [0, 0.15] m")
    _check(_finite(p.side_in_m) and 0.0 <= p.side_in_m <= 0.05, "planner.side_in_m", "must be in [0, 0.05] m")
    _check(_finite(p.turn_deg) and 0.0 <= p.turn_deg <= 25.0, "planner.turn_deg", "must be in [0, 25]°")
    _check(_finite(p.start_lead_s) and 0.0 <= p.start_lead_s <= 5.0, "planner.start_lead_s", "must be in [0, 5] s")
    _check(_finite(p.arrival_m) and 0.001 <= p.arrival_m <= 0.2, "planner.arrival_m", "must be in [0.001, 0.2] m")
    _check(_finite(p.arrival_deg) and 0.1 <= p.arrival_deg <= 20.0, "planner.arrival_deg", "must be in [0.1, 20]°")


def _validate_teleop(t: TeleopConfig) -> None:
    _check(len(t.driven) > 0 and all(m in SIDES for m in t.driven) and len(set(t.driven)) == len(t.driven),
           "teleop.driven", f"must be distinct 'l' or 'r', got {t.driven}")
    _check(t.anchor in TELEOP_ANCHORS, "teleop.anchor", f"must be one of {TELEOP_ANCHORS}, got {t.anchor!r}")
    _check(len(t.offset_m) == 3 and _finite(*t.offset_m) and max(map(abs, t.offset_m)) <= 0.5,
           "teleop.offset_m", "must be 3 finite numbers within ±0.5 m")
    _check(_finite(t.max_linear_m_s) and 0.0 < t.max_linear_m_s <= 1.0, "teleop.max_linear_m_s", "must be in (0, 1] m/s")
    _check(_finite(t.max_angular_rad_s) and 0.0 < t.max_angular_rad_s <= 3.0, "teleop.max_angular_rad_s",
           "must be in (0, 3] rad/s")
    _check(len(t.times_s) > 0 and _finite(*t.times_s) and all(b > a for a, b in zip(t.times_s, t.times_s[1:])),
           "teleop.times_s", "must be one or more increasing finite times")
    _check(len(t.twists) == len(t.times_s), "teleop.twists", f"needs one twist per time ({len(t.times_s)}), got {len(t.twists)}")
    for k, w in enumerate(t.twists):
        _check(len(w) == 6 and _finite(*w), f"teleop.twists[{k}]", "must be 6 finite numbers [ω; v]")


def _name_bad_value(text: str, message: str) -> str:
    """Finds the key whose value a YAML conversion error quotes."""
    m = re.search(r"'([^']*)'", message)
    if m:
        for line in text.splitlines():
            k = re.match(rf"\s*([A-Za-z_][\w]*)\s*:\s*['\"]?{re.escape(m.group(1))}['\"]?\s*(#.*)?$", line)
            if k:
                return f"{k.group(1)}: {message}"
    return message


def _section_type(field_type):
    """The dataclass a field holds (``Optional[X]`` unwrapped), or None."""
    if typing.get_origin(field_type) is typing.Union:
        args = [a for a in typing.get_args(field_type) if a is not type(None)]
        field_type = args[0] if len(args) == 1 else None
    return field_type if dataclasses.is_dataclass(field_type) else None


def _check_sections(data, schema, prefix: str = "") -> None:
    """Raises ScenarioError where the YAML holds something other than a
    mapping for a section (``walking:`` left empty, a list for a table), which
    the typed loader would only meet with a bare assertion."""
    if not isinstance(data, dict):
        where = prefix.rstrip(".") or "the file"
        raise ScenarioError(f"{where}: must be a mapping of keys to values, got {type(data).__name__}")
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        section = _section_type(hints[f.name])
        if section is None or f.name not in data:
            continue
        value = data[f.name]
        if value is None and typing.get_origin(hints[f.name]) is typing.Union:
            continue  # an optional section left out
        _check_sections(value, section, f"{prefix}{f.name}.")


def load_scenario(path: str | Path) -> Scenario:
    """Loads and validates a scenario file.

    Raises :class:`ScenarioError` (one line, naming the file and the key) for
    a missing file, a YAML typo, an unknown key or a bad value.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    if path.stat().st_size > MAX_SCENARIO_BYTES:
        raise ScenarioError(f"{path.name}: {path.stat().st_size} bytes is too large for a scenario file "
                            f"(at most {MAX_SCENARIO_BYTES})")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"{path.name}: not a UTF-8 text file") from None
    if not text.strip() or all(line.lstrip().startswith("#") or not line.strip() for line in text.splitlines()):
        raise ScenarioError(f"{path.name}: the file holds no scenario")
    try:
        _check_sections(yaml.safe_load(text), Scenario)
        scenario = yaml_load_typed(schema=Scenario, data=text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise ScenarioError(f"{path.name}: YAML syntax error{where}: {problem}") from None
    except ScenarioError as exc:
        raise ScenarioError(f"{path.name}: {exc}") from None
    except (RuntimeError, ValueError, TypeError, AttributeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ScenarioError(f"{path.name}: {_name_bad_value(text, first)}") from None
    try:
        validate(scenario)
    except ScenarioError as exc:
        raise ScenarioError(f"{path.name}: {exc}") from None
    return scenario
