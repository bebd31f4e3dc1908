"""Values that copy as themselves.

Drake clones every abstract state and input value (through ``copy.deepcopy``
for Python objects) on every event that touches it. An object that is never
changed after construction can be shared instead of copied: deriving from
:class:`CopiesAsItself` makes both copies return the object itself, which is
safe exactly because nothing mutates it.
"""

from __future__ import annotations


class CopiesAsItself:
    """Mixin for immutable values: ``copy.copy`` and ``copy.deepcopy`` return
    the object itself."""

    __slots__ = ()

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self
