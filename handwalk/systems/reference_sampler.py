"""Samples the pattern generator's reference for the 1 kHz compensator.

The pattern generator holds a whole trajectory (an abstract
:class:`~handwalk.walking.reference.WalkingReference`); the compensator needs
only the reference *now*, as the flat vector of
:class:`handwalk.walking.reference.REF`. This system is that adapter.
"""

from __future__ import annotations

from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from handwalk.walking.reference import REF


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
        output.SetFromVector(self._in.Eval(context).balance_sample(context.get_time()))
