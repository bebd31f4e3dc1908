"""Sensors: wrist F/T under a known wrench, ZMP of a standing robot, noise.

The robot stands under its implicit PD servos (desired state: the nominal
posture, held constant), on the discrete SAP plant of the scenarios.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from handwalk.model import robot as robot_model
from handwalk.model.plant import add_simulated_robot
from handwalk.systems.sensors import (
    FT_SENSORS,
    GaussianSequence,
    SensorNoise,
    ZmpSensor,
    FootSensorGeometry,
    add_sensors,
    foot_cop,
    measured_zmp,
)

NOISE = SensorNoise(
    encoder_rad=1e-3,
    encoder_rad_s=2e-2,
    imu_orientation_rad=3e-3,
    gyro_rad_s=5e-3,
    force_n=0.5,
    torque_nm=0.05,
)


def _standing(noise: SensorNoise | None = None, seed: int = 0):
    """A standing robot with its sensors; returns (diagram, context, robot,
    sensors), the plant at the nominal posture and the ZMP sensor's footprint
    input fixed to the soles' initial (nominal) footprints."""
    builder = DiagramBuilder()
    robot = add_simulated_robot(builder)
    q_d = robot_model.nominal_joint_angles()
    pd = builder.AddSystem(ConstantVectorSource(np.concatenate([q_d, np.zeros_like(q_d)])))
    builder.Connect(pd.get_output_port(), robot.plant.get_desired_state_input_port(robot.model))
    sensors = add_sensors(builder, robot, noise, seed)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant = robot.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, robot.index.positions(robot_model.nominal_torso_pose(), q_d))
    footprints = []
    for s in "lr":
        X_WF = plant.CalcRelativeTransform(plant_context, plant.world_frame(), plant.GetFrameByName(f"{s}_sole"))
        footprints += [*X_WF.translation()[:2], RollPitchYaw(X_WF.rotation()).yaw_angle()]
    sensors.zmp_foot_input.FixValue(sensors.zmp.GetMyMutableContextFromRoot(context), footprints)
    return diagram, context, robot, sensors


def _stacked_feet(foot_wrenches) -> np.ndarray:
    """The F/T sensors' stacked ``wrenches`` vector with the two given foot
    readings (left, right) and made-up wrist readings (the ZMP ignores them)."""
    stacked = np.arange(6.0 * len(FT_SENSORS))
    for i, (name, _, _) in enumerate(FT_SENSORS):
        if name.endswith("_foot_ft"):
            stacked[6 * i : 6 * i + 6] = foot_wrenches["lr".index(name[0])]
    return stacked


def _read(port, root_context) -> np.ndarray:
    return port.Eval(port.get_system().GetMyContextFromRoot(root_context)).copy()


def _readings(sensors, root_context) -> np.ndarray:
    ports = [
        sensors.joint_positions,
        sensors.joint_velocities,
        sensors.imu_orientation,
        sensors.imu_angular_velocity,
        *sensors.wrist_ft.values(),
        *sensors.foot_ft.values(),
    ]
    return np.concatenate([_read(p, root_context) for p in ports])


# ---------------------------------------------------------------------------
# Pure functions
# ---------------------------------------------------------------------------


def test_foot_cop_recovers_the_point_of_a_contact_force():
    """A force f at p_FQ on the sole (z = 0) produces, about a sensor d above
    Fo, the wrench [p_SQ × f; f]; foot_cop returns p_FQ."""
    rng = np.random.default_rng(1)
    d = 0.03
    for _ in range(100):
        p_FQ = np.array([*rng.uniform(-0.1, 0.1, 2), 0.0])
        f = np.array([*rng.uniform(-50, 50, 2), rng.uniform(20, 500)])
        wrench_S = np.concatenate([np.cross(p_FQ - [0, 0, d], f), f])
        np.testing.assert_allclose(foot_cop(wrench_S, d), p_FQ, atol=1e-12)
    assert np.all(foot_cop(np.zeros(6), d) == 0.0)  # a foot in the air: Fo, no NaN


def test_zmp_is_the_force_weighted_mean_of_coplanar_foot_cops():
    """For massless foot plates and both soles in one horizontal plane (any
    yaw), the measured ZMP is the normal-force-weighted mean of the feet's
    CoPs in world, and the total normal force is their sum."""
    rng = np.random.default_rng(2)
    feet = [FootSensorGeometry(sensor_height=0.03, plate_mass=0.0, p_SPcm=(0.02, 0.0, -0.015))] * 2
    for _ in range(100):
        R, p, readings, cops = [], [], [], []
        for _foot in feet:
            R_WF = RollPitchYaw(0, 0, rng.uniform(-1, 1)).ToRotationMatrix().matrix()
            p_WF = np.array([*rng.uniform(-1, 1, 2), 0.02])
            f = np.array([*rng.uniform(-30, 30, 2), rng.uniform(20, 400)])
            wrench_S = np.concatenate([rng.uniform(-5, 5, 2), [rng.uniform(-1, 1)], f])
            R.append(R_WF), p.append(p_WF), readings.append(wrench_S)
            cops.append((R_WF @ foot_cop(wrench_S, 0.03) + p_WF, f[2]))
        p_WZ, f_total, normals = measured_zmp(readings, R, p, feet)
        expected = sum(c * fz for c, fz in cops) / sum(fz for _, fz in cops)
        np.testing.assert_allclose(p_WZ, expected, atol=1e-12)
        assert f_total == pytest.approx(sum(fz for _, fz in cops))
        assert normals == pytest.approx([fz for _, fz in cops])


def test_a_raised_foot_reads_no_ground_force_whatever_its_tilt():
    """A foot in the air, its sensor carrying only the plate's weight, has no
    ground reaction: normal force 0 for any sole orientation, and the ZMP is
    that of the other foot alone."""
    rng = np.random.default_rng(4)
    foot = FootSensorGeometry.from_spec("l")
    g = 9.81
    for _ in range(20):
        R_WF = RollPitchYaw(*rng.uniform(-0.5, 0.5, 3)).ToRotationMatrix().matrix()
        weight_S = R_WF.T @ [0.0, 0.0, -foot.plate_mass * g]
        hanging = np.concatenate([np.cross(foot.p_SPcm, weight_S), weight_S])
        standing = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 300.0]) + np.concatenate(
            [np.cross(foot.p_SPcm, [0, 0, -foot.plate_mass * g]), [0, 0, -foot.plate_mass * g]])
        p_WZ, f_total, normals = measured_zmp(
            [hanging, standing], [R_WF, np.eye(3)], [[0.1, 0.2, 0.05], [0.3, -0.1, 0.0]], [foot, foot])
        assert abs(normals[0]) < 1e-9 and f_total == pytest.approx(300.0)
        np.testing.assert_allclose(p_WZ, [0.3, -0.1, 0.0], atol=1e-12)


def test_zmp_sensor_reads_footprints_and_poses_alike():
    """The ZMP sensor gives the same outputs from footprints (x, y, yaw) as
    from the equivalent X_WF poses at z = 0, and those of measured_zmp."""
    wrenches = [np.array([0.5, -1.0, 0.1, 2.0, -3.0, 250.0]), np.array([-0.2, 2.0, 0.0, 1.0, 4.0, 300.0])]
    footprints = np.array([0.1, 0.09, 0.2, 0.05, -0.1, -0.3])
    R_WF = [RollPitchYaw(0, 0, footprints[3 * i + 2]).ToRotationMatrix().matrix() for i in range(2)]
    p_WF = [[*footprints[3 * i : 3 * i + 2], 0.0] for i in range(2)]
    poses = np.concatenate([np.concatenate([R.ravel(), p]) for R, p in zip(R_WF, p_WF)])
    out = []
    for mode, feet in (("footprints", footprints), ("poses", poses)):
        zmp = ZmpSensor(mode)
        context = zmp.CreateDefaultContext()
        zmp.GetInputPort("wrenches").FixValue(context, _stacked_feet(wrenches))
        zmp.get_foot_input_port().FixValue(context, feet)
        out.append(np.concatenate([zmp.GetOutputPort(n).Eval(context) for n in
                                   ("p_WZ", "p_WZ_xy", "normal_force", "foot_normal_forces")]))
    np.testing.assert_allclose(out[0], out[1], atol=1e-12)
    assert np.all(np.isfinite(out[0]))
    feet = [FootSensorGeometry.from_spec(s) for s in "lr"]
    p_WZ, f_total, normals = measured_zmp(wrenches, R_WF, p_WF, feet)
    np.testing.assert_allclose(out[0], [*p_WZ, *p_WZ[:2], f_total, *normals], atol=1e-12)


def test_zmp_sensor_ports_agree_with_measured_zmp_for_tilted_soles():
    """With X_WF poses of tilted soles, each output port (each computes on
    its own) is what measured_zmp gives for the same readings, to the bit."""
    rng = np.random.default_rng(6)
    feet = [FootSensorGeometry.from_spec(s) for s in "lr"]
    zmp = ZmpSensor("poses")
    context = zmp.CreateDefaultContext()
    for _ in range(20):
        wrenches = [np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-30, 30, 2), [rng.uniform(50, 400)]])
                    for _ in feet]
        R_WF = [RollPitchYaw(*rng.uniform(-0.3, 0.3, 3)).ToRotationMatrix().matrix() for _ in feet]
        p_WF = [rng.uniform(-0.2, 0.2, 3) for _ in feet]
        zmp.GetInputPort("wrenches").FixValue(context, _stacked_feet(wrenches))
        zmp.get_foot_input_port().FixValue(context, np.concatenate([np.concatenate([R.ravel(), p])
                                                                  for R, p in zip(R_WF, p_WF)]))
        p_WZ, f_total, normals = measured_zmp(wrenches, R_WF, p_WF, feet)
        np.testing.assert_array_equal(zmp.GetOutputPort("p_WZ").Eval(context), p_WZ)
        np.testing.assert_array_equal(zmp.GetOutputPort("p_WZ_xy").Eval(context), p_WZ[:2])
        assert zmp.GetOutputPort("normal_force").Eval(context)[0] == f_total
        np.testing.assert_array_equal(zmp.GetOutputPort("foot_normal_forces").Eval(context), normals)


def test_bad_noise_is_rejected_with_the_field_named():
    """A negative or non-finite standard deviation raises ValueError naming it."""
    with pytest.raises(ValueError, match="gyro_rad_s"):
        SensorNoise(gyro_rad_s=-1.0)
    with pytest.raises(ValueError, match="force_n"):
        SensorNoise(force_n=math.nan)
    with pytest.raises(ValueError, match="seed"):
        GaussianSequence([1.0], seed=-1, stream=0)


# ---------------------------------------------------------------------------
# Sensors on the simulated robot
# ---------------------------------------------------------------------------


def test_encoders_and_imu_read_the_plant_state():
    """Without noise, the encoders read the actuated joints' q and v in
    actuator order, and the IMU reads the quaternion of R_WI and w_WI_I (the
    torso's angular velocity in I) for a tilted, spinning torso."""
    diagram, context, robot, sensors = _standing()
    plant, index = robot.plant, robot.index
    plant_context = plant.GetMyMutableContextFromRoot(context)
    rng = np.random.default_rng(5)
    X_WT = RigidTransform(RollPitchYaw(0.3, -0.2, 1.1), [0.1, -0.2, 0.7])
    q = index.positions(X_WT, robot_model.nominal_joint_angles() + rng.uniform(-0.1, 0.1, 30))
    v = rng.uniform(-1.0, 1.0, plant.num_velocities())
    plant.SetPositions(plant_context, q)
    plant.SetVelocities(plant_context, v)
    np.testing.assert_array_equal(_read(sensors.joint_positions, context), q[index.q_joint])
    np.testing.assert_array_equal(_read(sensors.joint_velocities, context), v[index.v_joint])
    X_WI = plant.CalcRelativeTransform(plant_context, plant.world_frame(), plant.GetFrameByName("imu"))
    q_WI = _read(sensors.imu_orientation, context)
    np.testing.assert_allclose(q_WI * np.sign(q_WI[0]), X_WI.rotation().ToQuaternion().wxyz(), atol=1e-12)
    w_WT_W = plant.EvalBodySpatialVelocityInWorld(plant_context, plant.GetBodyByName("torso")).rotational()
    np.testing.assert_allclose(
        _read(sensors.imu_angular_velocity, context), X_WI.rotation().inverse() @ w_WT_W, atol=1e-12
    )


def test_wrist_sensor_reads_a_known_hand_wrench_within_one_percent():
    """Robot standing under implicit PD. After taring (the reading without the
    external wrench), a wrench applied at the right hand's TCP with
    ExternallyAppliedSpatialForce reads, in the wrist sensor frame S, as that
    wrench shifted to So: f_S = R_SW f_W, τ_S = R_SW (τ_W + p_SQ_W × f_W),
    each within 1 % of its magnitude."""
    diagram, context, robot, sensors = _standing()
    plant = robot.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    simulator = Simulator(diagram, context)
    push = plant.get_applied_spatial_force_input_port()
    push.FixValue(plant_context, [])
    simulator.AdvanceTo(0.5)
    tare = _read(sensors.wrist_ft["r"], context)

    hand = plant.GetBodyByName("r_hand")
    tcp = plant.GetFrameByName("r_hand_tcp")
    f_W, tau_W = np.array([12.0, -6.0, 15.0]), np.array([0.4, 0.3, -0.5])
    force = ExternallyAppliedSpatialForce()
    force.body_index = hand.index()
    force.p_BoBq_B = tcp.GetFixedPoseInBodyFrame().translation()
    force.F_Bq_W = SpatialForce(tau_W, f_W)
    push.FixValue(plant_context, [force])
    simulator.AdvanceTo(1.0)
    reading = _read(sensors.wrist_ft["r"], context) - tare

    X_WS = plant.CalcRelativeTransform(plant_context, plant.world_frame(), plant.GetFrameByName("r_wrist_ft_site"))
    p_WQ = plant.CalcPointsPositions(plant_context, tcp, np.zeros(3), plant.world_frame()).ravel()
    R_SW = X_WS.rotation().inverse().matrix()
    expected_f = R_SW @ f_W
    expected_tau = R_SW @ (tau_W + np.cross(p_WQ - X_WS.translation(), f_W))
    assert np.linalg.norm(reading[3:] - expected_f) <= 0.01 * np.linalg.norm(f_W)
    assert np.linalg.norm(reading[:3] - expected_tau) <= 0.01 * np.linalg.norm(expected_tau)


def test_standing_zmp_is_the_com_ground_projection():
    """Standing still (CoM speed under 1 mm/s), the ZMP measured from the two
    foot F/T sensors (with the nominal footprints) is within 2 mm of the
    ground projection of the plant's CoM, and the total foot normal force is
    m g within 0.5 %, shared equally by the symmetric feet."""
    diagram, context, robot, sensors = _standing()
    plant = robot.plant
    plant_context = plant.GetMyContextFromRoot(context)
    Simulator(diagram, context).AdvanceTo(1.5)
    assert np.linalg.norm(plant.CalcCenterOfMassTranslationalVelocityInWorld(plant_context)) < 1e-3
    p_WZ = _read(sensors.p_WZ, context)
    p_WCcm = plant.CalcCenterOfMassPositionInWorld(plant_context)
    assert np.linalg.norm(p_WZ[:2] - p_WCcm[:2]) < 2e-3
    np.testing.assert_array_equal(_read(sensors.measured_zmp, context), p_WZ[:2])
    mg = plant.CalcTotalMass(plant_context) * 9.81
    assert _read(sensors.normal_force, context)[0] == pytest.approx(mg, rel=5e-3)
    f_feet = _read(sensors.foot_normal_forces, context)
    assert f_feet == pytest.approx([mg / 2, mg / 2], rel=5e-3)
    # The raw ankle sensor reads +z: the weight above it.
    assert _read(sensors.foot_ft["l"], context)[5] > 0.4 * mg
    # The single-sensor ports are slices of the stacked one, in FT_SENSORS order.
    single = {**{f"{s}_wrist_ft": p for s, p in sensors.wrist_ft.items()},
              **{f"{s}_foot_ft": p for s, p in sensors.foot_ft.items()}}
    np.testing.assert_array_equal(
        _read(sensors.force_torque.GetOutputPort("wrenches"), context),
        np.concatenate([_read(single[name], context) for name, _, _ in FT_SENSORS]),
    )


def test_noise_is_seeded_reproducible_and_has_the_configured_std():
    """Readings are a pure function of (seed, tick): two Diagrams built with
    the same seed read identically, in a short simulation too; another seed
    differs; and over 1000 ticks the reading minus the noise-free reading has
    the configured standard deviation per channel group (within 6 %)."""
    built = {name: _standing(noise, seed) for name, noise, seed in
             (("a", NOISE, 7), ("b", NOISE, 7), ("c", NOISE, 8), ("clean", None, 7))}
    ticks = 1000
    samples = {name: [] for name in built}
    for name, (_, context, _, sensors) in built.items():
        for k in range(ticks):
            context.SetTime(k * sensors.period)
            samples[name].append(_readings(sensors, context))
    a, b, c, clean = (np.array(samples[n]) for n in ("a", "b", "c", "clean"))
    np.testing.assert_array_equal(a, b)
    assert np.all(a[:, :60] != c[:, :60])

    e = a - clean
    groups = {
        "encoder_rad": e[:, 0:30],
        "encoder_rad_s": e[:, 30:60],
        "gyro_rad_s": e[:, 64:67],
        "torque_nm": np.concatenate([e[:, 67 + 6 * i : 70 + 6 * i] for i in range(4)], axis=1),
        "force_n": np.concatenate([e[:, 70 + 6 * i : 73 + 6 * i] for i in range(4)], axis=1),
    }
    for field, values in groups.items():
        assert values.mean() == pytest.approx(0.0, abs=0.1 * getattr(NOISE, field))
        assert values.std() == pytest.approx(getattr(NOISE, field), rel=0.06), field
    # Orientation: q_noisy = q ⊗ q(δ), so δ ≈ 2·vec(q⁻¹ ⊗ q_noisy), and q stays unit.
    q, q_noisy = clean[:, 60:64], a[:, 60:64]
    np.testing.assert_allclose(np.linalg.norm(q_noisy, axis=1), 1.0, atol=1e-12)
    w, v = q[:, :1], -q[:, 1:]
    delta = 2 * (w * q_noisy[:, 1:] + q_noisy[:, :1] * v + np.cross(v, q_noisy[:, 1:]))
    assert delta.std() == pytest.approx(NOISE.imu_orientation_rad, rel=0.06)

    # The same seed in a short simulation: identical readings at the end.
    finals = []
    for name in ("a", "b"):
        diagram, context, _, sensors = built[name]
        context.SetTime(0.0)
        Simulator(diagram, context).AdvanceTo(0.05)
        finals.append(_readings(sensors, context))
    np.testing.assert_array_equal(finals[0], finals[1])
