"""The pattern bench: three ways to plan the torso, one whole-body check.

One plan for every method: after 1.6 s of standing, 8 steps of 0.2 m
forward, then 4 steps of 0.2 m that each turn 15° to the left, at a 0.8 s
period, with the same desired ZMP (:mod:`gait`). The hands are held at a
fixed offset in front of the walking frame (:class:`HandsOnWalkingFrame`),
inside the arms' workspace.

Methods:

* ``fast_method`` — Sec. 3, online: regenerated at every step from the
  current reference, over a preview of 3 steps plus the stop; the executed
  steps are stitched together.
* ``drake_zmp_planner`` — Drake's ZmpPlanner (LIPM, Tedrake et al. 2015) over
  the whole plan, with its control weight R swept and the best one kept.
* ``preview_control`` — Kajita et al.'s preview servo (ICRA 2003; T = 5 ms,
  1.6 s preview) over the whole plan.

Every method's torso trajectory (the LIPM methods: CoM plus the standing
posture's torso-to-CoM offset) goes through the same whole-body IK (legs
closed form, arms Eq. 7 with the hands fixed in world), and the multibody ZMP
(Eq. 1) of the result is compared with the desired ZMP over the whole walk.
``generation_ms_median`` is the median wall time to generate one step. The
fast method generates each step with its preview; the LIPM methods plan the
whole walk at once, so their time (planning and whole-body IK) is divided by
the number of steps.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from handwalk.kinematics import chain
from handwalk.util.atomic import save_figure, write_text
from handwalk.kinematics.rotations import rot_z
from handwalk.model import robot, spec
from handwalk.walking import fast_method as fm
from handwalk.walking import gait
from handwalk.walking.gait import GaitParams, StepPlan, plan_steps, standing_footprint, walk_targets
from handwalk.walking.preview_control import preview_control
from handwalk.walking.zmp import whole_body_zmp

#: Steps regenerated ahead at each step (the step being started and two more).
PREVIEW_STEPS = 3
#: ZmpPlanner control weights tried.
ZMP_PLANNER_R = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
#: Hands: the nominal arm posture's TCP pose, this much closer to the body
#: (m), so that the torso's sway stays inside the workspace.
HAND_PULL_BACK = 0.05


def bench_walk(params: GaitParams = GaitParams(), lead: float = 1.6, foot_y: float = spec.HIP_Y) -> StepPlan:
    """The bench plan: standing ``lead`` seconds, 8 steps of 0.2 m forward,
    then 4 steps of 0.2 m turning 15° left each (right foot first)."""
    left = standing_footprint("l", 0.0, foot_y, 0.0)
    right = standing_footprint("r", 0.0, -foot_y, 0.0)
    targets = walk_targets(12, 0.2, math.radians(15.0), "r", foot_y, turn_from=8)
    return plan_steps(lead, left, right, targets, params)


def bench_hand_offsets() -> tuple[np.ndarray, np.ndarray]:
    """R_BH ``(2, 3, 3)`` and p_BH ``(2, 3)`` (m) of the hands in the walking
    frame B (on the ground, under the torso)."""
    q0 = robot.nominal_joint_angles()
    R_BH, p_BH = [], []
    for s in gait.SIDES:
        R, p = chain.arm_chain(s).forward(q0[robot.ARM[s]])
        R_BH.append(R)
        p_BH.append(p + np.array([-HAND_PULL_BACK, 0.0, GaitParams().torso_height]))
    return np.array(R_BH), np.array(p_BH)


def _prefix(walk: StepPlan, n: int) -> StepPlan:
    """The walk with only its first n steps (what is known n steps in)."""
    return StepPlan(walk.t_start, walk.left, walk.right, walk.steps[:n], walk.params)


def run_fast_method_online(walk: StepPlan, params: fm.FastMethodParams = fm.FastMethodParams(), preview_steps: int = PREVIEW_STEPS):
    """Generate the walk step by step as the online generator does.

    Returns the list of references (one per generation), their reports, the
    standing reference, and the hand trajectory of the whole walk.
    """
    R_BH, p_BH = bench_hand_offsets()
    hands_all = fm.HandsOnWalkingFrame(walk, R_BH, p_BH)
    ref = fm.standing_reference(walk.left, walk.right, hands_all, 0.0, walk.params, params)
    stand = ref
    refs, reports = [], []
    feet = {"l": walk.left, "r": walk.right}
    for k in range(len(walk.steps)):
        t_start = walk.t_start if k == 0 else walk.steps[k - 1].t_touchdown
        t_now = 0.0 if k == 0 else t_start
        plan = StepPlan(t_start, feet["l"], feet["r"], walk.steps[k : k + preview_steps], walk.params, k)
        # The hands' desired trajectory as known at this step: the walking
        # frame of the footprints planned so far.
        hands = fm.HandsOnWalkingFrame(_prefix(walk, k + preview_steps), R_BH, p_BH)
        ref, report = fm.generate(plan, hands, ref, t_now, params)
        refs.append(ref)
        reports.append(report)
        feet[walk.steps[k].side] = walk.steps[k]
    return refs, reports, stand, hands_all


def stitch(refs) -> dict:
    """The executed trajectory: each reference until the next one starts."""
    parts = {k: [] for k in ("t", "p_WT", "yaw_T", "q", "p_des", "p_WH")}
    for i, r in enumerate(refs):
        keep = r.times < refs[i + 1].t0 - 1e-9 if i + 1 < len(refs) else np.ones(r.num_samples, dtype=bool)
        parts["t"].append(r.times[keep])
        parts["p_WT"].append(r.p_WT[keep])
        parts["yaw_T"].append(r.yaw_T[keep])
        parts["q"].append(r.q[keep])
        parts["p_des"].append(r.p_zmp_desired[keep])
        parts["p_WH"].append(np.swapaxes(r.p_WH[:, keep], 0, 1))
    return {k: np.concatenate(v) for k, v in parts.items()}


def zmp_errors(t, p_WT, yaw_T, q, p_des, dt: float = fm.DT) -> tuple[np.ndarray, float, float]:
    """Multibody ZMP ``(N, 2)`` of a whole-body trajectory and its max and
    RMS distance to the desired ZMP (m), over the samples with a stencil."""
    res = whole_body_zmp(rot_z(yaw_T), p_WT, q, dt)
    d = np.linalg.norm(res.p_zmp - p_des, axis=1)[1:-1]
    return res.p_zmp, float(d.max()), float(np.sqrt((d * d).mean()))


def _lipm_whole_body(walk, stand, hands, com_xy, t):
    """Whole-body trajectory for a LIPM CoM plan: the torso at the CoM plus
    the standing posture's torso-to-CoM offset (turned with the heading),
    legs and arms by IK."""
    targets = fm.targets_for(walk, hands, t)
    n = t.size
    xy = fm.torso_from_lipm(
        com_xy, targets.yaw_T, np.broadcast_to(stand.p_WT[0, :2], (n, 2)),
        np.broadcast_to(stand.com_lipm[0], (n, 2)), np.full(n, stand.yaw_T[0]),
    )
    p_WT = np.column_stack([xy, targets.z_T])
    q0 = np.broadcast_to(stand.q[0], (n, robot.NUM_JOINTS))
    q, info = fm.solve_whole_body(p_WT, targets, q0, fm.FastMethodParams().arm_ik)
    return p_WT, targets, q, info


def _plot(path: Path, t, p_des, curves: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    for a, name in enumerate(("x", "y")):
        ax = axes[a]
        ax.plot(t, p_des[:, a], color="k", lw=2.2, label="desired")
        for label, (p, style) in curves.items():
            ax.plot(t, p[:, a], style, lw=1.0, label=label)
        ax.set_ylabel(f"ZMP {name} in world (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[1].set_xlabel("time (s)")
    axes[0].set_title("Multibody ZMP of the whole-body pattern against the desired ZMP")
    fig.tight_layout()
    try:
        save_figure(path, fig)
    finally:
        plt.close(fig)


def run_pattern_bench(out_dir) -> dict:
    """Run the bench, write ``out_dir/bench.json`` (its ``"pattern"``
    section; other sections already in the file are kept) and
    ``out_dir/pattern_zmp.png``. Returns ``{"pattern": {...}}``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    walk = bench_walk()
    params = fm.FastMethodParams()
    n_steps = len(walk.steps)

    # (a) The fast method, online.
    refs, reports, stand, hands = run_fast_method_online(walk, params)
    traj = stitch(refs)
    t = traj["t"]
    p_fast, fast_max, fast_rms = zmp_errors(t, traj["p_WT"], traj["yaw_T"], traj["q"], traj["p_des"])
    gen_ms = np.array([r.wall_time_s for r in reports]) * 1e3
    jumps_p, jumps_v = [], []
    for a, b in zip(refs[:-1], refs[1:]):
        k = a.index_at(b.t0)
        jumps_p.append(float(np.abs(b.p_WT[0] - a.p_WT[k]).max()))
        # Velocity over the first sample interval, old against new.
        va = (a.p_WT[min(k + 1, a.num_samples - 1)] - a.p_WT[k]) / a.dt
        vb = (b.p_WT[1] - b.p_WT[0]) / b.dt
        jumps_v.append(float(np.abs(vb - va).max()))
    # Hands by forward kinematics of the generated arms, against the walk's
    # desired hand trajectory.
    _, p_WH_des = hands.poses(t)
    R_WT = rot_z(traj["yaw_T"])
    hand_err = 0.0
    for k, s in enumerate(gait.SIDES):
        _, p_TH = chain.arm_chain(s).forward(traj["q"][:, robot.ARM[s]])
        p_WH = traj["p_WT"] + np.einsum("nij,nj->ni", R_WT, p_TH)
        hand_err = max(hand_err, float(np.linalg.norm(p_WH - p_WH_des[k], axis=1).max()))

    # (a) per iteration: the whole walk generated at once from standing.
    offline, offline_report = fm.generate(
        walk, hands, stand, 0.0, fm.FastMethodParams(max_iterations=6, tolerance=1e-5)
    )

    # (b) Drake's ZmpPlanner over the whole plan, R swept.
    knot_t, knot_p = gait.zmp_knots(walk, stand.p_zmp_desired[0])
    knot_t = np.concatenate([[0.0], knot_t])
    knot_p = np.vstack([stand.p_zmp_desired[0], knot_p])
    height = fm.lipm_height(walk.params)
    x0 = np.concatenate([stand.com_lipm[0], [0.0, 0.0]])
    sweep, best = {}, None
    for R in ZMP_PLANNER_R:
        t0 = time.perf_counter()
        c, _ = fm.lipm_zmp_planner(t, knot_t, knot_p, x0, height, R)
        p_WT, targets, q, _ = _lipm_whole_body(walk, stand, hands, c, t)
        wall = time.perf_counter() - t0
        p_zmp, emax, erms = zmp_errors(t, p_WT, targets.yaw_T, q, traj["p_des"])
        sweep[f"{R:g}"] = round(emax * 1e3, 3)
        if best is None or emax < best[0]:
            best = (emax, erms, R, wall, p_zmp)
    zp_max, zp_rms, zp_R, zp_wall, p_zp = best

    # (c) Preview control over the whole plan.
    t0 = time.perf_counter()
    c_pc, _, _ = preview_control(traj["p_des"], height, stand.com_lipm[0], dt=fm.DT, preview=1.6)
    p_WT, targets, q, _ = _lipm_whole_body(walk, stand, hands, c_pc, t)
    pc_wall = time.perf_counter() - t0
    p_pc, pc_max, pc_rms = zmp_errors(t, p_WT, targets.yaw_T, q, traj["p_des"])

    def mm(x):
        return round(float(x) * 1e3, 3)

    section = {
        "plan": {
            "steps": n_steps,
            "description": "1.6 s standing, 8 steps of 0.2 m forward, 4 steps of 0.2 m turning 15 deg left each",
            "period_s": walk.params.period,
            "double_support_ratio": walk.params.double_support_ratio,
            "torso_height_m": walk.params.torso_height,
            "samples": int(t.size),
            "dt_s": fm.DT,
        },
        "fast_method": {
            "zmp_error_mm_max": mm(fast_max),
            "zmp_error_mm_rms": mm(fast_rms),
            "generation_ms_median": round(float(np.median(gen_ms)), 2),
            "generation_ms_max": round(float(gen_ms.max()), 2),
            "generation_ms": [round(float(x), 2) for x in gen_ms],
            "generations": len(refs),
            "preview_steps": PREVIEW_STEPS,
            "iterations_per_generation": [r.iterations for r in reports],
            "per_generation_zmp_error_mm_max": [[mm(e) for e in r.zmp_error_max] for r in reports],
            "per_iteration": {
                "note": "the whole walk generated at once from standing; iteration 0 is the ZmpPlanner (R = 1e-4) initial trajectory",
                "zmp_error_mm_max": [mm(e) for e in offline_report.zmp_error_max],
                "zmp_error_mm_rms": [mm(e) for e in offline_report.zmp_error_rms],
            },
            "continuity_at_regeneration": {
                "torso_position_jump_mm_max": mm(max(jumps_p)),
                "torso_velocity_jump_mm_s_max": mm(max(jumps_v)),
            },
            "hand_error_mm_max": mm(hand_err),
            "tolerance_mm": mm(params.tolerance),
        },
        "drake_zmp_planner": {
            "zmp_error_mm_max": mm(zp_max),
            "zmp_error_mm_rms": mm(zp_rms),
            "generation_ms_median": round(zp_wall * 1e3 / n_steps, 2),
            "R": zp_R,
            "R_sweep_zmp_error_mm_max": sweep,
        },
        "preview_control": {
            "zmp_error_mm_max": mm(pc_max),
            "zmp_error_mm_rms": mm(pc_rms),
            "generation_ms_median": round(pc_wall * 1e3 / n_steps, 2),
            "T_s": fm.DT,
            "preview_s": 1.6,
            "Q": 1.0,
            "R": 1e-6,
        },
        "error_ratio_max": {
            "drake_zmp_planner_over_fast_method": round(zp_max / fast_max, 1),
            "preview_control_over_fast_method": round(pc_max / fast_max, 1),
        },
        "plot": "pattern_zmp.png",
    }
    _plot(
        out / "pattern_zmp.png",
        t,
        traj["p_des"],
        {
            f"fast method (max {mm(fast_max)} mm)": (p_fast, "-"),
            f"ZmpPlanner R={zp_R:g} (max {mm(zp_max)} mm)": (p_zp, "--"),
            f"preview control (max {mm(pc_max)} mm)": (p_pc, ":"),
        },
    )
    path = out / "bench.json"
    data = {}
    if path.exists():
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            data = {}
    data["pattern"] = section
    write_text(path, json.dumps(data, indent=2) + "\n")
    return {"pattern": section}
