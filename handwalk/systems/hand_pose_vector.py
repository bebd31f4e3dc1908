"""Layout of the hand command and torso pose vectors passed between systems.

Poses travel between LeafSystems as flat vectors, which Drake copies cheaply:
a pose X_AB is 12 numbers, R_AB row-major (9) then p_AB (3). The hand command
holds both hands, left then right, in world: 24 numbers.
"""

from __future__ import annotations

import numpy as np

POSE_SIZE = 12
HAND_COMMAND_SIZE = 2 * POSE_SIZE
HAND_SLOT = {"l": slice(0, POSE_SIZE), "r": slice(POSE_SIZE, 2 * POSE_SIZE)}


def pack_pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The 12-vector of a pose X_AB: R_AB row-major, then p_AB (m)."""
    return np.concatenate([np.asarray(R, dtype=float).reshape(9), np.asarray(p, dtype=float)])


def unpack_pose(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R (3, 3) and p (3,) of a packed pose (views, not copies)."""
    return v[:9].reshape(3, 3), v[9:12]


def pack_hands(R_WHl, p_WHl, R_WHr, p_WHr) -> np.ndarray:
    """The 24-vector hand command: left then right hand TCP pose in world (m)."""
    return np.concatenate([pack_pose(R_WHl, p_WHl), pack_pose(R_WHr, p_WHr)])


def unpack_hand(v: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray]:
    """R_WH (3, 3) and p_WH (3,) (m) of hand ``side`` in a hand command."""
    return unpack_pose(v[HAND_SLOT[side]])
