"""Dead-reckoning estimator of the torso pose, discrete at 1 kHz.

It reads only sensors: the leg encoders, the IMU orientation and the foot
normal forces. See :mod:`handwalk.kinematics.dead_reckoning` for the math.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.systems.framework import BasicVector, LeafSystem

from handwalk.kinematics.dead_reckoning import (
    footprint_of,
    sole_in_torso,
    support_after,
    torso_from_support,
)
from handwalk.model import robot as robot_model
from handwalk.systems.hand_pose_vector import POSE_SIZE, pack_pose

CONTROL_PERIOD_S = 1e-3
SIDE_CODE = {"l": 0.0, "r": 1.0}
CODE_SIDE = ("l", "r")


class DeadReckoningEstimator(LeafSystem):
    """Inputs: ``joint_positions`` (30, actuator order, rad), ``imu_orientation``
    (quaternion w x y z of R_WT), ``foot_forces`` (normal force on the left and
    right sole, N).

    Outputs (held in discrete state, sampled every 1 ms):
    ``torso_pose`` X_WT (12: R row-major, p, m), ``support`` (0 left, 1 right),
    ``footprints`` (x, y, yaw of the left then the right sole, as the robot
    believes them: the support one fixed, the other from leg kinematics).
    """

    def __init__(
        self,
        initial_footprints: np.ndarray,
        initial_torso_pose: np.ndarray,
        initial_support: str = "l",
        touchdown_force_n: float = 150.0,
    ):
        super().__init__()
        self.set_name("estimator")
        n = robot_model.NUM_JOINTS
        self._leg = robot_model.LEG
        self._threshold = float(touchdown_force_n)
        self._q = self.DeclareVectorInputPort("joint_positions", n).get_index()
        self._imu = self.DeclareVectorInputPort("imu_orientation", 4).get_index()
        self._forces = self.DeclareVectorInputPort("foot_forces", 2).get_index()
        fp = np.asarray(initial_footprints, dtype=float).reshape(6)
        self._pose = self.DeclareDiscreteState(BasicVector(np.asarray(initial_torso_pose, dtype=float)))
        self._support = self.DeclareDiscreteState(BasicVector([SIDE_CODE[initial_support]]))
        self._footprints = self.DeclareDiscreteState(BasicVector(fp))
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)
        self.DeclareStateOutputPort("torso_pose", self._pose)
        self.DeclareStateOutputPort("support", self._support)
        self.DeclareStateOutputPort("footprints", self._footprints)

    def _update(self, context, discrete_state):
        q = self.get_input_port(self._q).Eval(context)
        wxyz = self.get_input_port(self._imu).Eval(context)
        f = self.get_input_port(self._forces).Eval(context)
        R_WT = Quaternion(wxyz / np.linalg.norm(wxyz)).rotation()
        old = CODE_SIDE[int(context.get_discrete_state(self._support).get_value()[0])]
        footprints = context.get_discrete_state(self._footprints).get_value().reshape(2, 3).copy()
        soles = {s: sole_in_torso(s, q[self._leg[s]]) for s in CODE_SIDE}

        support = support_after(old, f[0], f[1], self._threshold)
        if support != old:
            # Touchdown: the new support footprint is where the chain from the
            # old support foot puts it now.
            R_TS, p_TS = soles[old]
            p_WT = torso_from_support(R_WT, footprints[CODE_SIDE.index(old)], p_TS)
            R_TN, p_TN = soles[support]
            footprints[CODE_SIDE.index(support)] = footprint_of(R_WT, p_WT, R_TN, p_TN)

        k = CODE_SIDE.index(support)
        p_WT = torso_from_support(R_WT, footprints[k], soles[support][1])
        swing = CODE_SIDE[1 - k]
        footprints[1 - k] = footprint_of(R_WT, p_WT, *soles[swing])

        discrete_state.set_value(self._pose, pack_pose(R_WT, p_WT))
        discrete_state.set_value(self._support, [SIDE_CODE[support]])
        discrete_state.set_value(self._footprints, footprints.reshape(6))

    @staticmethod
    def pose_size() -> int:
        return POSE_SIZE
