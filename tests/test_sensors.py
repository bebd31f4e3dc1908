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
    accelerometer_m_s2=0.1,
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
        sensors.imu_linear_acceleration,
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


def _reading_of_point_forces(foot, R_WF, p_WF, points_F, forces_W):
    """By hand: what a foot sensor reads when the ground pushes its sole
    with ``forces_W`` (world, N) at ``points_F`` (sole frame, m) and the
    plate below the sensor hangs from it: [τ; f] about So, in S, of the
    wrench the plate exerts on the sensor (S parallel to F, So
    ``sensor_height`` above Fo)."""
    p_WSo = p_WF + R_WF @ [0.0, 0.0, foot.sensor_height]
    p_Wcm = p_WSo + R_WF @ np.asarray(foot.p_SPcm)
    weight = np.array([0.0, 0.0, -foot.plate_mass * 9.81])
    f_W = np.sum(forces_W, axis=0) + weight
    tau_W = sum(np.cross(p_WF + R_WF @ p - p_WSo, f) for p, f in zip(points_F, forces_W))
    tau_W = tau_W + np.cross(p_Wcm - p_WSo, weight)
    return np.concatenate([R_WF.T @ tau_W, R_WF.T @ f_W])


def _zmp_by_hand(points_W, forces_W, height):
    """The point on the plane z = ``height`` about which the point forces
    have no horizontal moment."""
    F = np.sum(forces_W, axis=0)
    M = sum(np.cross(p, f) for p, f in zip(points_W, forces_W))
    return np.array([(height * F[0] - M[1]) / F[2], (M[0] + height * F[1]) / F[2], height])


@pytest.mark.parametrize("tilted", [False, True])
def test_zmp_sensor_reads_the_zmp_of_point_forces_on_two_feet_at_different_heights(tilted):
    """The left sole 4 cm above the right (a stair), both level or both
    tilted 3° (a slope), random yaws; the ground pushes each with forces at
    four random points of its sole (normal loads and some friction). From
    the readings computed by hand (the plates' weight included), the ZMP
    sensor's p_WZ is the point of the plane z = h (h the soles' height
    weighted by their normal forces) where the ground forces' horizontal
    moment vanishes, computed from the point forces; p_WZ_xy is its x, y;
    the normal forces are the loads' components along each sole normal and
    their world-z sum. With only vertical loads on level soles, p_WZ_xy is
    the load-weighted mean of the contact points, whatever the heights."""
    rng = np.random.default_rng(6 + tilted)
    feet = [FootSensorGeometry.from_spec(s) for s in "lr"]
    zmp = ZmpSensor("poses")
    context = zmp.CreateDefaultContext()
    for trial in range(20):
        vertical = trial < 5 and not tilted
        poses, readings, points_all, forces_all, normals, heights = [], [], [], [], [], []
        for k, foot in enumerate(feet):
            tilt = np.radians([3.0, -3.0]) * (1 if k == 0 else -1) if tilted else np.zeros(2)
            R_WF = RollPitchYaw(tilt[0], tilt[1], rng.uniform(-0.5, 0.5)).ToRotationMatrix().matrix()
            p_WF = np.array([*rng.uniform(-0.2, 0.2, 2), 0.04 if k == 0 else 0.0])
            points = [np.array([*rng.uniform(-0.1, 0.1, 2), 0.0]) for _ in range(4)]
            loads = []
            for _ in points:
                normal = rng.uniform(20.0, 150.0)
                friction = np.zeros(2) if vertical else rng.uniform(-0.2, 0.2, 2) * normal
                loads.append(R_WF @ np.array([*friction, normal]))
            readings.append(_reading_of_point_forces(foot, R_WF, p_WF, points, loads))
            poses.append(np.concatenate([R_WF.ravel(), p_WF]))
            points_all += [p_WF + R_WF @ p for p in points]
            forces_all += loads
            normals.append(sum((R_WF.T @ f)[2] for f in loads))
            heights.append((p_WF[2], sum(f[2] for f in loads)))
        h = sum(z * w for z, w in heights) / sum(w for _, w in heights)
        expected = _zmp_by_hand(points_all, forces_all, h)
        zmp.GetInputPort("wrenches").FixValue(context, _stacked_feet(readings))
        zmp.get_foot_input_port().FixValue(context, np.concatenate(poses))
        np.testing.assert_allclose(zmp.GetOutputPort("p_WZ").Eval(context), expected, atol=1e-10)
        np.testing.assert_allclose(zmp.GetOutputPort("p_WZ_xy").Eval(context), expected[:2], atol=1e-10)
        np.testing.assert_allclose(zmp.GetOutputPort("foot_normal_forces").Eval(context), normals, rtol=1e-10)
        total_z = sum(f[2] for f in forces_all)
        assert zmp.GetOutputPort("normal_force").Eval(context)[0] == pytest.approx(total_z, rel=1e-10)
        if vertical:
            weights = np.array([f[2] for f in forces_all])
            centroid = (np.array(points_all)[:, :2] * weights[:, None]).sum(axis=0) / weights.sum()
            np.testing.assert_allclose(expected[:2], centroid, atol=1e-12)


def test_zmp_sensor_reads_footprints_as_level_poses():
    """Footprints (x, y, yaw) are level sole poses at z = 0: the sensor
    gives the same outputs for both inputs."""
    wrenches = [np.array([0.5, -1.0, 0.1, 2.0, -3.0, 250.0]), np.array([-0.2, 2.0, 0.0, 1.0, 4.0, 300.0])]
    footprints = np.array([0.1, 0.09, 0.2, 0.05, -0.1, -0.3])
    R_WF = [RollPitchYaw(0, 0, footprints[3 * i + 2]).ToRotationMatrix().matrix() for i in range(2)]
    poses = np.concatenate([np.concatenate([R.ravel(), [*footprints[3 * i : 3 * i + 2], 0.0]])
                            for i, R in enumerate(R_WF)])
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
    # Before the plant's first step its sampled accelerations are zero: the
    # accelerometer reads gravity's reaction, R_IW (0, 0, g), whatever the spin
    # (the IMU sits at the torso's origin: no centripetal term).
    np.testing.assert_allclose(
        _read(sensors.imu_linear_acceleration, context), X_WI.rotation().inverse() @ [0.0, 0.0, 9.81], atol=1e-12
    )


def test_accelerometer_reads_the_specific_force_of_a_falling_and_a_resting_robot():
    """A robot dropped from 2 m falls freely for 0.1 s: its torso reads no
    specific force but that of its servos' internal forces (the links hold
    their posture: under 0.05 m/s²); resting on the ground it reads
    gravity's reaction, R_IW (0, 0, 9.81), within the same (the servos'
    settling)."""
    diagram, context, robot, sensors = _standing()
    plant = robot.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    X = robot_model.nominal_torso_pose()
    lifted = RigidTransform(X.rotation(), X.translation() + [0.0, 0.0, 2.0])
    plant.SetPositions(plant_context, robot.index.positions(lifted, robot_model.nominal_joint_angles()))
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.1)
    assert np.linalg.norm(_read(sensors.imu_linear_acceleration, context)) < 0.05
    diagram, context, robot, sensors = _standing()
    Simulator(diagram, context).AdvanceTo(0.3)
    X_WI = robot.plant.CalcRelativeTransform(robot.plant.GetMyContextFromRoot(context), robot.plant.world_frame(),
                                             robot.plant.GetFrameByName("imu"))
    np.testing.assert_allclose(_read(sensors.imu_linear_acceleration, context),
                               X_WI.rotation().inverse() @ [0.0, 0.0, 9.81], atol=0.05)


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
        "accelerometer_m_s2": e[:, 91:94],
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


def test_encoders_quantize_to_their_counts_and_the_grippers_are_not_quantized():
    """With 2^12 counts per turn (a coarse step, to see it) and 0.2 mrad of
    white noise, every revolute joint reads a whole number of counts, within
    half a count plus 5 σ of the true angle; the prismatic grippers read
    their true opening plus noise, unquantized."""
    from handwalk.model import spec

    noise = SensorNoise(encoder_rad=2e-4, encoder_counts_per_rev=2**12)
    step = 2 * math.pi / 2**12
    assert noise.encoder_step_rad == pytest.approx(step)
    _, context, robot, sensors = _standing(noise, seed=3)
    _, clean_context, _, clean = _standing(None, seed=3)
    revolute = np.array([spec.JOINT_BY_NAME[n].kind == "revolute" for n in spec.ACTUATED_JOINTS])
    assert revolute.sum() == 28
    for k in range(20):
        context.SetTime(k * sensors.period)
        q = _read(sensors.joint_positions, context)
        q_true = _read(clean.joint_positions, clean_context)
        counts = q[revolute] / step
        np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
        assert np.all(np.abs(q - q_true)[revolute] <= step / 2 + 5 * 2e-4)
        grip = q[~revolute] / step
        assert np.all(np.abs(grip - np.round(grip)) > 1e-6) and np.all(np.abs(q - q_true)[~revolute] < 5 * 2e-4)


ENCODER_CASES = [
    None,
    SensorNoise(encoder_rad=2e-4, encoder_rad_s=1e-2),
    SensorNoise(encoder_counts_per_rev=2**12),
    SensorNoise(encoder_rad=2e-4, encoder_counts_per_rev=2**12),
]
ENCODER_CASE_IDS = ["exact", "noisy", "quantized", "noisy_and_quantized"]


@pytest.mark.parametrize("noise", ENCODER_CASES, ids=ENCODER_CASE_IDS)
def test_the_encoder_model_replays_the_readings_of_the_port(noise):
    """The metrics read the encoders after the run by replaying
    ``Sensors.encoder_model`` on the logged state. Over 30 ticks of a
    simulated robot, with perturbed joints so that every tick differs, the
    replay of each (t, [q; v]) equals to the bit what ``joint_positions``
    read at that instant."""
    _, context, robot, sensors = _standing(noise, seed=5)
    plant = robot.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    rng = np.random.default_rng(12)
    times, states, read = [], [], []
    for k in range(30):
        context.SetTime(k * sensors.period)
        x = plant.GetPositionsAndVelocities(plant_context)
        x[robot.index.q_joint] += rng.normal(0.0, 0.01, len(robot.index.q_joint))
        plant.SetPositionsAndVelocities(plant_context, x)
        times.append(context.get_time())
        states.append(plant.get_state_output_port().Eval(plant_context).copy())
        read.append(_read(sensors.joint_positions, context))
    np.testing.assert_array_equal(sensors.encoder_model.joint_positions_at(times, np.array(states)), np.array(read))


@pytest.mark.parametrize("noise", ENCODER_CASES, ids=ENCODER_CASE_IDS)
def test_the_encoder_replay_of_a_state_log_is_what_a_1khz_logger_of_the_encoders_logs(noise):
    """What the metrics do after a run, against what the removed encoder
    logger logged: a standing robot simulated for 60 ms with 1 kHz loggers
    of the plant's state and of ``joint_positions``; the replay of the
    state log has the encoder log's samples, to the bit."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import LogVectorOutput

    builder = DiagramBuilder()
    robot = add_simulated_robot(builder)
    q_d = robot_model.nominal_joint_angles()
    pd = builder.AddSystem(ConstantVectorSource(np.concatenate([q_d, np.zeros_like(q_d)])))
    builder.Connect(pd.get_output_port(), robot.plant.get_desired_state_input_port(robot.model))
    sensors = add_sensors(builder, robot, noise, seed=9, zmp_foot_input=None)
    state_log = LogVectorOutput(robot.plant.get_state_output_port(), builder, sensors.period)
    encoder_log = LogVectorOutput(sensors.joint_positions, builder, sensors.period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = robot.plant.GetMyMutableContextFromRoot(context)
    robot.plant.SetPositions(plant_context, robot.index.positions(robot_model.nominal_torso_pose(), q_d))
    simulator.AdvanceTo(0.06)
    states = state_log.FindLog(context)
    encoders = encoder_log.FindLog(context)
    np.testing.assert_array_equal(states.sample_times(), encoders.sample_times())
    assert states.sample_times().size == 61
    replay = sensors.encoder_model.joint_positions_at(states.sample_times(), states.data().T)
    np.testing.assert_array_equal(replay, encoders.data().T)


def test_the_encoder_model_rejects_what_it_cannot_read():
    """A state of the wrong size, logs of unequal lengths and unequal
    position and velocity rows each raise, naming what they got."""
    from handwalk.systems.sensors import EncoderModel

    model = EncoderModel(4, [0, 1], [2, 3], None, [0.0, 0.0], 0, 1, 1e-3)
    with pytest.raises(ValueError, match=r"state of 4 entries, got shape \(2,\)"):
        model.reading(0.0, np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match=r"got shapes \(3,\) and \(2, 4\)"):
        model.joint_positions_at([0.0, 0.001, 0.002], np.zeros((2, 4)))
    with pytest.raises(ValueError, match="as many position rows as velocity rows, got 3 and 1"):
        EncoderModel(4, [0, 1, 2], [3], None, [0.0, 0.0, 0.0], 0, 1, 1e-3)
    np.testing.assert_array_equal(model.joint_positions_at([0.0], [[1.0, 2.0, 3.0, 4.0]]), [[1.0, 2.0]])


def test_force_torque_offsets_are_constant_seeded_and_of_the_configured_size():
    """Each F/T channel's offset is one seeded draw: the same for the same
    seed, different for another, constant over time (the readings of a
    noise-free robot at two instants differ by the physics only, not the
    offset), and over 40 seeds × 12 channels of each kind its standard
    deviation is the configured one within 4 standard errors (4/√(2n))."""
    from handwalk.model.plant import add_simulated_robot
    from handwalk.systems.sensors import ForceTorqueSensors

    builder = DiagramBuilder()
    robot = add_simulated_robot(builder)
    biases = np.array([ForceTorqueSensors(robot.plant, robot.model, seed=s, force_bias_n=3.0,
                                          torque_bias_nm=0.15).bias for s in range(40)])
    again = ForceTorqueSensors(robot.plant, robot.model, seed=0, force_bias_n=3.0, torque_bias_nm=0.15).bias
    np.testing.assert_array_equal(biases[0], again)
    assert np.all(biases[0] != biases[1])
    torque = np.concatenate([biases[:, 6 * i : 6 * i + 3] for i in range(4)], axis=1).ravel()
    force = np.concatenate([biases[:, 6 * i + 3 : 6 * i + 6] for i in range(4)], axis=1).ravel()
    assert force.std() == pytest.approx(3.0, rel=4 / math.sqrt(2 * force.size))
    assert torque.std() == pytest.approx(0.15, rel=4 / math.sqrt(2 * torque.size))
    # On the standing robot: the reading is the clean one plus the offset.
    offsets = SensorNoise(force_bias_n=3.0, torque_bias_nm=0.15)
    _, context, _, sensors = _standing(offsets, seed=5)
    _, clean_context, _, clean = _standing(None, seed=5)
    for diagram_context in (context, clean_context):
        diagram_context.SetTime(0.0)
    stacked = sensors.force_torque.GetOutputPort("wrenches")
    difference = _read(stacked, context) - _read(clean.force_torque.GetOutputPort("wrenches"), clean_context)
    np.testing.assert_allclose(difference, sensors.force_torque.bias, atol=1e-12)


@pytest.mark.parametrize("text, key", [
    ("sensor_noise: {encoder_counts_per_rev: -1}", "sensor_noise.encoder_counts_per_rev"),
    ("sensor_noise: {force_bias_n: -0.5}", "sensor_noise.force_bias_n"),
    ("sensor_noise: {gyro_rad_s: .nan}", "sensor_noise.gyro_rad_s"),
    ("estimator: {zmp_time_constant_s: -0.01}", "estimator.zmp_time_constant_s"),
    ("estimator: {attitude_time_constant_s: 20.0}", "estimator.attitude_time_constant_s"),
    ("estimator: {foot_tare: maybe}", "foot_tare"),
])
def test_bad_sensor_and_estimator_keys_name_the_key(tmp_path, text, key):
    """A bad noise or filter setting fails on loading, one line naming the
    key; zeros are accepted (a noise-free scenario)."""
    from handwalk.errors import ScenarioError
    from handwalk.scenarios.schema import load_scenario

    path = tmp_path / "bad.yaml"
    path.write_text(f"name: x\n{text}\n")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert key in str(exc.value) and "\n" not in str(exc.value)
    path.write_text("name: x\nsensor_noise: {encoder_rad: 0, encoder_counts_per_rev: 0, gyro_rad_s: 0, "
                    "imu_orientation_rad: 0, force_n: 0, torque_nm: 0, force_bias_n: 0, torque_bias_nm: 0}\n"
                    "estimator: {attitude_time_constant_s: 0, zmp_time_constant_s: 0, foot_tare: false}\n")
    s = load_scenario(path)
    assert s.sensor_noise.encoder_counts_per_rev == 0 and s.estimator.attitude_time_constant_s == 0.0


# ---------------------------------------------------------------------------
# Closed loop with the default (realistic) sensor errors
# ---------------------------------------------------------------------------


def test_fixed_hand_holds_with_the_default_sensor_noise_on_a_tilted_floor():
    """fixed_hand shortened to 4.5 s (three steps), with the scenario's
    default sensor errors (noise, quantization, F/T offsets), on a floor
    tilted 3° in pitch (a 3° roll slope still topples it:
    handwalk.bench_tilt): the estimator learns the floor's slope, and there
    is no fall, three touchdowns, no IK emergency, the right hand within the
    target of 5 mm peak to peak and 2 mm RMS of its command (ground truth),
    and the torso estimate within 2 mm of the truth. (The same scenario on
    its level floor is test_scenarios' ten-step ``short_walk``.)"""
    from handwalk.model.robot import diagrams_dir
    from handwalk.scenarios.run import run_scenario
    from handwalk.scenarios.schema import SensorNoiseConfig, load_scenario

    tilt_deg = (0.0, -3.0)
    s = load_scenario(diagrams_dir() / "fixed_hand.yaml")
    assert s.sensor_noise == SensorNoiseConfig() and SensorNoiseConfig().imu_orientation_rad > 0.0
    s.duration_s = 4.5
    s.ground_tilt_deg = list(tilt_deg)
    result = run_scenario(s, out_dir=None, record=False)
    m = result.metrics
    # The floor the estimator learnt (told only the soles' positions and
    # headings): on the slope within a fifth of the slope (the soles,
    # loaded, do not lie exactly flat: they rock by some mrad onto an edge,
    # and that is what the encoders and the IMU see).
    estimator = result.built.systems["estimator"]
    plane = estimator.GetOutputPort("ground_plane").Eval(estimator.GetMyContextFromRoot(result.context))
    n_true = RollPitchYaw(*np.radians(tilt_deg), 0.0).ToRotationMatrix().matrix()[:, 2]
    slope = math.radians(max(map(abs, tilt_deg)))
    assert math.acos(min(1.0, float(plane[:3] @ n_true))) < 0.2 * slope
    assert m["fell"] is False
    assert m["steps"] == 3
    assert m["ik_emergencies"] == 0
    e = m["hand_error_mm"]["right"]
    assert e["p2p"] <= 5.0 and e["rms"] <= 2.0, e
    assert m["estimator_error_mm"]["max"] < 2.0
