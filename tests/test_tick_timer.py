"""The tick-duration histogram gives percentiles to its bin resolution."""

import numpy as np

from handwalk.systems import tick_timer


def test_percentiles_match_numpy_within_one_bin():
    rng = np.random.default_rng(7)
    durations = rng.lognormal(mean=np.log(120.0), sigma=0.4, size=20000)
    counts = np.zeros(tick_timer.NUM_BINS)
    for d in durations:
        counts[tick_timer.bin_of(d)] += 1
    width = tick_timer.BIN_EDGES_US[1] / tick_timer.BIN_EDGES_US[0]  # ratio of one bin
    for q in (50.0, 99.0):
        exact = np.percentile(durations, q)
        assert exact / width <= tick_timer.percentile_us(counts, q) <= exact * width


def test_empty_histogram_has_no_percentile():
    assert np.isnan(tick_timer.percentile_us(np.zeros(tick_timer.NUM_BINS), 50.0))
