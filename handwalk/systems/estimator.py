"""Dead-reckoning estimator of the torso pose, discrete at 1 kHz.

It reads only sensors: the leg encoders, the IMU orientation and the foot
normal forces. See :mod:`handwalk.kinematics.dead_reckoning` for the math.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from handwalk.constants import CONTROL_PERIOD_S
from handwalk.kinematics.dead_reckoning import (
    footprint_of_scalar,
    quaternion_rotation,
    sole_in_torso_scalar,
    support_after,
    torso_from_support_scalar,
)
from handwalk.model import robot as robot_model

#: A foot touches down above this normal force (N) and lifts off below the
#: second; the gap keeps a foot sharing the load from flickering.
TOUCHDOWN_N, LIFTOFF_N = 150.0, 10.0
#: By default a foot must have been off the ground this long (s) for its
#: landing to count as a step: a landing's bounce lifts it for some tens of
#: ms, a swing for hundreds. A fast gait passes a shorter one.
MIN_SWING_S = 0.1
SIDE_CODE = {"l": 0.0, "r": 1.0}
CODE_SIDE = ("l", "r")


class DeadReckoningEstimator(LeafSystem):
    """Inputs: ``joint_positions`` (30, actuator order, rad), ``imu_orientation``
    (quaternion w x y z of R_WT), ``foot_forces`` (normal force on the left and
    right sole, N).

    Outputs (held in discrete state, sampled every 1 ms):
    ``torso_pose`` X_WT (12: R row-major, p, m), ``support`` (0 left, 1 right),
    ``touchdowns`` (the number of touchdowns detected so far: the steps),
    ``footprints`` (x, y, yaw of the left then the right sole, as the robot
    believes them: the support one fixed, the other from leg kinematics).
    """

    def __init__(
        self,
        initial_footprints: np.ndarray,
        initial_torso_pose: np.ndarray,
        initial_support: str = "l",
        touchdown_force_n: float = TOUCHDOWN_N,
        liftoff_force_n: float = LIFTOFF_N,
        min_swing_s: float = MIN_SWING_S,
    ):
        super().__init__()
        self.set_name("estimator")
        n = robot_model.NUM_JOINTS
        self._leg_l, self._leg_r = (robot_model.as_slice(robot_model.LEG[side]) for side in CODE_SIDE)
        self._on = float(touchdown_force_n)
        self._off = float(liftoff_force_n)
        if not min_swing_s >= 0.0:
            raise ValueError(f"min_swing_s must be >= 0 s, got {min_swing_s!r}")
        self._min_swing = float(min_swing_s)
        self._q = self.DeclareVectorInputPort("joint_positions", n)
        self._imu = self.DeclareVectorInputPort("imu_orientation", 4)
        self._forces = self.DeclareVectorInputPort("foot_forces", 2)
        fp = np.asarray(initial_footprints, dtype=float).reshape(6)
        self._pose = self.DeclareDiscreteState(BasicVector(np.asarray(initial_torso_pose, dtype=float)))
        self._support = self.DeclareDiscreteState(BasicVector([SIDE_CODE[initial_support]]))
        self._footprints = self.DeclareDiscreteState(BasicVector(fp))
        self._contact = self.DeclareDiscreteState(BasicVector([1.0, 1.0]))  # both feet down
        self._touchdowns = self.DeclareDiscreteState(1)
        self._lifted_at = self.DeclareDiscreteState(BasicVector([-math.inf, -math.inf]))  # s, per foot
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)
        self.DeclareStateOutputPort("torso_pose", self._pose)
        self.DeclareStateOutputPort("support", self._support)
        self.DeclareStateOutputPort("footprints", self._footprints)
        self.DeclareStateOutputPort("touchdowns", self._touchdowns)

    def _update(self, context, discrete_state):
        """One 1 ms update, on plain floats (numpy and Drake's Quaternion cost
        more per call than the arithmetic on 3-vectors). The state is updated
        in place: Drake hands a discrete update the current values, so the
        groups that did not change are left alone."""
        q = self._q.Eval(context).tolist()
        R_WT = quaternion_rotation(self._imu.Eval(context).tolist())
        f_left, f_right = self._forces.Eval(context).tolist()
        support_value = discrete_state.get_mutable_value(self._support)
        contact_value = discrete_state.get_mutable_value(self._contact)
        old = int(support_value[0])
        left, right = contact_value.tolist()
        was = (left > 0.5, right > 0.5)
        t = context.get_time()
        lifted_value = discrete_state.get_mutable_value(self._lifted_at)
        lifted = lifted_value.tolist()
        swung = (t - lifted[0] >= self._min_swing, t - lifted[1] >= self._min_swing)
        support, contact, touchdown = support_after(
            CODE_SIDE[old], was, f_left, f_right, self._on, self._off, swung
        )
        if contact != was:
            contact_value[:] = contact
            lifted_value[:] = [t if w and not c else x for w, c, x in zip(was, contact, lifted)]
        if touchdown:
            discrete_state.get_mutable_value(self._touchdowns)[0] += 1.0
        # Both soles every tick: the support one places the torso, the other
        # gets its footprint from there.
        soles = (sole_in_torso_scalar("l", q[self._leg_l]), sole_in_torso_scalar("r", q[self._leg_r]))
        footprints_value = discrete_state.get_mutable_value(self._footprints)
        flat = footprints_value.tolist()
        footprints = [flat[0:3], flat[3:6]]
        k = CODE_SIDE.index(support)
        if k != old:
            # The support moved (a touchdown, or the support foot lifting out
            # of double support): the new support footprint is where the
            # chain from the old support foot puts it now.
            p_WT = torso_from_support_scalar(R_WT, footprints[old], soles[old][1])
            footprints[k] = footprint_of_scalar(R_WT, p_WT, *soles[k])
            support_value[0] = SIDE_CODE[support]
        p_WT = torso_from_support_scalar(R_WT, footprints[k], soles[k][1])
        footprints[1 - k] = footprint_of_scalar(R_WT, p_WT, *soles[1 - k])
        discrete_state.get_mutable_value(self._pose)[:] = (*R_WT, *p_WT)
        footprints_value[:] = (*footprints[0], *footprints[1])
