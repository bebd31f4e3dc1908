"""``handwalk bench``: the benchmarks behind the performance figures.

Two parts, each written into one ``bench.json``:

- ``pattern``: the pattern methods compared on one footstep plan
  (:func:`handwalk.walking.bench.run_pattern_bench`);
- ``timing``: per-call costs of the 1 kHz kinematics, and the real-time
  factor and compensator tick cost of full scenario runs on this machine.

Speed lives here, never in the tests.
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

import numpy as np

from handwalk.util.atomic import write_json

TIMING_SCENARIOS = ("stand", "fixed_hand")


def _median_us(fn, repeats: int = 2000) -> dict:
    fn()  # warm caches
    samples = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples[i] = time.perf_counter() - t0
    return {
        "median_us": round(float(np.median(samples)) * 1e6, 2),
        "p99_us": round(float(np.percentile(samples, 99)) * 1e6, 2),
    }


def kinematics_timing() -> dict:
    """Cost of one leg IK and one warm-started arm IK, the work of a tick."""
    from handwalk.kinematics.arm_ik import solve_arm_ik
    from handwalk.kinematics.chain import arm_chain, leg_chain
    from handwalk.kinematics.leg_ik import solve_leg_ik
    from handwalk.model import robot

    q = robot.nominal_joint_angles()
    R_TF, p_TF = leg_chain("r").forward(q[robot.LEG["r"]])
    q_arm = q[robot.ARM["r"]]
    R_TH, p_TH = arm_chain("r").forward(q_arm)
    p_target = p_TH + np.array([0.0, 0.001, 0.0])  # a 1 mm step, as per tick
    return {
        "leg_ik": _median_us(lambda: solve_leg_ik("r", R_TF, p_TF)),
        "arm_ik_tick": _median_us(lambda: solve_arm_ik("r", R_TH, p_target, q_arm)),
    }


def scenario_timing(names=TIMING_SCENARIOS) -> dict:
    from handwalk.model.robot import diagrams_dir
    from handwalk.scenarios.run import run_scenario
    from handwalk.scenarios.schema import load_scenario

    out = {}
    for name in names:
        path = diagrams_dir() / f"{name}.yaml"
        if not path.is_file():
            continue
        m = run_scenario(load_scenario(path), out_dir=None, record=False).metrics
        out[name] = {
            key: m[key]
            for key in (
                "sim_time_s", "wall_time_s", "realtime_factor", "fell",
                "compensator_tick_us", "pattern_generation_ms", "hand_error_mm",
            )
            if key in m
        }
    return out


def run_bench(out_dir: Path, only: str | None = None) -> dict:
    """Runs the benchmarks (all, or ``only`` one part) and writes bench.json."""
    result: dict = {
        "machine": {"python": platform.python_version(), "processor": platform.machine()},
    }
    if only in (None, "pattern"):
        from handwalk.walking.bench import run_pattern_bench

        result.update(run_pattern_bench(out_dir))
    if only in (None, "timing"):
        result["timing"] = {"kinematics": kinematics_timing(), "scenarios": scenario_timing()}
    write_json(Path(out_dir) / "bench.json", result)
    return result
