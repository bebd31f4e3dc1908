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
from handwalk.systems.hand_pose_vector import HAND_SLOT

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

