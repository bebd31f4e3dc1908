"""Where a scenario starts: the robot standing in its nominal posture."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from handwalk.kinematics.chain import arm_chain, leg_chain, robot_tree
from handwalk.model import robot as robot_model
from handwalk.walking.reference import SUPPORT_DOUBLE, pack_reference
from handwalk.systems.hand_pose_vector import pack_hands


@dataclasses.dataclass(frozen=True)
class InitialPosture:
    """Where the robot starts: the torso pose, joint angles, footprints
    (x, y, yaw per sole, left then right) and both hands' world poses."""

    X_WT: object  # RigidTransform
    joints: np.ndarray
    footprints: np.ndarray
    hand_poses: np.ndarray


def initial_posture() -> InitialPosture:
    X_WT = robot_model.nominal_torso_pose()
    q = robot_model.nominal_joint_angles()
    R_WT, p_WT = X_WT.rotation().matrix(), X_WT.translation()
    footprints = []
    for s in "lr":
        R_TS, p_TS = leg_chain(s).forward(q[robot_model.LEG[s]])
        p = p_WT + R_WT @ p_TS
        R = R_WT @ R_TS
        footprints.append([p[0], p[1], math.atan2(R[1, 0], R[0, 0])])
    hands = []
    for s in "lr":
        R_TH, p_TH = arm_chain(s).forward(q[robot_model.ARM[s]])
        hands.append((R_WT @ R_TH, p_WT + R_WT @ p_TH))
    return InitialPosture(
        X_WT=X_WT,
        joints=q,
        footprints=np.array(footprints),
        hand_poses=pack_hands(hands[0][0], hands[0][1], hands[1][0], hands[1][1]),
    )


def standing_reference(posture: InitialPosture) -> np.ndarray:
    """The reference for standing still: torso and feet where they start,
    the desired ZMP at the ground projection of the nominal centre of mass."""
    tree = robot_tree()
    R_WT, p_WT = posture.X_WT.rotation().matrix(), posture.X_WT.translation()
    R, p = tree.link_poses(R_WT, p_WT, posture.joints)
    com = (tree.com_positions(R, p) * tree.mass[:, None]).sum(axis=0) / tree.total_mass
    fl, fr = posture.footprints
    return pack_reference(
        p_WT, 0.0, [fl[0], fl[1], 0.0], fl[2], [fr[0], fr[1], 0.0], fr[2], com[:2], SUPPORT_DOUBLE
    )


