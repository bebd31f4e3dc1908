"""Metrics of a run, computed from its logs after the simulation.

Ground truth (the simulated plant's state and contacts) is used here, and only
here. Hand positions are recomputed from logged joint angles with the numpy
kinematics of :mod:`handwalk.kinematics.chain`, which matches Drake's forward
kinematics to machine precision.
"""

from __future__ import annotations

import numpy as np

from handwalk.kinematics.chain import arm_chain
from handwalk.model import robot as robot_model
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
