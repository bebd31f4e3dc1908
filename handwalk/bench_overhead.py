"""``handwalk bench --only overhead``: what the control costs next to the physics.

For every shipped scenario without cameras, three Diagrams are simulated
in one process, in alternation (``CHUNK_S`` simulated seconds each in turn,
so that a machine whose speed drifts slows all alike):

- the *scenario*: its whole Diagram, as ``handwalk run`` builds it, without
  the recording;
- the *plant alone*: the same simulated robot (the scenario's model error and
  ground, :func:`add_simulated_robot`), standing in the scenario's initial
  posture, its PD servos held there by a constant desired state, with no
  controllers, sensors or loggers: the limit no controller can beat;
- the *plant replaying the scenario*: the scenario's own simulated robot and
  world fed, by C++ trajectory sources, the servo targets and torques its
  plant received in one recorded run of the scenario (one more run per
  scenario, before the turns). It walks the scenario's walk with no
  controller.

The figure is the ratio of the scenario's and the plant alone's wall times
per simulated second (median over the repeats of each turn's ratio), with
the medians of each; the same ratio in this thread's CPU time, which other
processes on a loaded machine disturb less, comes beside it. The replay
splits it in two: what the physics of the walk costs over standing still
(replay over plant alone), and what the control costs over that physics
(scenario over replay).

The recording samples the plant's inputs at the end of each simulator
step, from the Context its next update reads (all of an instant's updates
read the Context as it was before any of them), so the replay's plant is
fed what the scenario's plant read, and its torso ends where the
scenario's does (reported; tested to 1e-9 m). Applied spatial forces (a
push, a grasp) are abstract values a C++ source cannot replay; the bench
names them.

Where the scenario's time goes comes from one more run of it, built with a
timer around every callback (output port calc, update and publish events)
that each Python LeafSystem declares. Each callback's time is its own, less
that of the callbacks it triggers by evaluating its input ports, so the parts
add up; the timers live in this module, not in any Context. What is left of
the run's wall time is the C++ part: the plant's step, the C++ systems
(loggers, sources) and the framework. The timers add a little to every
callback, so the breakdown is reported as it ran and as shares.

The same turns give the compensator's tick (its own timer's median) over
the plant's step (its wall time per 1 ms step alone).

What the framework alone costs: the *Python-call floor* is the plant alone
with as many trivial Python callbacks a tick as the scenario makes (the
breakdown counts them), each passing a few numbers on, simulated in
alternation with the plant alone. Its ratio is what that many calls from C++
into Python cost whatever their arithmetic: the part of the scenario's ratio
that fewer systems, not faster kernels, would remove.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections import defaultdict

import numpy as np
from pydrake.systems.framework import LeafSystem

from handwalk.constants import CONTROL_PERIOD_S

#: The LeafSystem methods that take a callback the simulator calls.
DECLARES_WITH_CALLBACKS = (
    "DeclareVectorOutputPort",
    "DeclareAbstractOutputPort",
    "DeclarePeriodicDiscreteUpdateEvent",
    "DeclarePeriodicUnrestrictedUpdateEvent",
    "DeclarePeriodicPublishEvent",
    "DeclarePerStepDiscreteUpdateEvent",
    "DeclarePerStepUnrestrictedUpdateEvent",
    "DeclarePerStepPublishEvent",
    "DeclareInitializationDiscreteUpdateEvent",
    "DeclareInitializationUnrestrictedUpdateEvent",
    "DeclareInitializationPublishEvent",
    "DeclareForcedDiscreteUpdateEvent",
    "DeclareForcedUnrestrictedUpdateEvent",
    "DeclareForcedPublishEvent",
)
#: Simulated seconds the plant alone and the scenario advance in each alternation.
CHUNK_S = 0.1
#: The remainder's name in the breakdown.
CPP_REMAINDER = "plant step, C++ systems and framework (remainder)"
#: Simulated seconds of each turn of the Python-call floor.
FLOOR_HORIZON_S = 3.0
#: Entries each trivial callback of the floor passes on.
_RELAY_SIZE = 10


class CallbackTimer:
    """Exclusive wall time and calls per system of the callbacks it wraps:
    a callback's time less that of the callbacks nested inside it."""

    def __init__(self):
        self.seconds: dict = defaultdict(float)
        self.calls: dict = defaultdict(int)
        self._nested: list[float] = []

    def wrap(self, owner, callback):
        def timed(*args, **kwargs):
            self._nested.append(0.0)
            start = time.perf_counter()
            try:
                return callback(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                inner = self._nested.pop()
                self.seconds[owner] += elapsed - inner
                self.calls[owner] += 1
                if self._nested:
                    self._nested[-1] += elapsed

        return timed

    def reset(self) -> None:
        self.seconds.clear()
        self.calls.clear()


@contextlib.contextmanager
def timed_callbacks(timer: CallbackTimer):
    """While open, every Python LeafSystem built declares its callbacks
    wrapped by ``timer`` (keyed by the system): those of its ports and
    events."""
    from pydrake.systems.framework import LeafSystem

    originals = {name: getattr(LeafSystem, name) for name in DECLARES_WITH_CALLBACKS if hasattr(LeafSystem, name)}

    def patched(original):
        def declare(self, *args, **kwargs):
            args = [timer.wrap(self, a) if _is_callback(a) else a for a in args]
            kwargs = {k: timer.wrap(self, v) if _is_callback(v) else v for k, v in kwargs.items()}
            return original(self, *args, **kwargs)

        return declare

    for name, original in originals.items():
        setattr(LeafSystem, name, patched(original))
    try:
        yield timer
    finally:
        for name, original in originals.items():
            setattr(LeafSystem, name, original)


def _is_callback(value) -> bool:
    return callable(value) and not isinstance(value, type)


def shipped_scenarios_without_cameras() -> list[str]:
    """Names of the shipped scenarios that have no camera."""
    from handwalk.model.robot import diagrams_dir
    from handwalk.scenarios.schema import load_scenario

    return [p.stem for p in sorted(diagrams_dir().glob("*.yaml")) if not _has_cameras(load_scenario(p))]


def _has_cameras(scenario) -> bool:
    """Whether the scenario renders the head cameras: a reaching scenario
    (stereo visual feedback) does, no other."""
    return scenario.reaching is not None


class _Relay(LeafSystem):
    """A trivial Python output: the first :data:`_RELAY_SIZE` entries of its input."""

    def __init__(self, num_inputs: int):
        super().__init__()
        self._u = self.DeclareVectorInputPort("u", num_inputs)
        self.DeclareVectorOutputPort("y", _RELAY_SIZE, self._calc)

    def _calc(self, context, output):
        output.SetFromVector(self._u.Eval(context)[:_RELAY_SIZE])


class _Ticker(LeafSystem):
    """A trivial 1 kHz Python update: it stores the first entries of its input."""

    def __init__(self, num_inputs: int):
        super().__init__()
        self._u = self.DeclareVectorInputPort("u", num_inputs)
        self._x = self.DeclareDiscreteState(_RELAY_SIZE)
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_value(self._x)[:] = self._u.Eval(context)[:_RELAY_SIZE]


def build_plant_alone(scenario, posture, python_calls: int = 0):
    """The plant-alone Diagram of ``scenario``: its simulated robot, PD
    servos fed a constant desired state (``posture``'s joints, zero
    velocity), nothing else. With ``python_calls`` > 0, the Python-call
    floor's: also a chain of ``python_calls`` − 1 trivial Python outputs,
    the first reading the plant's state, and a 1 kHz Python update at its
    end that pulls them all. Returns the Diagram and the SimulatedRobot."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from handwalk.model.plant import add_simulated_robot
    from handwalk.scenarios.build import ground_tilt_rad

    builder = DiagramBuilder()
    robot = add_simulated_robot(builder, scenario.model_error, ground_tilt_rad=ground_tilt_rad(scenario))
    joints = np.asarray(posture.joints, dtype=float)
    hold = builder.AddSystem(ConstantVectorSource(np.concatenate([joints, np.zeros_like(joints)])))
    hold.set_name("initial_posture")
    builder.Connect(hold.get_output_port(), robot.plant.get_desired_state_input_port(robot.model))
    if python_calls > 0:
        upstream = robot.plant.get_state_output_port()
        for _ in range(python_calls - 1):
            relay = builder.AddSystem(_Relay(upstream.size()))
            builder.Connect(upstream, relay.get_input_port())
            upstream = relay.get_output_port()
        ticker = builder.AddSystem(_Ticker(upstream.size()))
        builder.Connect(upstream, ticker.get_input_port())
    diagram = builder.Build()
    diagram.set_name(f"{scenario.name}_plant_alone" if python_calls == 0 else f"{scenario.name}_python_floor")
    return diagram, robot


def set_plant_alone_initial_conditions(scenario, robot, posture, root_context) -> None:
    """The robot in ``posture`` with ``scenario``'s mass error, as the
    scenario starts."""
    from handwalk.model.plant import apply_mass_error

    plant = robot.plant
    ctx = plant.GetMyMutableContextFromRoot(root_context)
    q = plant.GetPositions(ctx)
    robot.index.write_positions(q, posture.X_WT, posture.joints)
    plant.SetPositions(ctx, q)
    apply_mass_error(plant, ctx, robot.model, scenario.model_error)


@dataclasses.dataclass(frozen=True)
class PlantInputRecording:
    """What a scenario's simulated plant was given, tick by tick: enough to
    drive the same plant along the same motion with no controller.

    times: (N,) the plant's update times (s). initial_state: the whole
    plant's [q; v] at t = 0 (robot and world objects). inputs: for every
    vector input port of the plant the scenario drives, by port name, the
    (N, size) values it held at each time. unreplayed: the names of the
    abstract input ports the scenario drives (applied spatial forces: a push,
    a grasp), which the replay leaves out (SceneGraph's query port is wired
    as in the scenario, not recorded).
    """

    times: np.ndarray
    initial_state: np.ndarray
    inputs: dict
    unreplayed: tuple


def record_plant_inputs(scenario, horizon_s: float) -> PlantInputRecording:
    """Simulates ``scenario`` (no recording) to ``horizon_s`` and keeps the
    value of each of its plant's driven input ports at each plant update
    (the module docstring says when they are sampled)."""
    from pydrake.systems.framework import EventStatus, PortDataType

    from handwalk.scenarios.build import build_scenario, set_initial_conditions

    built = build_scenario(scenario)
    plant = built.robot.plant
    simulator = _simulator(built.diagram, lambda c: set_initial_conditions(built, c))
    context = plant.GetMyContextFromRoot(simulator.get_context())
    ports = [plant.get_input_port(i) for i in range(plant.num_input_ports())]
    geometry = plant.get_geometry_query_input_port().get_index()  # SceneGraph's, not a command
    driven = [p for p in ports if p.get_index() != geometry and p.HasValue(context)]
    vector = [p for p in driven if p.get_data_type() == PortDataType.kVectorValued]
    samples = {p.get_name(): [] for p in vector}
    times = []

    def keep(root_context):
        ctx = plant.GetMyContextFromRoot(root_context)
        t = root_context.get_time()
        if times and t <= times[-1]:  # the initial publish and the first step share t = 0
            return EventStatus.DidNothing()
        times.append(t)
        for port in vector:
            samples[port.get_name()].append(port.Eval(ctx).copy())
        return EventStatus.Succeeded()

    initial_state = plant.GetPositionsAndVelocities(context).copy()
    keep(simulator.get_context())
    simulator.set_monitor(keep)
    simulator.AdvanceTo(horizon_s)
    return PlantInputRecording(
        times=np.asarray(times), initial_state=initial_state,
        inputs={name: np.asarray(values) for name, values in samples.items()},
        unreplayed=tuple(p.get_name() for p in driven if p.get_data_type() != PortDataType.kVectorValued),
    )


def build_plant_replay(scenario, posture, recording: PlantInputRecording):
    """The *plant replaying the scenario*: the scenario's own simulated robot
    and world, each recorded input port fed its recorded values (held
    between ticks) by Drake's C++ trajectory sources, nothing else: the
    physics of the scenario's motion, with no controller, sensor or logger.
    Returns the Diagram and the SimulatedRobot."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from handwalk.scenarios.build import add_scenario_plant

    builder = DiagramBuilder()
    robot = add_scenario_plant(builder, scenario, posture)
    times = recording.times
    if times.size < 2:
        raise ValueError("a replay needs at least two recorded ticks")
    for name, values in recording.inputs.items():
        source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(times, values.T)))
        source.set_name(f"replay_{name}")
        builder.Connect(source.get_output_port(), robot.plant.GetInputPort(name))
    diagram = builder.Build()
    diagram.set_name(f"{scenario.name}_plant_replay")
    return diagram, robot


def set_plant_replay_initial_conditions(scenario, robot, recording: PlantInputRecording, root_context) -> None:
    """The replay's plant in the scenario's initial state and mass error."""
    from handwalk.model.plant import apply_mass_error

    plant = robot.plant
    ctx = plant.GetMyMutableContextFromRoot(root_context)
    plant.SetPositionsAndVelocities(ctx, recording.initial_state)
    apply_mass_error(plant, ctx, robot.model, scenario.model_error)


def _simulator(diagram, initialize):
    """An initialized Simulator of ``diagram``; ``initialize(root_context)``
    sets the initial conditions first."""
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(diagram)
    initialize(simulator.get_mutable_context())
    simulator.Initialize()
    return simulator


def _simulate(diagram, initialize, horizon_s: float):
    """Wall time (s) of ``AdvanceTo(horizon_s)`` and the final context."""
    simulator = _simulator(diagram, initialize)
    start = time.perf_counter()
    simulator.AdvanceTo(horizon_s)
    return time.perf_counter() - start, simulator.get_context()


def _alternate(simulators: dict, horizon_s: float, chunk_s: float) -> tuple[dict, dict]:
    """Advances each of ``simulators`` (name -> Simulator) to ``horizon_s``
    in turns of ``chunk_s`` simulated seconds; returns the wall and this
    thread's CPU seconds each took (dicts by name)."""
    walls = dict.fromkeys(simulators, 0.0)
    cpus = dict.fromkeys(simulators, 0.0)
    t = 0.0
    while t < horizon_s - 1e-9:
        t = min(horizon_s, t + chunk_s)
        for key, simulator in simulators.items():
            start, cpu_start = time.perf_counter(), time.thread_time()
            simulator.AdvanceTo(t)
            walls[key] += time.perf_counter() - start
            cpus[key] += time.thread_time() - cpu_start
    return walls, cpus


def plant_alone_and_scenario(scenario, posture, horizon_s: float, chunk_s: float = CHUNK_S,
                             recording: PlantInputRecording | None = None) -> dict:
    """One turn: the plant alone, the whole scenario (no recording) and,
    given ``recording``, the plant replaying it, simulated to ``horizon_s``
    in alternation, ``chunk_s`` simulated seconds at a time, so that all see
    the machine in the same state. Returns the wall (and CPU) seconds per
    simulated second of each, the compensator's median tick (µs) and, with a
    replay, how far its torso ended from the scenario's (m)."""
    from handwalk.scenarios import metrics as M
    from handwalk.scenarios.build import build_scenario, set_initial_conditions

    diagram, robot = build_plant_alone(scenario, posture)
    simulators = {"plant": _simulator(diagram, lambda c: set_plant_alone_initial_conditions(scenario, robot, posture, c))}
    built = build_scenario(scenario)
    simulators["scenario"] = _simulator(built.diagram, lambda c: set_initial_conditions(built, c))
    if recording is not None:
        replay_diagram, replay_robot = build_plant_replay(scenario, posture, recording)
        simulators["replay"] = _simulator(
            replay_diagram, lambda c: set_plant_replay_initial_conditions(scenario, replay_robot, recording, c))
    walls, cpus = _alternate(simulators, horizon_s, chunk_s)
    histogram = built.timers["compensator"].counts
    out = {f"{key}_s_per_s": walls[key] / horizon_s for key in simulators}
    out.update({f"{key}_cpu_s_per_s": cpus[key] / horizon_s for key in simulators})
    out["compensator_tick_us"] = M.tick_stats(histogram)["median"]
    if recording is not None:
        def torso(r, sim):
            q = r.plant.GetPositions(r.plant.GetMyContextFromRoot(sim.get_context()))
            return q[r.index.q_base[4:]]

        out["replay_torso_gap_m"] = float(np.linalg.norm(
            torso(replay_robot, simulators["replay"]) - torso(built.robot, simulators["scenario"])))
    return out


def python_call_floor(scenario, posture, python_calls: int, repeats: int, horizon_s: float = FLOOR_HORIZON_S,
                      chunk_s: float = CHUNK_S) -> dict:
    """The Python-call floor (module docstring) of ``python_calls`` >= 1
    calls a tick: the median over ``repeats`` turns of its wall time per simulated
    second over the plant alone's, the two in alternation."""
    if python_calls < 1:
        raise ValueError(f"python_calls must be at least 1, got {python_calls}")
    ratios = []
    for _ in range(repeats):
        diagram, robot = build_plant_alone(scenario, posture)
        plant = _simulator(diagram, lambda c: set_plant_alone_initial_conditions(scenario, robot, posture, c))
        floor_diagram, floor_robot = build_plant_alone(scenario, posture, python_calls)
        floor = _simulator(floor_diagram,
                           lambda c: set_plant_alone_initial_conditions(scenario, floor_robot, posture, c))
        walls, _ = _alternate({"plant": plant, "floor": floor}, horizon_s, chunk_s)
        ratios.append(walls["floor"] / walls["plant"])
    return {"python_calls_per_tick": python_calls, "horizon_s": horizon_s, "repeats": repeats,
            "ratio": round(float(np.median(ratios)), 3)}


def scenario_breakdown(scenario, horizon_s: float) -> dict:
    """Where one run of the scenario spends its time: each Python system's
    callbacks (exclusive) and the C++ remainder, in s per simulated second."""
    from handwalk.scenarios.build import build_scenario, set_initial_conditions

    timer = CallbackTimer()
    with timed_callbacks(timer):
        built = build_scenario(scenario)
    timer.reset()  # callbacks run while building (e.g. default values) are not the run's
    wall, _ = _simulate(built.diagram, lambda c: set_initial_conditions(built, c), horizon_s)
    names = {}
    for system in timer.seconds:
        label = system.get_name() or type(system).__name__
        names[system] = label if label not in names.values() else f"{label} ({type(system).__name__})"
    parts = {names[s]: (t, timer.calls[s]) for s, t in timer.seconds.items()}
    python = sum(t for t, _ in parts.values())
    rows = {label: {"s_per_s": round(t / horizon_s, 4), "share": round(t / wall, 4),
                    "calls_per_s": round(n / horizon_s, 1)}
            for label, (t, n) in sorted(parts.items(), key=lambda kv: -kv[1][0])}
    rows[CPP_REMAINDER] = {"s_per_s": round((wall - python) / horizon_s, 4), "share": round((wall - python) / wall, 4)}
    return {"instrumented_s_per_s": round(wall / horizon_s, 4), "python_share": round(python / wall, 4), "systems": rows}


def initial_posture_of(scenario):
    """The posture the scenario starts in (a walk starts on its pattern
    generator's standing reference)."""
    from handwalk.scenarios.build import build_scenario

    return build_scenario(scenario).posture


def pattern_over_zmp_planner(out_dir) -> dict:
    """The pattern bench's median generation time per step of the fast
    method over Drake's ZmpPlanner's on the same plan."""
    from handwalk.walking.bench import run_pattern_bench

    pattern = run_pattern_bench(out_dir)["pattern"]
    fast = pattern["fast_method"]["generation_ms_median"]
    drake = pattern["drake_zmp_planner"]["generation_ms_median"]
    return {"fast_method_ms_per_step": fast, "drake_zmp_planner_ms_per_step": drake,
            "ratio": round(fast / drake, 2), "fast_method_zmp_error_mm_max": pattern["fast_method"]["zmp_error_mm_max"]}


def overhead_bench(repeats: int = 3, names=None, horizon_s: float | None = None, pattern: bool = True,
                   breakdown: bool = True) -> dict:
    """The overhead ratio of each scenario in ``names`` (default: every
    shipped one without cameras), over ``horizon_s`` simulated seconds
    (default: its whole duration), ``repeats`` turns each; with
    ``pattern``, also the pattern bench's ratio (its files in a scratch
    folder); with ``breakdown``, where each scenario's time goes and its
    Python-call floor."""
    import os
    import tempfile

    from handwalk.model.robot import diagrams_dir
    from handwalk.scenarios.schema import load_scenario

    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    out = {}
    for name in names or shipped_scenarios_without_cameras():
        scenario = load_scenario(diagrams_dir() / f"{name}.yaml")
        horizon = scenario.duration_s if horizon_s is None else min(horizon_s, scenario.duration_s)
        posture = initial_posture_of(scenario)
        recording = record_plant_inputs(scenario, horizon)
        runs = []
        for _ in range(repeats):
            turn = plant_alone_and_scenario(scenario, posture, horizon, recording=recording)
            plant, full, replay = turn["plant_s_per_s"], turn["scenario_s_per_s"], turn["replay_s_per_s"]
            runs.append({"plant_s_per_s": round(plant, 4), "scenario_s_per_s": round(full, 4),
                         "ratio": round(full / plant, 3),
                         # CPU time (this thread's): less sensitive than wall time to other processes.
                         "cpu_ratio": round(turn["scenario_cpu_s_per_s"] / turn["plant_cpu_s_per_s"], 3),
                         "replay_s_per_s": round(replay, 4),
                         "replay_over_plant": round(replay / plant, 3),
                         "ratio_to_replay": round(full / replay, 3),
                         "replay_torso_gap_m": turn["replay_torso_gap_m"],
                         "compensator_tick_us": turn["compensator_tick_us"],
                         "load_average_1min": round(os.getloadavg()[0], 2)})
        plant_med = float(np.median([r["plant_s_per_s"] for r in runs]))
        step_us = plant_med * 1e3  # the plant steps every 1 ms: s per s -> µs per step
        tick_med = float(np.median([r["compensator_tick_us"] for r in runs]))
        out[name] = {
            "horizon_s": horizon,
            "chunk_s": CHUNK_S,
            "repeats": repeats,
            "plant_s_per_s": round(plant_med, 4),
            "scenario_s_per_s": round(float(np.median([r["scenario_s_per_s"] for r in runs])), 4),
            "ratio": round(float(np.median([r["ratio"] for r in runs])), 3),
            "cpu_ratio": round(float(np.median([r["cpu_ratio"] for r in runs])), 3),
            # The plant replaying the scenario: the physics of its motion.
            "replay": {
                "s_per_s": round(float(np.median([r["replay_s_per_s"] for r in runs])), 4),
                "over_plant_alone": round(float(np.median([r["replay_over_plant"] for r in runs])), 3),
                "scenario_over_replay": round(float(np.median([r["ratio_to_replay"] for r in runs])), 3),
                "torso_gap_m_max": float(max(r["replay_torso_gap_m"] for r in runs)),
                "inputs": sorted(recording.inputs),
                "not_replayed": list(recording.unreplayed),
            },
            "compensator_tick_us": round(tick_med, 1),
            "plant_step_us": round(step_us, 1),
            "tick_over_plant_step": round(tick_med / step_us, 3),
            "runs": runs,
        }
        if breakdown:
            b = scenario_breakdown(scenario, horizon)
            # The remainder less the plant alone's time is what the C++
            # systems and the framework cost (the two come from different
            # runs: an estimate).
            b["remainder_less_plant_alone_s_per_s"] = round(b["systems"][CPP_REMAINDER]["s_per_s"] - plant_med, 4)
            out[name]["breakdown"] = b
            calls = sum(row.get("calls_per_s", 0.0) for row in b["systems"].values()) * CONTROL_PERIOD_S
            out[name]["python_call_floor"] = python_call_floor(scenario, posture, max(1, round(calls)), repeats)
    if pattern:
        with tempfile.TemporaryDirectory(prefix="handwalk-bench-pattern-") as scratch:
            out["pattern_over_zmp_planner"] = pattern_over_zmp_planner(scratch)
    return out


#: The overhead ratio the control must stay within.
TARGET_RATIO = 1.5
#: Pattern generation per step over Drake's ZmpPlanner's, the target.
TARGET_PATTERN_RATIO = 3.0


def overhead_report(overhead: dict) -> str:
    """The ``overhead`` part of bench.json as text: each scenario's wall time
    per simulated second, alone and with its controllers, their ratio, the
    compensator's tick over the plant's step, and where the scenario's time
    goes (largest first)."""
    lines = [f"overhead: wall s per simulated s, the scenario over its plant alone (target ratio <= {TARGET_RATIO})"]
    for name, r in overhead.items():
        if name == "pattern_over_zmp_planner":
            continue
        loads = [run["load_average_1min"] for run in r.get("runs", ()) if "load_average_1min" in run]
        load = f", 1-min load average {min(loads):.1f}-{max(loads):.1f}" if loads else ""
        lines.append(
            f"{name}: plant alone {r['plant_s_per_s']:.3f} s/s, scenario {r['scenario_s_per_s']:.3f} s/s, "
            f"ratio {r['ratio']:.2f} (median of {r['repeats']} turns over {r['horizon_s']:g} s{load})"
        )
        if "cpu_ratio" in r:
            lines.append(f"  the same ratio in CPU time: {r['cpu_ratio']:.2f}")
        rp = r.get("replay")
        if rp:
            left_out = f"; not replayed: {', '.join(rp['not_replayed'])}" if rp["not_replayed"] else ""
            lines.append(
                f"  the plant replaying the scenario {rp['s_per_s']:.3f} s/s: {rp['over_plant_alone']:.2f} x the plant "
                f"alone; the scenario over it {rp['scenario_over_replay']:.2f} (its torso ended within "
                f"{1e3 * rp['torso_gap_m_max']:.2g} mm of the scenario's{left_out})"
            )
        lines.append(
            f"  compensator tick {r['compensator_tick_us']:.0f} us over the plant's step "
            f"{r['plant_step_us']:.0f} us: {r['tick_over_plant_step']:.2f} (target <= 0.1)"
        )
        b = r.get("breakdown")
        if b:
            lines.append(
                f"  where the time goes (one instrumented run, {b['instrumented_s_per_s']:.3f} s/s; "
                f"Python systems {100 * b['python_share']:.0f} %):"
            )
            width = max(len(label) for label in b["systems"])
            for label, row in b["systems"].items():
                calls = f"  {row['calls_per_s']:7.0f} calls/s" if "calls_per_s" in row else ""
                lines.append(f"    {label:<{width}}  {row['s_per_s']:7.4f} s/s  {100 * row['share']:5.1f} %{calls}")
            if "remainder_less_plant_alone_s_per_s" in b:
                lines.append(
                    f"    (the remainder less the plant alone: {b['remainder_less_plant_alone_s_per_s']:.4f} s/s "
                    "for the C++ systems, loggers and framework; two runs, an estimate)"
                )
            f = r.get("python_call_floor")
            if f:
                lines.append(
                    f"  the plant alone with {f['python_calls_per_tick']} trivial Python calls a tick "
                    f"(the scenario's count): ratio {f['ratio']:.2f} (median of {f['repeats']} turns over "
                    f"{f['horizon_s']:g} s)"
                )
    p = overhead.get("pattern_over_zmp_planner")
    if p:
        lines.append(
            f"pattern generation per step: fast method {p['fast_method_ms_per_step']:.1f} ms, Drake ZmpPlanner "
            f"{p['drake_zmp_planner_ms_per_step']:.2f} ms: {p['ratio']:.1f}x (target <= {TARGET_PATTERN_RATIO:g}x)"
        )
    return "\n".join(lines)
