"""Metrics of a run, computed from its logs after the simulation.

Ground truth (the simulated plant's state and contacts) is used here, and only
here. The true hand and sole poses come from Drake's forward kinematics of the
simulated plant on its logged state (:mod:`handwalk.scenarios.run`); the numpy
arm chain (:func:`hand_positions`), which the arm IK inverts, is computed
beside it as a cross-check. Steps are the touchdowns of the logged contact
forces (:func:`ground_truth_touchdowns`), not the estimator's count.
"""

from __future__ import annotations

import numpy as np

from handwalk.kinematics.chain import arm_chain
from handwalk.model import robot as robot_model
from handwalk.model import spec
from handwalk.systems import tick_timer
from handwalk.systems.contact_monitor import (
    FOOT_COLUMN,
    FOOT_SUPPORT_N,
    LOAD_THRESHOLD_N,
    NONFOOT_COLUMN,
    SOLE_CORNERS_L,
)
from handwalk.systems.hand_pose_vector import HAND_SLOT
from handwalk.walking.support_polygon import convex_hull, signed_distance_inside

#: A fall: torso below this height (m) ...
FALL_TORSO_HEIGHT_M = 0.45
#: ... or tilted more than this from upright (deg), or a non-sole body on the ground.
FALL_TILT_DEG = 40.0


def hand_positions(R_WT: np.ndarray, p_WT: np.ndarray, joints: np.ndarray) -> dict[str, np.ndarray]:
    """p_WH of both hands' tool centre points ``(N, 3)`` from torso poses and
    joint angles (actuator order)."""
    out = {}
    for s in "lr":
        _, p_TH = arm_chain(s).forward(joints[:, robot_model.ARM[s]])
        out[s] = p_WT + np.einsum("nij,nj->ni", R_WT, p_TH)
    return out


def error_stats_mm(commanded: np.ndarray, actual: np.ndarray) -> dict[str, float]:
    """RMS and maximum of the position error norm, and the largest
    peak-to-peak width over x, y, z of the error (actual − commanded): the
    paper's "oscillation width", which a moving command does not inflate.
    All in mm, for ``(N, 3)`` arrays in m (world frame).
    """
    e = actual - commanded
    norm = np.linalg.norm(e, axis=1)
    return {
        "rms": float(np.sqrt(np.mean(norm**2)) * 1e3),
        "max": float(norm.max() * 1e3),
        "p2p": float((e.max(axis=0) - e.min(axis=0)).max() * 1e3),
    }


def fall_detected(R_WT: np.ndarray, p_WT: np.ndarray, nonfoot_contact: np.ndarray) -> tuple[bool, float | None]:
    """Whether (and when, as a sample index) the robot fell, from ground
    truth: torso too low, tilted too far, or a non-sole body on the ground."""
    tilt = np.degrees(np.arccos(np.clip(R_WT[:, 2, 2], -1.0, 1.0)))
    bad = (p_WT[:, 2] < FALL_TORSO_HEIGHT_M) | (tilt > FALL_TILT_DEG)
    first = int(np.argmax(bad)) if bad.any() else None
    contact_fall = bool(np.any(nonfoot_contact > 0.5))
    return bool(bad.any()) or contact_fall, first


def tick_stats(histogram: np.ndarray) -> dict[str, float]:
    """Median and 99th percentile (µs) of a tick histogram's counts."""
    return {
        "median": round(tick_timer.percentile_us(histogram, 50.0), 1),
        "p99": round(tick_timer.percentile_us(histogram, 99.0), 1),
    }


def hand_command_positions(hand_log: np.ndarray) -> dict[str, np.ndarray]:
    """Commanded p_WH ``(N, 3)`` per hand from the logged 24-vectors ``(N, 24)``."""
    return {s: hand_log[:, HAND_SLOT[s].start + 9 : HAND_SLOT[s].start + 12] for s in "lr"}


def nonfoot_contact(contact: np.ndarray) -> np.ndarray:
    """1.0 where a robot body other than the feet touches the ground, else
    0.0, from the contact monitor's log ``(N, MONITOR_SIZE)``."""
    return contact[:, NONFOOT_COLUMN]


def cop_and_support_margin(
    contact: np.ndarray, R_WL: np.ndarray, p_WL: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Ground-truth centre of pressure and its margin inside the support polygon.

    ``contact``: the contact monitor's log ``(N, MONITOR_SIZE)``. ``R_WL``
    ``(N, 2, 3, 3)`` and ``p_WL`` ``(N, 2, 3)``: the true poses of the left and
    right foot links at the same sample times.

    Returns p_WCoP.xy ``(N, 2)`` (m, world), NaN where the feet carry no load,
    and the CoP's signed distance inside the support polygon ``(N,)`` (m;
    positive inside, 0 on its edge), NaN where there is no CoP or no foot
    carries FOOT_SUPPORT_N. The support polygon is the convex hull of the
    sole rectangles of the feet that carry that load.
    """
    feet = [contact[:, FOOT_COLUMN[s] : FOOT_COLUMN[s] + 3] for s in "lr"]
    fz = feet[0][:, 0] + feet[1][:, 0]
    moment = feet[0][:, 1:] + feet[1][:, 1:]
    # Every counted contact point carries more than LOAD_THRESHOLD_N, so a
    # total above it means at least one point, as the monitor counted them.
    has_cop = fz > LOAD_THRESHOLD_N
    cop = np.full((len(contact), 2), np.nan)
    cop[has_cop] = moment[has_cop] / fz[has_cop, None]
    loaded = np.column_stack([f[:, 0] > FOOT_SUPPORT_N for f in feet])  # (N, 2)
    corners_W = sole_corners_W(R_WL, p_WL)  # (N, 2, 4, 2)
    margin = np.full(len(contact), np.nan)
    for n in np.nonzero(has_cop & loaded.any(axis=1))[0]:
        hull = convex_hull(corners_W[n][loaded[n]].reshape(-1, 2))
        margin[n] = signed_distance_inside(cop[n], hull)
    return cop, margin


def sole_corners_W(R_WL: np.ndarray, p_WL: np.ndarray) -> np.ndarray:
    """The xy of the sole rectangle's corners in world ``(..., 4, 2)`` (m),
    for foot link poses ``R_WL`` ``(..., 3, 3)`` and ``p_WL`` ``(..., 3)``."""
    p_WC = np.einsum("...ij,kj->...ki", R_WL, SOLE_CORNERS_L) + p_WL[..., None, :]
    return p_WC[..., :2]


def matching_samples(t: np.ndarray, t_query: np.ndarray, tol_s: float = 1e-6) -> np.ndarray:
    """Indices into the increasing times ``t`` (s), spaced more than
    2 ``tol_s`` apart, of the samples at ``t_query`` (s). Raises if one of
    ``t_query`` has no sample within ``tol_s``."""
    i = np.searchsorted(t, np.asarray(t_query) - tol_s)
    if np.any(i >= len(t)) or np.any(np.abs(t[np.minimum(i, len(t) - 1)] - t_query) > tol_s):
        raise ValueError("no sample at some of the query times")
    return i


#: A foot is off the ground while none of its contact points carries more
#: than LOAD_THRESHOLD_N (the monitor then logs fz = 0), and on it once they
#: carry more than FOOT_SUPPORT_N together.
#: A landing is a touchdown if the foot was off the ground for at least this
#: long (s) before it: far shorter than any swing (0.2 s and more), far
#: longer than the few ms a landing foot bounces off the ground.
TOUCHDOWN_DEBOUNCE_S = 0.03


def ground_truth_touchdowns(t: np.ndarray, fz: np.ndarray, debounce_s: float = TOUCHDOWN_DEBOUNCE_S) -> list[tuple[int, int]]:
    """Touchdowns in a contact log: ``(sample index, foot)`` in time order.

    ``t`` ``(N,)`` (s) and ``fz`` ``(N, 2)`` (N): the ground's normal force
    on the left (0) and right (1) foot, as the contact monitor logs it at
    every plant step. A touchdown of a foot is the first sample at which it
    carries more than FOOT_SUPPORT_N after having been off the ground
    (fz ≤ LOAD_THRESHOLD_N) for ``debounce_s`` without a break. Every real
    landing counts, planned or not, so a stumble (an extra recovery step, a
    swing foot that scuffs the ground and lifts again) shows as more
    touchdowns than the plan has, while a landing's bounce, a loaded foot
    rocking on its points, or a foot that only unloads without leaving the
    ground does not count. The feet are on the ground at t[0].
    """
    t = np.asarray(t, dtype=float)
    fz = np.asarray(fz, dtype=float)
    if fz.ndim != 2 or fz.shape != (len(t), 2):
        raise ValueError(f"fz must be (N, 2) for N = {len(t)} times, got shape {fz.shape}")
    if not debounce_s > 0.0:
        raise ValueError(f"debounce_s must be positive, got {debounce_s}")
    events = []
    for foot in range(2):
        off = fz[:, foot] <= LOAD_THRESHOLD_N
        on = fz[:, foot] > FOOT_SUPPORT_N
        off_since = None  # time of the first sample of the current off-ground run
        airborne = False  # an off-ground run of debounce_s since the last touchdown
        for n in range(len(t)):
            if off[n]:
                if off_since is None:
                    off_since = t[n]
                # The run covers its samples' whole plant steps.
                if t[n] - off_since + (t[1] - t[0] if len(t) > 1 else 0.0) >= debounce_s - 1e-9:
                    airborne = True
                continue
            off_since = None
            if on[n] and airborne:
                events.append((n, foot))
                airborne = False
    events.sort()
    return events


def loaded_intervals(fz_foot: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``[start, stop)`` of samples at which one foot carries
    more than FOOT_SUPPORT_N (``fz_foot`` ``(N,)``, N)."""
    on = np.concatenate([[False], np.asarray(fz_foot) > FOOT_SUPPORT_N, [False]])
    edges = np.flatnonzero(np.diff(on.astype(int)))
    return list(zip(edges[0::2].tolist(), edges[1::2].tolist()))


def foot_cops_W(contact: np.ndarray) -> np.ndarray:
    """Each foot's own centre of pressure, p_WCoP.xy of the left and of the
    right foot ``(N, 2, 2)`` (m, world), from the contact monitor's log
    ``contact`` ``(N, MONITOR_SIZE)``; NaN where that foot carries no more
    than LOAD_THRESHOLD_N."""
    out = np.full((len(contact), 2, 2), np.nan)
    for k, s in enumerate("lr"):
        fz, moment = contact[:, FOOT_COLUMN[s]], contact[:, FOOT_COLUMN[s] + 1 : FOOT_COLUMN[s] + 3]
        has = fz > LOAD_THRESHOLD_N
        out[has, k] = moment[has] / fz[has, None]
    return out


def largest_slip_m(fz: np.ndarray, cop_W: np.ndarray, R_WL: np.ndarray, p_WL: np.ndarray) -> float:
    """The largest horizontal distance (m) a loaded foot slid on the ground,
    over every loaded stretch (more than FOOT_SUPPORT_N) of either foot.

    A foot that does not slide keeps the sole's material point under its
    centre of pressure still: a flat foot whose CoP travels across it, a
    foot that rolls about an edge (its CoP on that edge) and a foot that
    spins about its CoP all keep it. So the slide is that point's motion:
    at each sample k the sole point c_L under the foot's CoP (the point of
    the sole plane, z_L = −FT_TO_SOLE in the foot link frame L, whose world
    x, y is the CoP's) moves by p_WL,k+1 + R_WL,k+1 c_L − p_WCoP,k to the
    next sample; a stretch's slide is the largest horizontal length of the
    sum of those moves from its start. The sole origin's drift is not: a
    foot that rocks 4° onto its toe moves its origin by a centimetre
    without sliding.

    ``fz`` ``(N, 2)`` (N): each foot's normal force; ``cop_W`` ``(N, 2, 2)``
    (m, world): each foot's CoP (:func:`foot_cops_W`); ``R_WL`` ``(N, 2, 3,
    3)`` and ``p_WL`` ``(N, 2, 3)``: the true foot link poses at the same
    samples. 0 if no foot is ever loaded for two samples."""
    slip = 0.0
    for foot in range(2):
        for a, b in loaded_intervals(fz[:, foot]):
            if b - a < 2:
                continue
            R, p, c = R_WL[a:b, foot], p_WL[a:b, foot], cop_W[a:b, foot]
            # The sole point (u, v, −FT_TO_SOLE) in L whose world x, y is the CoP.
            rhs = c - p[:, :2] + R[:, :2, 2] * spec.FT_TO_SOLE
            uv = np.linalg.solve(R[:, :2, :2], rhs[..., None])[..., 0]
            c_L = np.concatenate([uv, np.full((len(uv), 1), -spec.FT_TO_SOLE)], axis=1)
            moved = p[1:, :2] + np.einsum("nij,nj->ni", R[1:, :2, :], c_L[:-1]) - c[:-1]
            drift = np.linalg.norm(np.cumsum(moved, axis=0), axis=1)
            slip = max(slip, float(drift.max()))
    return slip


def landing_errors_m(touchdowns, t: np.ndarray, p_WS: np.ndarray, planned) -> np.ndarray:
    """Horizontal distance (m) from each touchdown's true sole position to
    its planned footprint.

    ``touchdowns``: ``(sample index, foot)`` (:func:`ground_truth_touchdowns`)
    into ``t`` ``(N,)`` (s) and ``p_WS`` ``(N, 2, 3)`` (m, world, true sole
    frame origins). ``planned``: the plan's footprints (``side``, ``x``,
    ``y``, ``t_touchdown``). Each touchdown is compared with the planned
    landing of the same foot nearest in time, so that an unplanned extra
    touchdown is measured against the footprint it should have kept."""
    side_of = ("l", "r")
    errors = []
    for n, foot in touchdowns:
        own = [f for f in planned if f.side == side_of[foot]]
        if not own:
            continue
        f = min(own, key=lambda f: abs(f.t_touchdown - t[n]))
        errors.append(float(np.hypot(p_WS[n, foot, 0] - f.x, p_WS[n, foot, 1] - f.y)))
    return np.array(errors)


def support_feet(fz: np.ndarray) -> np.ndarray:
    """How many feet carry more than FOOT_SUPPORT_N, per sample ``(N,)``."""
    return (np.asarray(fz) > FOOT_SUPPORT_N).sum(axis=1)


def zmp_tracking_mm(cop: np.ndarray, zmp_desired: np.ndarray, feet_loaded: np.ndarray) -> dict:
    """The true centre of pressure against the reference's desired ZMP.

    ``cop`` and ``zmp_desired`` ``(N, 2)`` (m, world) at the same samples,
    ``cop`` NaN where no foot carries load; ``feet_loaded`` ``(N,)``: the
    number of feet in support (:func:`support_feet`). Returns the RMS and
    maximum of |CoP − ZMP_d| (mm) over the samples with a CoP and a foot in
    support, and the same over single and over double support alone."""
    e = np.linalg.norm(np.asarray(cop) - np.asarray(zmp_desired), axis=1)
    out = {}
    for name, mask in (("all", feet_loaded >= 1), ("single", feet_loaded == 1), ("double", feet_loaded == 2)):
        sel = e[mask & np.isfinite(e)]
        if not sel.size:
            continue
        stats = {"rms": float(np.sqrt(np.mean(sel**2)) * 1e3), "max": float(sel.max() * 1e3)}
        if name == "all":
            out.update(stats)
        else:
            out[name] = stats
    return out
