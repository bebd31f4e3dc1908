"""The one way handwalk compiles a numeric kernel.

Every kernel is a plain Python function decorated with :data:`kernel`:
numba's ``njit`` in nopython mode, with ``cache=True`` so that the machine
code is compiled once per machine and Python version and then loaded from
disk, and ``nogil=True`` so that a sweep's threads run kernels side by side.
Floating point stays IEEE (no ``fastmath``): a compiled kernel computes what
its source says, operation by operation.

The cache. numba checks a cached kernel against its own source file only,
not against the kernels it calls in other modules nor the module globals it
bakes into its machine code (:data:`handwalk.constants.GRAVITY`, say): an
edit elsewhere would leave stale machine code in every cached kernel. So the
cache lives in a folder named by a digest of every handwalk source file,
``~/.cache/handwalk/kernels-<digest>`` (``$XDG_CACHE_HOME`` is honoured,
``$NUMBA_CACHE_DIR`` overrides it all): any change to the source compiles
the kernels afresh, once. ``python -m handwalk.util.jit`` compiles every
kernel ahead of time, which a fresh install's first run would otherwise do
on first use; :func:`compile_all` reports how long it took and marks the
folder complete.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import math
import os
import time
from pathlib import Path

# numba colours its error messages through colorama, which then writes a
# terminal reset at exit: output that handwalk's --quiet must not have.
os.environ.setdefault("NUMBA_DISABLE_ERROR_MESSAGE_HIGHLIGHTING", "1")

import numba  # noqa: E402
import numpy as np  # noqa: E402

def kernel_sources_digest() -> str:
    """A digest of every handwalk source file and of the numba version."""
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256(numba.__version__.encode())
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def kernel_cache_dir() -> Path:
    """Where the compiled kernels are cached (see the module docstring)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "handwalk" / f"kernels-{kernel_sources_digest()}"


#: This install's kernel cache, named once per process.
CACHE_DIR = kernel_cache_dir()
numba.config.CACHE_DIR = str(CACHE_DIR)
#: The file :func:`compile_all` leaves in :data:`CACHE_DIR` once every kernel is in it.
COMPLETE_MARK = "complete"

#: The decorator of every compiled kernel.
kernel = functools.partial(numba.njit, cache=True, nogil=True)

@kernel
def all_finite(a):
    """Whether every entry of the array ``a`` is finite."""
    for x in a.flat:
        if not math.isfinite(x):
            return False
    return True


#: The modules that define kernels, compiled by :func:`compile_all`.
KERNEL_MODULES = (
    "handwalk.util.jit",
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
    "handwalk.walking.foot_zmp",
    "handwalk.systems.sensors",
    "handwalk.systems.compensator",
    "handwalk.systems.estimator",
)


def c_array(values, dtype=float) -> np.ndarray:
    """``values`` as a C-contiguous, writable array of ``dtype`` (copied only
    if need be): a kernel is compiled once per argument type, and numba's
    array types tell contiguity and read-only apart."""
    a = np.ascontiguousarray(values, dtype=dtype)
    return a if a.flags.writeable else a.copy()


def floats(values) -> tuple[float, ...]:
    """``values`` as a tuple of Python floats: the argument type of the
    kernels on float tuples (quaternions, poses), compiled once for it."""
    return tuple(map(float, values))


def kernels_cached() -> bool:
    """Whether this install's kernels have all been compiled: a compile cut
    short leaves no mark, so the next one says it compiles."""
    return (CACHE_DIR / COMPLETE_MARK).exists()


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    all_finite(np.zeros(1))


def compile_all() -> float:
    """Compile (or load from the cache) every kernel by calling each
    module's ``warm_up()``; returns the wall time it took (s)."""
    start = time.perf_counter()
    for name in KERNEL_MODULES:
        importlib.import_module(name).warm_up()
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    (CACHE_DIR / COMPLETE_MARK).touch()
    return time.perf_counter() - start


if __name__ == "__main__":
    print(f"handwalk kernels ready in {compile_all():.1f} s ({CACHE_DIR})")
