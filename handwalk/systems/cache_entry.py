"""Cache entries that hold a Python value, declared in one place.

A LeafSystem whose outputs and update all read one computation (the measured
ZMP's reading, the hand command filter's step) computes it once per change of
its inputs in a cache entry. They are declared through
:func:`declare_python_cache_entry`, called through this module
(``cache_entry.declare_python_cache_entry``), so that the overhead bench's
:func:`~handwalk.bench_overhead.timed_callbacks` times and counts the calc as
it does every declared port and event.
"""

from __future__ import annotations

from pydrake.common.value import Value
from pydrake.systems.framework import ValueProducer


def declare_python_cache_entry(system, description: str, calc, prerequisites: set):
    """A cache entry of ``system`` that holds a Python object (None until
    computed): ``calc(context, value)`` sets it with ``value.set_value``,
    again whenever a ticket in ``prerequisites`` changes. Returns the
    CacheEntry: ``Eval(context)`` gives the object, ``ticket()`` the
    dependency for the outputs that read it."""
    return system.DeclareCacheEntry(
        description,
        ValueProducer(allocate=lambda: Value[object](None), calc=calc),
        prerequisites_of_calc=prerequisites,
    )
