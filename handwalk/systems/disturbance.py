"""Disturbances applied to the simulated world (not part of the controller)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem


class TorsoPush(LeafSystem):
    """A constant world-frame force f_W (N) on a body's origin during
    [t_start, t_start + duration): a push of impulse f_W · duration (N·s).

    Output ``applied_forces``: a list of ExternallyAppliedSpatialForce for the
    plant's applied spatial force input (empty outside the push).
    """

    def __init__(self, body_index, t_start: float, duration: float, force_W):
        super().__init__()
        self.set_name("torso_push")
        self._push = ExternallyAppliedSpatialForce()
        self._push.body_index = body_index
        self._push.p_BoBq_B = np.zeros(3)
        self._push.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(force_W, dtype=float))
        self._window = (float(t_start), float(t_start) + float(duration))
        self.DeclareAbstractOutputPort(
            "applied_forces",
            lambda: Value[list[ExternallyAppliedSpatialForce]]([]),
            self._calc,
        )

    def _calc(self, context, output):
        t0, t1 = self._window
        output.set_value([self._push] if t0 <= context.get_time() < t1 else [])
