"""Ground-truth contact monitor, for the metrics only (never for control).

From the simulated plant's contact results and body poses it computes the
true centre of pressure of the ground reaction; the support polygon, the
convex hull of the sole rectangles of the feet that carry load; the CoP's
margin inside that polygon; and whether any body other than a sole touches
the ground (which is a fall).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from handwalk.model import spec
from handwalk.walking.support_polygon import convex_hull, signed_distance_inside

MONITOR_SIZE = 5  # cop_x, cop_y, margin, total normal force, non-foot contact
LOAD_THRESHOLD_N = 1.0
#: A foot whose contacts carry less than this (N) is not part of the support.
FOOT_SUPPORT_N = 10.0
#: Corners of the sole rectangle in the foot link frame (m).
SOLE_CORNERS_F = np.array(
    [
        [spec.FOOT_FORWARD + sx * spec.FOOT_LENGTH / 2, sy * spec.FOOT_WIDTH / 2, -spec.FT_TO_SOLE]
        for sx in (1.0, -1.0)
        for sy in (1.0, -1.0)
    ]
)


class ContactMonitor(LeafSystem):
    """Inputs ``contact_results`` and ``body_poses`` (abstract, from the
    simulated plant). Output ``contact_summary``: [CoP x, CoP y (m, world),
    CoP margin inside the support polygon (m; 0 on its edge), total normal
    force (N), 1.0 if a non-sole body of the robot touches the ground else
    0.0]."""

    def __init__(self, plant, robot_model):
        super().__init__()
        self.set_name("contact_monitor")
        self._ground_bodies = {int(plant.world_body().index())}
        self._foot_bodies = [int(plant.GetBodyByName(f"{s}_foot", robot_model).index()) for s in "lr"]
        self._robot_bodies = {int(b) for b in plant.GetBodyIndices(robot_model)}
        self._in = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        ).get_index()
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        ).get_index()
        self.DeclareVectorOutputPort("contact_summary", MONITOR_SIZE, self._calc)

    def _calc(self, context, output):
        results = self.get_input_port(self._in).Eval(context)
        points, forces = [], []
        foot_load = {b: 0.0 for b in self._foot_bodies}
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
            if robot_body not in foot_load:
                nonfoot = 1.0
                continue
            if f[2] > LOAD_THRESHOLD_N:
                points.append(info.contact_point())
                forces.append(f[2])
                foot_load[robot_body] += f[2]
        out = np.array([np.nan, np.nan, np.nan, 0.0, nonfoot])
        if forces:
            P = np.array(points)
            fz = np.array(forces)
            cop = (P[:, :2] * fz[:, None]).sum(axis=0) / fz.sum()
            poses = self.get_input_port(self._poses).Eval(context)
            corners = [
                poses[body].multiply(SOLE_CORNERS_F.T).T[:, :2]
                for body, load in foot_load.items()
                if load > FOOT_SUPPORT_N
            ]
            out[:2] = cop
            if corners:
                out[2] = signed_distance_inside(cop, convex_hull(np.vstack(corners)))
            out[3] = fz.sum()
        output.SetFromVector(out)
