"""``handwalk bench --only sweep``: what a sweep on Dask workers gains.

The same short runs (``stand`` for 1 s, the right hand's circle moved to
``RUNS`` points), in turns: one by one in this process, then as a sweep
(:func:`handwalk.sweep.run_sweep`, result files and report included) on a
LocalCluster of ``workers`` processes that is already up. The speed-up is
the ratio of the two wall times, median over the repeats; starting the
cluster is timed apart. Both sides are warmed first (a short run in this
process and on every worker), so that neither pays the first run's imports.
"""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np

#: Variants per sweep and their simulated time (s).
RUNS = 6
RUN_DURATION_S = 1.0


def bench_spec(runs: int = RUNS, duration_s: float = RUN_DURATION_S):
    from handwalk.sweep import parse_sweep

    return parse_sweep({
        "name": "bench_sweep", "base": "stand",
        "set": {"duration_s": duration_s, "settle_s": min(0.5, 0.5 * duration_s)},
        "axes": {"hand_command.offset_m.0": [round(0.005 * k, 4) for k in range(runs)]},
    }, source="bench_sweep")


def sweep_bench(repeats: int = 3, workers: int = 2, runs: int = RUNS, duration_s: float = RUN_DURATION_S) -> dict:
    """Wall times of ``runs`` variants one by one and as a sweep on
    ``workers`` workers, ``repeats`` times in turns; the speed-up is their
    ratio (median over repeats)."""
    import dataclasses

    from handwalk.sweep import dask_client, expand, run_sweep, run_variant

    spec = bench_spec(runs, duration_s)
    variants = expand(spec)
    warm = dataclasses.replace(variants[0].scenario, duration_s=0.05, settle_s=0.0)
    t0 = time.perf_counter()
    with dask_client(workers, None) as (client, cluster):
        cluster_start_s = time.perf_counter() - t0
        client.run(run_variant, warm)  # on every worker
        run_variant(warm)
        one_by_one, on_workers, loads = [], [], []
        for _ in range(repeats):
            loads.append(round(os.getloadavg()[0], 2))
            t0 = time.perf_counter()
            for v in variants:
                run_variant(v.scenario)
            one_by_one.append(time.perf_counter() - t0)
            with tempfile.TemporaryDirectory(prefix="handwalk-bench-sweep-") as out:
                t0 = time.perf_counter()
                outcome = run_sweep(spec, out, scheduler=cluster.scheduler_address, progress=False)
                on_workers.append(time.perf_counter() - t0)
            failed = [r["error"] for r in outcome.records.values() if r["status"] != "ok"]
            if failed:
                raise RuntimeError(f"a bench sweep run failed: {failed[0]}")
    ratios = [a / b for a, b in zip(one_by_one, on_workers)]
    return {
        "workers": workers,
        "runs": runs,
        "run": f"stand for {duration_s:g} s, no recording",
        "repeats": repeats,
        "one_by_one_s": [round(t, 2) for t in one_by_one],
        "sweep_s": [round(t, 2) for t in on_workers],
        "speedup": round(float(np.median(ratios)), 3),
        "speedups": [round(r, 3) for r in ratios],
        "cluster_start_s": round(cluster_start_s, 2),
        "cpus": os.cpu_count(),
        "load_average_1min": loads,
    }
