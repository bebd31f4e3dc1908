"""The simulated person's legs: walks the person's hand along its path at a
pace that waits for the robot (:func:`handwalk.scenarios.world.person_pace`).

This system is part of the simulated world, not of the robot's control: it
reads the plant's ground truth, the stretch of the person's arm (the bushing
between the person's grip and the robot's hand), because that is what the
person feels. Its output drives the servos of the person's hand carriage.

The person's clock T runs at the pace set by the felt pull, low-passed over
the person's reaction time; the hand's set-point is the path's minimum-jerk
profile at T (:func:`handwalk.scenarios.world.person_hand_offsets`), its
velocity that of the profile times the pace. The pace is decided every
``period_s``; between decisions T advances linearly with time, so the
set-point stays continuous.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from handwalk.scenarios.world import PersonPath, person_hand_offsets, person_pace
from handwalk.walking.filters import low_pass_gain, low_pass_step

#: The person's reaction time: the time constant of the felt pull's low-pass
#: (s). Human reaction to a haptic cue is 0.1-0.2 s.
REACTION_S = 0.15
#: How often the person decides the pace (s).
DECISION_PERIOD_S = 0.01

# State slots: the person's clock T (s), its rate (the pace), the low-passed
# felt pull (N), the time of the last decision (s).
_CLOCK, _PACE, _FELT, _DECIDED = range(4)


class PersonWalker(LeafSystem):
    """Input ``body_poses`` (abstract, the plant's body poses output):
    ground truth. Output ``desired_state`` (6): the person's carriage
    set-point [x, y, yaw, ẋ, ẏ, ẏaw] as offsets from the start pose (m, rad;
    m/s, rad/s), for the plant's desired state input of the person model.
    Output ``clock`` (2): the person's clock T (s) and the pace.

    Args:
        person_hand_body, robot_hand_body: the bodies of the person's grip
            and of the robot's hand, in the plant whose body poses feed
            ``body_poses``.
        p_PA, p_RC: the grip point in the person's hand body and the robot's
            hand TCP in its hand body (m): the two ends of the arm.
        stiffness_n_m: the arm's translational stiffness (N/m): the felt
            pull is this times the horizontal stretch.
        path: the person's path and pace limits.
        period_s: how often the person decides the pace (s).
        reaction_s: the felt pull's low-pass time constant (s).
    """

    def __init__(self, person_hand_body, robot_hand_body, p_PA, p_RC, stiffness_n_m: float, path: PersonPath,
                 period_s: float = DECISION_PERIOD_S, reaction_s: float = REACTION_S):
        super().__init__()
        self.set_name("person_walker")
        if not (math.isfinite(stiffness_n_m) and stiffness_n_m > 0.0):
            raise ValueError(f"stiffness_n_m must be positive, got {stiffness_n_m}")
        if not (period_s > 0.0 and reaction_s > 0.0):
            raise ValueError("period_s and reaction_s must be positive")
        self._person = person_hand_body.index()
        self._robot = robot_hand_body.index()
        self._p_PA = np.asarray(p_PA, dtype=float)
        self._p_RC = np.asarray(p_RC, dtype=float)
        self._k = float(stiffness_n_m)
        self._path = path
        self._alpha = low_pass_gain(reaction_s, period_s)
        self._poses = self.DeclareAbstractInputPort("body_poses", person_hand_body.GetParentPlant()
                                                    .get_body_poses_output_port().Allocate())
        self._state = self.DeclareDiscreteState(np.array([0.0, 1.0, 0.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._decide)
        prerequisites = {self.time_ticket(), self.xd_ticket()}
        self.DeclareVectorOutputPort("desired_state", BasicVector(6), self._calc_desired,
                                     prerequisites_of_calc=prerequisites)
        self.DeclareVectorOutputPort("clock", BasicVector(2), self._calc_clock, prerequisites_of_calc=prerequisites)

    def felt_pull(self, context) -> float:
        """The arm's pull (N): stiffness times the horizontal distance
        between the robot's hand TCP and the person's grip (ground truth)."""
        poses = self._poses.Eval(context)
        p_A = poses[self._person].multiply(self._p_PA)
        p_C = poses[self._robot].multiply(self._p_RC)
        return self._k * math.hypot(p_C[0] - p_A[0], p_C[1] - p_A[1])

    def _decide(self, context, discrete_state):
        x = context.get_discrete_state(self._state).get_value()
        now = context.get_time()
        clock = x[_CLOCK] + x[_PACE] * (now - x[_DECIDED])
        (felt,) = low_pass_step((x[_FELT],), (self.felt_pull(context),), self._alpha)
        pace = person_pace(felt, self._path) if now >= self._path.start_s else 1.0
        discrete_state.get_mutable_vector(self._state).SetFromVector([clock, pace, felt, now])

    def _clock(self, context) -> tuple[float, float]:
        x = context.get_discrete_state(self._state).get_value()
        return x[_CLOCK] + x[_PACE] * (context.get_time() - x[_DECIDED]), x[_PACE]

    def _calc_desired(self, context, output):
        clock, pace = self._clock(context)
        q, v = person_hand_offsets(np.array([clock]), self._path)
        output.SetFromVector(np.concatenate([q[0], v[0] * pace]))

    def _calc_clock(self, context, output):
        output.SetFromVector(self._clock(context))
