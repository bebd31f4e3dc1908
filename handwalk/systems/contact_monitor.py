"""Ground-truth contact monitor, for the metrics only (never for control).

From the simulated plant's contact results it computes the true centre of
pressure of the ground reaction, the support polygon of the sole contact
points that carry load, the CoP's margin inside that polygon, and whether any
body other than a sole touches the ground (which is a fall).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from handwalk.walking.support_polygon import convex_hull, signed_distance_inside

MONITOR_SIZE = 5  # cop_x, cop_y, margin, total normal force, non-foot contact
LOAD_THRESHOLD_N = 1.0


class ContactMonitor(LeafSystem):
    """Input ``contact_results`` (abstract, from the simulated plant).
    Output ``contact_summary``: [CoP x, CoP y (m, world), CoP margin inside
    the support polygon (m, negative outside), total normal force (N),
    1.0 if a non-sole body of the robot touches the ground else 0.0]."""

    def __init__(self, plant, robot_model):
        super().__init__()
        self.set_name("contact_monitor")
        self._ground_bodies = {int(plant.world_body().index())}
        self._foot_bodies = {int(plant.GetBodyByName(f"{s}_foot", robot_model).index()) for s in "lr"}
        self._robot_bodies = {int(b) for b in plant.GetBodyIndices(robot_model)}
        self._in = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        ).get_index()
        self.DeclareVectorOutputPort("contact_summary", MONITOR_SIZE, self._calc)

    def _calc(self, context, output):
        results = self.get_input_port(self._in).Eval(context)
        points, forces = [], []
        nonfoot = 0.0
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            if a in self._ground_bodies:
                robot_body, sign = b, 1.0  # force on B (the robot) is +f
            elif b in self._ground_bodies:
                robot_body, sign = a, -1.0
            else:
                continue
            if robot_body not in self._robot_bodies:
                continue
            f = sign * info.contact_force()
            if robot_body not in self._foot_bodies:
                nonfoot = 1.0
                continue
            if f[2] > LOAD_THRESHOLD_N:
                points.append(info.contact_point())
                forces.append(f[2])
        out = np.array([np.nan, np.nan, np.nan, 0.0, nonfoot])
        if forces:
            P = np.array(points)
            fz = np.array(forces)
            cop = (P[:, :2] * fz[:, None]).sum(axis=0) / fz.sum()
            hull = convex_hull(P[:, :2])
            out[:2] = cop
            out[2] = signed_distance_inside(cop, hull)
            out[3] = fz.sum()
        output.SetFromVector(out)
