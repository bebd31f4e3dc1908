"""The one way handwalk compiles a numeric kernel.

Every kernel is a plain Python function decorated with :data:`kernel`:
numba's ``njit`` in nopython mode, with ``cache=True`` so that the machine
code is compiled once per machine and Python version and then loaded from
disk, and ``nogil=True`` so that a sweep's threads run kernels side by side.
Floating point stays IEEE (no ``fastmath``): a compiled kernel computes what
its source says, operation by operation.

The cache. numba writes it beside each module, in ``__pycache__``; where
that is not writable (a system-wide install), in the user's cache folder
(``~/.cache/numba`` or ``$NUMBA_CACHE_DIR``). ``python -m handwalk.util.jit``
compiles every kernel ahead of time, which a fresh clone's first run would
otherwise do on first use; :func:`compile_all` reports how long it took.
"""

from __future__ import annotations

import functools
import importlib
import os
import time

# numba colours its error messages through colorama, which then writes a
# terminal reset at exit: output that handwalk's --quiet must not have.
os.environ.setdefault("NUMBA_DISABLE_ERROR_MESSAGE_HIGHLIGHTING", "1")

import numba  # noqa: E402

#: The decorator of every compiled kernel.
kernel = functools.partial(numba.njit, cache=True, nogil=True)

#: The modules that define kernels, compiled by :func:`compile_all`.
KERNEL_MODULES = (
    "handwalk.kinematics.rotations",
    "handwalk.kinematics.chain",
    "handwalk.kinematics.arm_ik",
    "handwalk.kinematics.leg_ik",
    "handwalk.kinematics.ground",
    "handwalk.walking.balance",
    "handwalk.kinematics.attitude",
    "handwalk.kinematics.dead_reckoning",
    "handwalk.walking.filters",
    "handwalk.walking.tridiagonal",
    "handwalk.walking.zmp",
)


def compile_all() -> float:
    """Compile (or load from the cache) every kernel by calling each
    module's ``warm_up()``; returns the wall time it took (s)."""
    start = time.perf_counter()
    for name in KERNEL_MODULES:
        importlib.import_module(name).warm_up()
    return time.perf_counter() - start


if __name__ == "__main__":
    print(f"handwalk kernels ready in {compile_all():.1f} s")
