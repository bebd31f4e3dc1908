"""A wall-clock histogram of a periodic update, kept in Drake state.

Storing every tick's duration would make the state grow without bound; a
fixed set of log-spaced bins (about 2.3 % wide, from 1 µs to 100 ms) gives the
median and the 99th percentile to that resolution with constant cost.
"""

from __future__ import annotations

import math

import numpy as np

BIN_EDGES_US = np.geomspace(1.0, 1e5, 501)
NUM_BINS = len(BIN_EDGES_US) + 1  # plus an overflow bin
_LOG_LO = math.log(BIN_EDGES_US[0])
_LOG_STEP = math.log(BIN_EDGES_US[1] / BIN_EDGES_US[0])


def bin_of(duration_us: float) -> int:
    """Histogram bin of a duration in microseconds."""
    if duration_us <= BIN_EDGES_US[0]:
        return 0
    k = int((math.log(duration_us) - _LOG_LO) / _LOG_STEP) + 1  # math: a tick pays for this
    return min(k, NUM_BINS - 1)


def percentile_us(counts: np.ndarray, q: float) -> float:
    """The q-th percentile (0–100) of the histogrammed durations (µs), at the
    geometric centre of its bin; NaN for an empty histogram."""
    total = counts.sum()
    if total == 0:
        return float("nan")
    k = int(np.searchsorted(np.cumsum(counts), q / 100.0 * total, side="left"))
    if k == 0:
        return float(BIN_EDGES_US[0])
    if k >= len(BIN_EDGES_US):
        return float(BIN_EDGES_US[-1])
    return float(np.sqrt(BIN_EDGES_US[k - 1] * BIN_EDGES_US[k]))
