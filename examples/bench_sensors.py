"""Per-step cost of the sensors on a standing robot (plant alone vs. plant
with sensors), interleaved so that machine noise hits every variant alike.

    python examples/bench_sensors.py [--reps 40] [--window 0.1]

Variants: the plant alone; sensors wired but unread; every sensor port read
every tick (each port feeds a C++ ZeroOrderHold, as a 1 kHz controller would
read it); the same with noise on. Each variant runs its own standing
simulation; each repetition advances every variant by one window, in a
shuffled order, and the report gives the median wall time per 1 ms step, the
median paired difference to the plant alone, and the real-time factor.

Then, for each group of ports, the median time to read it right after a plant
step (what a 1 kHz controller pays), in a simulation that reads nothing else.
"""

from __future__ import annotations

import argparse
import random
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, ZeroOrderHold

from handwalk.model import robot as robot_model
from handwalk.model.plant import add_simulated_robot
from handwalk.systems.sensors import SensorNoise, add_sensors

NOISE = SensorNoise(encoder_rad=1e-3, encoder_rad_s=1e-2, imu_orientation_rad=2e-3, gyro_rad_s=5e-3,
                    force_n=0.5, torque_nm=0.05)


def _simulator(sensors: str, keep: dict | None = None) -> Simulator:
    builder = DiagramBuilder()
    robot = add_simulated_robot(builder)
    q_d = robot_model.nominal_joint_angles()
    pd = builder.AddSystem(ConstantVectorSource(np.concatenate([q_d, np.zeros_like(q_d)])))
    builder.Connect(pd.get_output_port(), robot.plant.get_desired_state_input_port(robot.model))
    if sensors != "none":
        s = add_sensors(builder, robot, NOISE if sensors == "read, noisy" else None, seed=1)
        feet = builder.AddSystem(ConstantVectorSource([0.02, 0.09, 0.0, 0.02, -0.09, 0.0]))
        builder.Connect(feet.get_output_port(), s.zmp_foot_input)
        if keep is not None:
            keep["sensors"] = s
        if sensors not in ("wired", "unread"):
            ports = [s.joint_positions, s.joint_velocities, s.imu_orientation, s.imu_angular_velocity,
                     *s.wrist_ft.values(), s.p_WZ, s.normal_force, s.foot_normal_forces]
            for port in ports:
                hold = builder.AddSystem(ZeroOrderHold(1e-3, port.size()))
                builder.Connect(port, hold.get_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant = robot.plant
    plant.SetPositions(
        plant.GetMyMutableContextFromRoot(context),
        robot.index.positions(robot_model.nominal_torso_pose(), q_d),
    )
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    simulator.AdvanceTo(0.3)  # past the touchdown transient
    return simulator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=40)
    parser.add_argument("--window", type=float, default=0.1, help="simulated seconds per repetition")
    args = parser.parse_args()
    variants = ["none", "wired", "read", "read, noisy"]
    sims = {v: _simulator(v) for v in variants}
    us = {v: [] for v in variants}
    for _ in range(args.reps):
        order = variants[:]
        random.shuffle(order)
        for v in order:
            sim = sims[v]
            t = sim.get_context().get_time()
            start = time.perf_counter()
            sim.AdvanceTo(t + args.window)
            us[v].append((time.perf_counter() - start) / args.window * 1e3)  # µs per 1 ms step
    base = np.array(us["none"])
    print(f"{'sensors':12s} {'us/step':>8s} {'+us (paired median, IQR)':>28s} {'RTF':>6s}")
    for v in variants:
        x = np.array(us[v])
        d = x - base
        q1, q3 = np.percentile(d, [25, 75])
        print(f"{v:12s} {np.median(x):8.1f} {np.median(d):10.1f} [{q1:6.1f}, {q3:6.1f}] {1e3 / np.median(x):6.2f}")

    print("\nread right after a plant step   us (median of 500 steps)")
    keep = {}
    sim = _simulator("unread", keep)
    s = keep["sensors"]
    groups = {
        "encoders q, v": [s.joint_positions, s.joint_velocities],
        "IMU orientation, gyro": [s.imu_orientation, s.imu_angular_velocity],
        "wrist F/T (both)": list(s.wrist_ft.values()),
        "ZMP xy + foot normal forces": [s.measured_zmp, s.foot_normal_forces],
    }
    root = sim.get_context()
    for name, ports in groups.items():
        contexts = [p.get_system().GetMyContextFromRoot(root) for p in ports]
        cost = []
        for _ in range(500):
            sim.AdvanceTo(root.get_time() + 1e-3)
            start = time.perf_counter()
            for port, context in zip(ports, contexts):
                port.Eval(context)
            cost.append((time.perf_counter() - start) * 1e6)
        print(f"  {name:30s} {np.median(cost):6.1f}")


if __name__ == "__main__":
    main()
