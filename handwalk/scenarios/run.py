"""Runs a scenario: simulate, then write metrics, plots and the recording.

``run_scenario`` is what ``handwalk run`` calls. It measures the real-time
factor over the simulation alone (building and writing files excluded).
"""

from __future__ import annotations

import contextvars
import dataclasses
import logging
import math
import time
from pathlib import Path
from typing import Callable

import numpy as np
from pydrake.systems.analysis import Simulator

from handwalk.kinematics.rotations import quaternion_to_matrix
from handwalk.scenarios import metrics as M
from handwalk.scenarios.build import BuiltScenario, build_scenario, set_initial_conditions
from handwalk.scenarios.guided import guided_series
from handwalk.scenarios.schema import Scenario
from handwalk.scenarios.tasks import task_metrics
from handwalk.systems.compensator import EMERGENCIES_L, EMERGENCIES_R, REJECTED
from handwalk.systems.contact_monitor import FOOT_COLUMN
from handwalk.walking.reference import REF
from handwalk.util.atomic import write_json, write_text

log = logging.getLogger(__name__)

# What a caller several layers up (``handwalk bench``) wants told about every
# simulation it starts: a factory of :func:`simulate`'s ``progress`` callbacks,
# called with the scenario. Progress display only, never simulation state.
PROGRESS_FACTORY: contextvars.ContextVar[Callable[[Scenario], Callable] | None] = contextvars.ContextVar(
    "handwalk_progress_factory", default=None
)


@dataclasses.dataclass
class RunResult:
    metrics: dict
    built: BuiltScenario
    context: object
    series: dict  # time series for plots and tests


ADVANCE_CHUNK_S = 0.05  # simulated time between progress reports and stop checks (s)


def simulate(
    scenario: Scenario,
    meshcat=None,
    progress: Callable[[float, float, float], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    hand_command=None,
    realtime_rate: float = 0.0,
) -> tuple[BuiltScenario, object, float]:
    """Builds and simulates ``scenario``; returns the build, the final root
    context and the wall time (s) spent in the simulator.

    The simulator advances in chunks of ``ADVANCE_CHUNK_S``. After each,
    ``progress(t_sim, duration, wall_s)`` is called (simulated time reached,
    the scenario's duration, the simulator's wall time so far, all in s), and
    if ``should_stop()`` is true the run ends there: the context then holds
    what was simulated, its time short of the duration. Neither callback is
    timed. ``hand_command`` replaces the scenario's hand command source
    (see :func:`build_scenario`). With ``realtime_rate`` > 0 the simulator
    is paced at that multiple of real time (as fast as it can, if slower)
    and the Meshcat view follows the simulation while it records.
    """
    if progress is None and (factory := PROGRESS_FACTORY.get()) is not None:
        progress = factory(scenario)
    built = build_scenario(scenario, meshcat=meshcat, hand_command=hand_command)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    set_initial_conditions(built, context)
    if realtime_rate > 0.0:
        simulator.set_target_realtime_rate(realtime_rate)
    simulator.Initialize()
    if built.visualizer is not None:
        built.visualizer.StartRecording(set_transforms_while_recording=realtime_rate > 0.0)
    wall = 0.0
    duration = scenario.duration_s
    for target in _chunk_ends(duration, ADVANCE_CHUNK_S):
        start = time.perf_counter()
        simulator.AdvanceTo(target)
        wall += time.perf_counter() - start
        if progress is not None:
            progress(target, duration, wall)
        if should_stop is not None and target < duration and should_stop():
            break
    if built.visualizer is not None:
        built.visualizer.StopRecording()
        built.visualizer.PublishRecording()
    return built, context, wall


def _chunk_ends(duration: float, chunk: float) -> list[float]:
    """The times (s) at which to pause: every ``chunk`` and exactly ``duration``
    last (no float drift: k · chunk, not a running sum)."""
    n = max(1, math.ceil(duration / chunk - 1e-9))
    return [min(k * chunk, duration) for k in range(1, n)] + [duration]


def _log(built: BuiltScenario, context, name: str):
    sink = built.logs[name]
    data = sink.FindLog(context)
    return data.sample_times(), data.data().T


def collect_series(built: BuiltScenario, context) -> dict:
    """Aligned time series from the 1 kHz logs, ground truth included.

    The true hand and sole poses are Drake's forward kinematics of the
    simulated plant on its logged state; ``hand_chain`` is the same hands
    from the numpy arm chain on the logged joint angles, for the cross-check
    (``hand_fk_agreement_um`` in the metrics)."""
    idx = built.robot.index
    t, state = _log(built, context, "state")
    q = state[:, : built.robot.plant.num_positions()]
    R_WT = quaternion_to_matrix(q[:, idx.q_base[:4]])
    p_WT = q[:, idx.q_base[4:]]
    joints = q[:, idx.q_joint]
    _, hand_cmd = _log(built, context, "hand_command")
    _, torso_est = _log(built, context, "torso_estimate")
    enc = built.systems["sensors"].encoder_model.joint_positions_at(t, state)
    t_c, contact = _log(built, context, "contact")
    t_r, reference = _log(built, context, "reference")
    # The contact log is sampled at every plant step, on the state log's grid.
    kin = _plant_kinematics(built, context, q)
    at_contact = M.matching_samples(t, t_c)
    R_WL, p_WL = kin["R_WL"][at_contact], kin["p_WL"][at_contact]
    cop, margin = M.cop_and_support_margin(contact, R_WL, p_WL)
    _, support = _log(built, context, "support")
    _, offset = _log(built, context, "torso_offset")
    n = min(len(t), len(hand_cmd), len(torso_est), len(enc))
    R_est = torso_est[:n, :9].reshape(-1, 3, 3)
    p_est = torso_est[:n, 9:12]
    fz = contact[:, [FOOT_COLUMN["l"], FOOT_COLUMN["r"]]]
    series = {
        "t": t[:n],
        "R_WT": R_WT[:n],
        "p_WT": p_WT[:n],
        "joints": joints[:n],
        "hand_cmd": M.hand_command_positions(hand_cmd[:n]),
        "hand_true": {s: kin["p_WH"][:n, k] for k, s in enumerate("lr")},
        "hand_chain": M.hand_positions(R_WT[:n], p_WT[:n], joints[:n]),
        "hand_encoder": M.hand_positions(R_est, p_est, enc[:n]),
        "p_WT_est": p_est,
        "support": support[:n, 0],
        "torso_offset": offset[:n],
        "t_contact": t_c,
        "contact": contact,  # the contact monitor's raw log
        "foot_fz": fz,  # (N_c, 2) N, left and right foot
        "p_WS": kin["p_WS"][at_contact],  # (N_c, 2, 3) true sole frames at the contact samples
        "R_WL": R_WL,  # (N_c, 2, 3, 3) and (N_c, 2, 3): true foot link poses, the same samples
        "p_WL": p_WL,
        "foot_cop": M.foot_cops_W(contact),  # (N_c, 2, 2) m: each foot's own CoP
        "cop": cop,
        "support_margin": margin,
        "nonfoot_contact": M.nonfoot_contact(contact),
        # The reference's desired ZMP at the contact samples.
        "zmp_desired": reference[M.matching_samples(t_r, t_c)][:, REF.zmp],
    }
    if built.scenario.guided is not None:
        series["guided"] = guided_series(built, context, series)
    return series


def _plant_kinematics(built: BuiltScenario, context, q: np.ndarray) -> dict:
    """Drake's forward kinematics of the simulated plant at its logged
    positions ``q`` ``(N, nq)``, on a scratch copy of its context: the foot
    link poses R_WL ``(N, 2, 3, 3)`` and p_WL ``(N, 2, 3)``, the sole frame
    origins p_WS ``(N, 2, 3)`` and the hands' tool centre points p_WH
    ``(N, 2, 3)`` (m, world; left then right)."""
    plant = built.robot.plant
    model = built.robot.model
    scratch = plant.CreateDefaultContext()
    scratch.SetTimeStateAndParametersFrom(plant.GetMyContextFromRoot(context))
    feet = [plant.GetBodyByName(f"{s}_foot", model) for s in "lr"]
    soles = [plant.GetFrameByName(f"{s}_sole", model) for s in "lr"]
    tcps = [plant.GetFrameByName(f"{s}_hand_tcp", model) for s in "lr"]
    out = {
        "R_WL": np.empty((len(q), 2, 3, 3)),
        "p_WL": np.empty((len(q), 2, 3)),
        "p_WS": np.empty((len(q), 2, 3)),
        "p_WH": np.empty((len(q), 2, 3)),
    }
    for n, q_n in enumerate(q):
        plant.SetPositions(scratch, q_n)
        for k in range(2):
            X_WL = plant.EvalBodyPoseInWorld(scratch, feet[k])
            out["R_WL"][n, k] = X_WL.rotation().matrix()
            out["p_WL"][n, k] = X_WL.translation()
            out["p_WS"][n, k] = soles[k].CalcPoseInWorld(scratch).translation()
            out["p_WH"][n, k] = tcps[k].CalcPoseInWorld(scratch).translation()
    return out


def _fall_time(series: dict, fall_index) -> float:
    """When the fall began (s): the first sample with the torso too low or
    tilted, or the first contact sample with a non-sole body on the ground."""
    times = []
    if fall_index is not None:
        times.append(float(series["t"][fall_index]))
    touched = np.nonzero(series["nonfoot_contact"] > 0.5)[0]
    if touched.size:
        times.append(float(series["t_contact"][touched[0]]))
    return min(times)


def compute_metrics(scenario: Scenario, built: BuiltScenario, context, series: dict, wall_s: float) -> dict:
    """metrics.json of a run, from ground truth: ``steps`` is the contact
    log's touchdown count (:func:`metrics.ground_truth_touchdowns`), beside
    the estimator's ``estimated_steps``; the hand errors use Drake's forward
    kinematics of the plant (``hand_fk_agreement_um``: its largest gap to the
    numpy arm chain); the wall-clock figures come from the timers attached
    outside the Context (``built.timers``)."""
    t = series["t"]
    after = t >= scenario.settle_s
    hand_error = {}
    hand_error_enc = {}
    for s, name in (("r", "right"), ("l", "left")):
        cmd = series["hand_cmd"][s][after]
        hand_error[name] = M.error_stats_mm(cmd, series["hand_true"][s][after])
        hand_error_enc[name] = M.error_stats_mm(cmd, series["hand_encoder"][s][after])
    fell, fall_index = M.fall_detected(series["R_WT"], series["p_WT"], series["nonfoot_contact"])
    fall_time = _fall_time(series, fall_index) if fell else None
    margins = series["support_margin"]
    margins = margins[np.isfinite(margins) & (series["t_contact"] >= scenario.settle_s)]
    comp = built.systems["compensator"]
    comp_ctx = comp.GetMyContextFromRoot(context)
    counters = comp.GetOutputPort("counters").Eval(comp_ctx)
    sim_time = float(context.get_time())
    est = built.systems["estimator"]
    estimated_steps = int(est.GetOutputPort("touchdowns").Eval(est.GetMyContextFromRoot(context))[0])
    touchdowns = M.ground_truth_touchdowns(series["t_contact"], series["foot_fz"])
    # Where the robot stood: up to its fall, if it fell.
    t_c = series["t_contact"]
    upright = t_c < fall_time if fall_time is not None else np.ones(len(t_c), dtype=bool)
    chain_gap = max(
        float(np.abs(series["hand_chain"][s] - series["hand_true"][s]).max()) for s in "lr"
    )
    metrics = {
        "scenario": scenario.name,
        "sim_time_s": round(sim_time, 4),
        "wall_time_s": round(wall_s, 3),
        "realtime_factor": round(sim_time / wall_s, 3),
        "fell": fell,
        **({"fall_time_s": round(fall_time, 3)} if fall_time is not None else {}),
        "steps": len(touchdowns),
        "estimated_steps": estimated_steps,
        "settle_s": scenario.settle_s,
        "hand_error_mm": hand_error,
        "hand_error_encoder_mm": hand_error_enc,
        # The largest gap (µm) between the true hand positions from Drake's
        # forward kinematics and those of the numpy arm chain on the same state.
        "hand_fk_agreement_um": float(f"{chain_gap * 1e6:.3g}"),
        "ik_emergencies": int(counters[EMERGENCIES_L] + counters[EMERGENCIES_R]),
        "rejected_hand_commands": int(counters[REJECTED]),
        "estimator_error_mm": M.error_stats_mm(series["p_WT"], series["p_WT_est"]),
    }
    if scenario.walking.enabled:
        start, end = series["p_WT"][0], series["p_WT"][-1]
        metrics["task"] = {"walk_distance_m": round(float(np.linalg.norm(end[:2] - start[:2])), 3)}
    if task := task_metrics(scenario, built, context, series): metrics.setdefault("task", {}).update(task)
    if "camera_frame_ms" in metrics.get("task", {}):
        # The cameras' share of the run's wall time: frames times the cost of one.
        t = metrics["task"]
        t["camera_wall_share"] = round(t["camera_frames"] * t["camera_frame_ms"] * 1e-3 / wall_s, 3)
    if margins.size:
        metrics["zmp_margin_mm_min"] = round(float(margins.min()) * 1e3, 2)
    tick_timer = built.timers.get("compensator")
    if tick_timer is not None and tick_timer.total:
        metrics["compensator_tick_us"] = M.tick_stats(tick_timer.counts)
    metrics.update(_contact_metrics(scenario, built, series, touchdowns, upright))
    generator = built.systems.get("pattern_generator")
    if generator is not None:
        log = generator.log(generator.GetMyContextFromRoot(context))
        times = built.timers.get("pattern_generator")
        if times is not None:
            metrics["pattern_generation_ms"] = _rounded(times.stats_ms())
        if log.zmp_error_max:
            # The generated pattern's own multibody ZMP error (worst window),
            # and what is left of it without the start mode of each window,
            # which no correction that keeps the torso's current state removes.
            metrics["pattern_zmp_error_mm_max"] = round(max(log.zmp_error_max) * 1e3, 2)
            metrics["pattern_zmp_error_correctable_mm_max"] = round(max(log.zmp_error_correctable_max) * 1e3, 2)
            metrics["pattern_arm_ik_failures"] = int(sum(not ok for ok in log.arm_ik_ok))
        if log.failures:
            metrics["pattern_generation_failures"] = len(log.failures)
    return metrics


def _contact_metrics(scenario: Scenario, built: BuiltScenario, series: dict, touchdowns, upright) -> dict:
    """``zmp_tracking_mm`` (the true CoP against the reference's desired ZMP
    after ``settle_s``) and ``foot_landing_error_mm`` (each touchdown's true
    sole position against its planned footprint, and the largest slip of a
    loaded sole), both over the samples where the robot is ``upright``
    (before its fall)."""
    out = {}
    tracked = upright & (series["t_contact"] >= scenario.settle_s)
    tracking = M.zmp_tracking_mm(
        series["cop"][tracked], series["zmp_desired"][tracked], M.support_feet(series["foot_fz"][tracked])
    )
    if tracking:
        out["zmp_tracking_mm"] = _rounded(tracking)
    slip = M.largest_slip_m(series["foot_fz"][upright], series["foot_cop"][upright], series["R_WL"][upright],
                            series["p_WL"][upright])
    landing = {"slip_max": slip * 1e3}
    footsteps = built.systems.get("footsteps")
    if footsteps is not None:
        planned = [plan.steps[0] for plan in footsteps.plans if plan.steps]
        landed = [td for td in touchdowns if upright[td[0]]]
        errors = M.landing_errors_m(landed, series["t_contact"], series["p_WS"], planned)
        if errors.size:
            landing.update(rms=float(np.sqrt(np.mean(errors**2)) * 1e3), max=float(errors.max() * 1e3),
                           count=int(errors.size))
    out["foot_landing_error_mm"] = _rounded(landing)
    return out


def _rounded(stats: dict, digits: int = 3):
    """``stats`` with its floats rounded (nested dicts too)."""
    return {k: _rounded(v, digits) if isinstance(v, dict) else round(v, digits) if isinstance(v, float) else v
            for k, v in stats.items()}


def _aim_camera(meshcat, scenario: Scenario) -> None:
    """A three-quarter view of where the robot will be, mid-run."""
    w = scenario.walking
    x_mid = 0.5 * w.num_steps * w.step_length_m if w.enabled else 0.0
    meshcat.SetCameraPose(camera_in_world=[x_mid + 1.6, -2.0, 1.3], target_in_world=[x_mid, 0.0, 0.65])


def offline_meshcat():
    """A Meshcat for a recording only. Drake's Meshcat always serves: this one
    listens on the loopback interface alone (a free port from 7000 up) and
    nothing is expected to connect to it."""
    from pydrake.geometry import Meshcat, MeshcatParams

    return Meshcat(MeshcatParams(host="localhost", show_stats_plot=False))


def run_scenario(
    scenario: Scenario,
    out_dir: str | Path | None,
    record: bool = True,
    progress: Callable[[float, float, float], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> RunResult:
    """Simulates ``scenario``; with ``out_dir``, writes metrics.json, the
    plots and (if ``record`` and the scenario asks for it) recording.html.

    ``progress`` and ``should_stop`` are passed to :func:`simulate`. A run
    stopped early keeps what was simulated: its metrics cover that span and
    carry ``"partial": true`` (for a run stopped within ``settle_s``, the
    errors are taken over the whole span and ``settle_s`` reads 0).
    """
    meshcat = None
    if record and scenario.recording.enabled and out_dir is not None:
        meshcat = offline_meshcat()
    if meshcat is not None:
        _aim_camera(meshcat, scenario)
    built, context, wall = simulate(scenario, meshcat, progress=progress, should_stop=should_stop)
    return finish_run(scenario, built, context, wall, out_dir, meshcat)


def finish_run(scenario: Scenario, built: BuiltScenario, context, wall: float,
               out_dir: str | Path | None, meshcat=None) -> RunResult:
    """Metrics, plots and the recording of a simulated run (complete or not)."""
    partial = context.get_time() < scenario.duration_s
    measured = scenario
    if partial and context.get_time() <= scenario.settle_s:
        measured = dataclasses.replace(scenario, settle_s=0.0)
    series = collect_series(built, context)
    metrics = compute_metrics(measured, built, context, series, wall)
    if partial:
        metrics["partial"] = True
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        from handwalk.scenarios.plots import plot_hand_tracking

        plot_hand_tracking(series, measured, out / "hand_tracking.png")
        if scenario.guided is not None:
            from handwalk.scenarios.plots import plot_interaction_force

            plot_interaction_force([(scenario.name, series)], out / "interaction_force.png")
        if scenario.reaching is not None:
            from handwalk.scenarios.reaching_views import plot_camera_views

            plot_camera_views(built, context, out / "camera_views.png")
        if meshcat is not None:
            write_text(out / "recording.html", meshcat.StaticHtml())
        write_json(out / "metrics.json", metrics)
    return RunResult(metrics=metrics, built=built, context=context, series=series)
