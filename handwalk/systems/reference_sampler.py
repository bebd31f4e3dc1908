"""Samples the pattern generator's reference for the 1 kHz compensator.

The pattern generator holds a whole trajectory (an abstract
:class:`~handwalk.walking.reference.WalkingReference`); the compensator needs
only the reference *now*, as the flat vector of
:class:`handwalk.systems.compensator.REF`. This system is that adapter.
"""

from __future__ import annotations

from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from handwalk.systems.compensator import REF


class ReferenceSampler(LeafSystem):
    """Input ``reference`` (abstract WalkingReference). Output ``sample``: the
    :data:`REF` vector at the context time (torso position and yaw, sole
    positions and yaws, desired ZMP, support phase code)."""

    def __init__(self):
        super().__init__()
        self.set_name("reference_sampler")
        self._in = self.DeclareAbstractInputPort("reference", Value[object](None))
        self.DeclareVectorOutputPort("sample", REF.size, self._calc)

    def _calc(self, context, output):
        s = self._in.Eval(context).sample(context.get_time())
        v = output.get_mutable_value()
        v[REF.torso_p] = s.p_WT
        v[REF.torso_yaw] = s.yaw_T
        for k in range(2):
            v[REF.foot_p[k]] = s.p_WF[k]
            v[REF.foot_yaw[k]] = s.yaw_F[k]
        v[REF.zmp] = s.p_zmp
        v[REF.support] = float(s.phase)
