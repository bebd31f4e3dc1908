"""A LeafSystem whose outputs are the parts of one vector, split in C++.

Each output port of a Python LeafSystem that a running Diagram evaluates is
one call from C++ into Python a tick, whatever its arithmetic, and a cache
entry that several outputs share is one more. A system whose outputs all
come from one computation therefore declares a single vector output, its
*bundle*, and :class:`BundledOutputs` wraps it in a Diagram that splits the
bundle into named parts with Drake's (C++) Demultiplexer: the computation
and its outputs cost one call a tick, and its readers see the named ports
they would see on the leaf (the sensors' encoders do the same,
:class:`handwalk.systems.sensors.EncoderReadout`).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer


def bundle_size(layout) -> int:
    """The size of a bundle of ``layout``: ((name, size), ...)."""
    return sum(size for _, size in layout)


def part_slices(layout) -> list[slice]:
    """Where each part of ``layout`` lies in its bundle, in order."""
    ends = np.cumsum([size for _, size in layout])
    return [slice(int(end - size), int(end)) for (_, size), end in zip(layout, ends)]


class BundledOutputs(Diagram):
    """``leaf`` with its inputs exported under their own names and its
    vector output ``bundle_port`` (its only output) split into the output
    ports of ``layout`` ((name, size), ..., in the bundle's order; a part
    named None is for the leaf's own use and gets no port); with
    ``export_bundle``, the bundle itself is an output port too, under its
    own name."""

    def __init__(self, leaf: LeafSystem, bundle_port: str, layout, name: str, export_bundle: bool = False):
        super().__init__()
        bundle = leaf.GetOutputPort(bundle_port)
        if leaf.num_output_ports() != 1:
            raise ValueError(f"{name}: the bundle must be the leaf's only output port")
        if bundle.size() != bundle_size(layout):
            raise ValueError(f"{name}: the layout covers {bundle_size(layout)} entries, the bundle has {bundle.size()}")
        builder = DiagramBuilder()
        builder.AddSystem(leaf)
        split = builder.AddSystem(Demultiplexer([size for _, size in layout]))
        split.set_name(f"{name}_parts")
        builder.Connect(bundle, split.get_input_port(0))
        for i in range(leaf.num_input_ports()):
            port = leaf.get_input_port(i)
            builder.ExportInput(port, port.get_name())
        if export_bundle:
            builder.ExportOutput(bundle, bundle_port)
        for k, (part, _) in enumerate(layout):
            if part is not None:
                builder.ExportOutput(split.get_output_port(k), part)
        builder.BuildInto(self)
        self.set_name(name)
        self._leaf = leaf

    @property
    def leaf(self) -> LeafSystem:
        """The wrapped system."""
        return self._leaf

    def leaf_context(self, root_context):
        """The leaf's Context within ``root_context`` (a root Context: this
        Diagram's own, or one of a Diagram that contains it)."""
        return self._leaf.GetMyContextFromRoot(root_context)
