"""Where the markers and cameras are on the robot's body, from its joint
angles alone: the body's geometry that tells the hand marker apart
(paper Sec. 7.4).

Poses are in the torso frame T: the cameras' from the numpy kinematic tree
(:func:`handwalk.kinematics.chain.robot_tree`) and the camera frames of
:mod:`handwalk.model.spec`, the hand marker's through the arm's compiled
chain (:class:`handwalk.kinematics.chain.AxisChain`); nothing here reads the
simulated plant.
"""

from __future__ import annotations

import functools

import numpy as np

from handwalk.kinematics.chain import AxisChain, Chain, robot_tree, rpy_matrix
from handwalk.model import robot as robot_model
from handwalk.model import spec

#: The hand marker's centre in the hand link frame H (m): on the face of the
#: hand that looks up when the arm reaches forward, standing out of it by
#: its radius.
P_HM = np.array([0.045, 0.0, -0.06])
#: The markers' radius (m).
MARKER_RADIUS_M = 0.02


def _frame_in_link(name: str) -> np.ndarray:
    f = spec.FRAME_BY_NAME[name]
    X = np.eye(4)
    X[:3, :3] = rpy_matrix(f.rpy_LF)
    X[:3, 3] = f.p_LF
    return X


@functools.cache
def _head_index() -> int:
    return robot_tree().names.index("head")


def camera_poses_in_torso(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """X_TL and X_TR ``(4, 4)``: the left and right camera frames in the
    torso frame, for joint angles ``joints`` (30, actuator order, rad)."""
    R, p = robot_tree().link_poses(np.eye(3), np.zeros(3), joints)
    head = _head_index()
    X_THd = np.eye(4)
    X_THd[:3, :3], X_THd[:3, 3] = R[head], p[head]
    return X_THd @ _frame_in_link("left_camera"), X_THd @ _frame_in_link("right_camera")


@functools.cache
def _hand_chain(side: str) -> AxisChain:
    """The compiled chain from the torso to the ``side`` hand link."""
    return AxisChain.of(Chain.between(spec.ROOT_LINK, f"{side}_hand"))


def hand_marker_in_torso(joints: np.ndarray, side: str) -> np.ndarray:
    """p_TM ``(3,)``: the hand marker's centre in the torso frame (m), for
    joint angles ``joints`` (30, actuator order, rad), through the arm's
    chain alone (the neck aims at it every tick while the marker is out of
    view; the whole tree would cost a hundred times more)."""
    R_TH, p_TH = _hand_chain(side).forward_one(np.asarray(joints, dtype=float)[robot_model.ARM[side]])
    return p_TH + R_TH @ P_HM


def stereo_baseline_pose() -> np.ndarray:
    """X_LR ``(4, 4)``: the right camera in the left camera's frame, fixed by
    the head's build (a rigid stereo rig)."""
    return np.linalg.inv(_frame_in_link("left_camera")) @ _frame_in_link("right_camera")
