"""The measurement filters on synthetic signals with known answers: the
attitude filter (handwalk.kinematics.attitude), the first-order low-pass and
the running-mean tare (handwalk.walking.filters), and the systems that wrap
them (handwalk.systems.measurement_filters)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix

from handwalk.constants import GRAVITY
from handwalk.kinematics.attitude import (
    MAX_TIME_CONSTANT_S,
    attitude_error_std,
    attitude_gain,
    attitude_step,
    attitude_time_constant,
    quaternion_exp,
    quaternion_log,
)
from handwalk.systems.measurement_filters import UNLOADED_SETTLE_S, MeasuredZmp
from handwalk.systems.sensors import FT_SENSORS, FootSensorGeometry, measured_zmp
from handwalk.walking.filters import low_pass_gain, low_pass_noise_ratio, low_pass_step, tare_accumulate

H = 1e-3


def _rotation(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return Quaternion(q / np.linalg.norm(q)).rotation()


def _angle_between(q_a, q_b) -> float:
    """The angle (rad) of R_a⁻¹ R_b, by Drake."""
    return AngleAxis(RotationMatrix(_rotation(q_a).T @ _rotation(q_b)).ToAngleAxis()).angle()


def _error_vector(q_true, q_est) -> np.ndarray:
    """The small rotation vector of R_true⁻¹ R_est (rad, body axes), by Drake."""
    aa = RotationMatrix(_rotation(q_true).T @ _rotation(q_est)).ToAngleAxis()
    return aa.axis() * aa.angle()


# ---------------------------------------------------------------------------
# Quaternion exp and log
# ---------------------------------------------------------------------------


def test_quaternion_exp_and_log_agree_with_drake_and_round_trip():
    """Exp(θ) is Drake's AngleAxis(|θ|, θ/|θ|) for angles up to π and down
    to 1e-10 rad, and Log inverts it (the shorter way round for −q)."""
    rng = np.random.default_rng(31)
    for scale in (1e-10, 1e-6, 1e-3, 0.1, 1.0, 3.0):
        for _ in range(50):
            theta = rng.normal(size=3)
            theta *= scale / np.linalg.norm(theta)
            q = np.array(quaternion_exp(theta.tolist()))
            expected = AngleAxis(np.linalg.norm(theta), theta / np.linalg.norm(theta)).rotation()
            np.testing.assert_allclose(_rotation(q), expected, atol=1e-15)
            assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
            np.testing.assert_allclose(quaternion_log(q), theta, rtol=1e-12, atol=1e-18)
            np.testing.assert_allclose(quaternion_log(-q), theta, rtol=1e-12, atol=1e-18)


# ---------------------------------------------------------------------------
# The attitude filter
# ---------------------------------------------------------------------------


def test_a_constant_rotation_rate_is_tracked_exactly_for_any_gain():
    """Noise-free readings of a torso turning at a constant rate about a
    tilted axis: the estimate is the true attitude, to rounding, after 2 s,
    whether the filter trusts the IMU (K = 1), barely (K = 1e-3) or not at
    all (integrating the gyro only, K = 0): the trapezoidal prediction is
    exact for a constant rate."""
    w_I = np.array([0.3, -0.2, 0.5])  # rad/s, body axes
    q0 = RollPitchYaw(0.1, -0.05, 0.7).ToQuaternion().wxyz()
    for gain in (1.0, 1e-3, 0.0):
        q = tuple(q0)
        for k in range(1, 2001):
            truth = RotationMatrix(_rotation(q0)) @ RotationMatrix(AngleAxis(
                np.linalg.norm(w_I) * k * H, w_I / np.linalg.norm(w_I)))
            q = attitude_step(q, w_I, w_I, truth.ToQuaternion().wxyz(), gain, H)
        assert _angle_between(q, truth.ToQuaternion().wxyz()) < 1e-12


def test_an_orientation_step_decays_with_the_filters_time_constant():
    """The IMU orientation steps by 10 mrad about x while the gyro reads 0:
    the estimate's remaining error after n ticks is (1 − K)^n of the step,
    exactly (the correction turns about the same axis); at n = τ/h it is
    e⁻¹ of the step to first order in K."""
    gain = attitude_gain(5e-3, 2e-3, H)
    assert gain == pytest.approx(2.5e-3)
    tau = attitude_time_constant(gain, H)
    assert tau == pytest.approx(0.4)
    step = RotationMatrix(RollPitchYaw(0.01, 0.0, 0.0)).ToQuaternion().wxyz()
    q = (1.0, 0.0, 0.0, 0.0)
    n = round(tau / H)
    for _ in range(n):
        q = attitude_step(q, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), step, gain, H)
    remaining = 0.01 - _error_vector((1.0, 0.0, 0.0, 0.0), q)[0]
    assert remaining == pytest.approx(0.01 * (1.0 - gain) ** n, rel=1e-9)
    assert remaining == pytest.approx(0.01 * math.exp(-1.0), rel=2 * gain)


def _q_exp(theta: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) of rotation vectors (N, 3), numpy, for the
    test's own ground truth."""
    angle = np.linalg.norm(theta, axis=1, keepdims=True)
    axis = theta / np.where(angle > 0.0, angle, 1.0)
    return np.hstack([np.cos(angle / 2), np.sin(angle / 2) * axis])


def _q_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, av = a[:, :1], a[:, 1:]
    bw, bv = b[:, :1], b[:, 1:]
    return np.hstack([aw * bw - np.sum(av * bv, axis=1, keepdims=True),
                      aw * bv + bw * av + np.cross(av, bv)])


@pytest.mark.parametrize("gyro_std, orientation_std", [(0.04, 2e-3), (0.005, 2e-3)])
def test_the_attitude_error_has_the_predicted_standard_deviation(gyro_std, orientation_std):
    """White gyro and orientation noise of known σ_g, σ_m on a torso turning
    at a constant rate: the error of the estimate (the rotation vector of
    q_true⁻¹ ⊗ q_est, per body axis) has the steady-state standard deviation
    that attitude_error_std predicts from the filter's recursion.

    The error is correlated over τ = h/K, so N ticks of 3 axes hold about
    3 N h / (2 τ) independent samples; the bound is 4 standard errors of a
    standard deviation estimated from that many, 4 / √(2 n_eff). The
    filtered error is also well below the raw orientation noise."""
    rng = np.random.default_rng(32)
    gain = attitude_gain(gyro_std, orientation_std, H)
    tau = attitude_time_constant(gain, H)
    predicted = attitude_error_std(gain, gyro_std, orientation_std, H)
    ticks = 30000 if tau < 0.1 else 80000
    w_I = np.array([0.2, 0.1, -0.3])
    q0 = RollPitchYaw(0.05, 0.02, 0.3).ToQuaternion().wxyz()
    k = np.arange(1, ticks + 1)[:, None]
    truth = _q_mul(np.tile(q0, (ticks, 1)), _q_exp(k * H * w_I))
    measured = _q_mul(truth, _q_exp(rng.normal(0.0, orientation_std, (ticks, 3))))
    gyro = w_I + rng.normal(0.0, gyro_std, (ticks + 1, 3))
    q, estimates = tuple(q0), np.empty((ticks, 4))
    for i in range(ticks):
        q = attitude_step(q, gyro[i], gyro[i + 1], measured[i], gain, H)
        estimates[i] = q
    conj = truth * [1.0, -1.0, -1.0, -1.0]
    error_q = _q_mul(conj, estimates)
    errors = 2.0 * error_q[:, 1:] * np.sign(error_q[:, :1])  # small angles: θ ≈ 2 vec(q)
    errors = errors[k[:, 0] * H > 5 * tau]
    n_eff = errors.size * H / (2 * tau)
    assert errors.std() == pytest.approx(predicted, rel=4 / math.sqrt(2 * n_eff))
    assert abs(errors.mean()) < 4 * predicted / math.sqrt(n_eff)
    assert predicted < 0.2 * orientation_std


def test_the_gain_minimizes_the_predicted_error_and_bad_arguments_raise():
    """K* = σ_g h / σ_m beats a third and three times it; σ_m = 0 gives K = 1
    (the IMU as it is); τ never exceeds MAX_TIME_CONSTANT_S; bad standard
    deviations or periods raise."""
    assert attitude_gain(1e-3, 5e-3, H) == pytest.approx(H / MAX_TIME_CONSTANT_S)
    for gyro_std, orientation_std in ((5e-3, 2e-3), (0.04, 2e-3), (0.02, 5e-3)):
        k = attitude_gain(gyro_std, orientation_std, H)
        best = attitude_error_std(k, gyro_std, orientation_std, H)
        for other in (k / 3, 3 * k):
            assert best < attitude_error_std(other, gyro_std, orientation_std, H)
    assert attitude_gain(5e-3, 0.0, H) == 1.0
    with pytest.raises(ValueError, match="gyro_std"):
        attitude_gain(-1.0, 2e-3, H)
    with pytest.raises(ValueError, match="period"):
        attitude_gain(5e-3, 2e-3, 0.0)
    with pytest.raises(ValueError, match="gain"):
        attitude_error_std(0.0, 5e-3, 2e-3, H)
    with pytest.raises(ValueError, match="quaternion"):
        attitude_step((1.0, 0.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0), (0.0, 0.0, 0.0, 0.0), 0.5, H)


# ---------------------------------------------------------------------------
# The low-pass and the tare
# ---------------------------------------------------------------------------


def test_low_pass_lags_a_ramp_by_its_time_constant_and_follows_a_step():
    """y_k = y_{k−1} + a (u_k − y_{k−1}): a unit step gives 1 − (1 − a)^k
    (k ticks after the step); a ramp v t is followed, once the start has
    died out, at a lag of exactly v τ."""
    tau = 0.004
    a = low_pass_gain(tau, H)
    assert a == pytest.approx(H / (tau + H))
    y = (0.0,)
    for k in range(1, 30):
        y = low_pass_step(y, (1.0,), a)
        assert y[0] == pytest.approx(1.0 - (1.0 - a) ** k, rel=1e-12)
    v, y = 0.3, (0.0,)
    for k in range(1, 200):
        y = low_pass_step(y, (v * k * H,), a)
    assert v * 199 * H - y[0] == pytest.approx(v * tau, rel=1e-9)
    assert low_pass_gain(0.0, H) == 1.0
    with pytest.raises(ValueError, match="time constant"):
        low_pass_gain(-1.0, H)


def test_low_pass_reduces_white_noise_by_the_predicted_ratio():
    """White noise of σ leaves σ √(a / (2 − a)); 100 000 samples of a
    process correlated over 1/a ticks: bound 4 / √(2 n_eff), n_eff = N a / 2."""
    rng = np.random.default_rng(33)
    a = low_pass_gain(0.003, H)
    u = rng.normal(0.0, 2.0, 100_000)
    y, out = (0.0,), []
    for sample in u:
        y = low_pass_step(y, (sample,), a)
        out.append(y[0])
    n_eff = len(out) * a / 2
    assert np.std(out[100:]) == pytest.approx(2.0 * low_pass_noise_ratio(a), rel=4 / math.sqrt(2 * n_eff))


def test_tare_is_the_running_mean_of_the_residuals():
    rng = np.random.default_rng(34)
    bias = np.array([0.1, -0.2, 0.05, 3.0, -2.0, 1.5])
    samples = bias + rng.normal(0.0, 1.0, (400, 6))
    total, count, tare = np.zeros(6), 0.0, np.zeros(6)
    for s in samples:
        count = tare_accumulate(total, count, s, tare)
    assert count == 400
    np.testing.assert_allclose(total, samples.sum(axis=0), rtol=1e-12)
    np.testing.assert_allclose(tare, samples.mean(axis=0), rtol=1e-12)
    assert np.all(np.abs(tare - bias) < 4.0 / math.sqrt(400))


# ---------------------------------------------------------------------------
# The systems
# ---------------------------------------------------------------------------


def _level_poses() -> np.ndarray:
    pose = np.concatenate([np.eye(3).ravel(), [0.0, 0.1, 0.0]])
    return np.concatenate([pose, pose])


def test_foot_tare_learns_the_offset_in_the_air_and_keeps_it_when_loaded():
    """A left foot in the air reads its plate's weight plus a constant
    offset plus white noise (σ 1 N, 0.05 N·m); after 0.5 s in the air the
    tared reading is the plate's weight to within 4 σ/√n per channel (n
    samples after the settle time). Then the foot stands (500 N): the tare
    stops learning, and the tared reading is the load plus the weight. The
    right foot, always loaded, and the wrists are never tared."""
    rng = np.random.default_rng(35)
    tare = MeasuredZmp(0.004)
    context = tare.CreateDefaultContext()
    tare.GetInputPort("sole_poses").FixValue(context, _level_poses())
    names = [name for name, _, _ in FT_SENSORS]
    left = 6 * names.index("l_foot_ft")
    right = 6 * names.index("r_foot_ft")
    foot = FootSensorGeometry.from_spec("l")
    weight = np.array([0.0, 0.0, -foot.plate_mass * 9.81])
    hanging = np.concatenate([np.cross(foot.p_SPcm, weight), weight])
    offset = rng.normal(0.0, [0.15, 0.15, 0.15, 3.0, 3.0, 3.0])
    std = np.array([0.05] * 3 + [1.0] * 3)
    standing = np.array([1.0, -2.0, 0.1, 5.0, 3.0, 300.0])
    ticks = 500
    for k in range(ticks):
        raw = np.zeros(24)
        raw[left : left + 6] = hanging + offset + rng.normal(0.0, std)
        raw[right : right + 6] = standing
        tare.GetInputPort("wrenches").FixValue(context, raw)
        context.SetTime(k * H)
        context.SetDiscreteState(tare.EvalUniquePeriodicDiscreteUpdate(context))
    n = ticks - round(UNLOADED_SETTLE_S / H)
    learnt = tare.tare(context)
    assert np.all(np.abs(learnt[left : left + 6] - offset) < 4 * std / math.sqrt(n))
    assert np.all(learnt[right : right + 6] == 0.0)
    assert np.all(learnt[: min(left, right)] == 0.0)  # the wrists
    load = np.array([0.5, 0.3, 0.0, 2.0, 1.0, 500.0])
    raw = np.zeros(24)
    raw[left : left + 6] = hanging + offset + load
    raw[right : right + 6] = standing
    tare.GetInputPort("wrenches").FixValue(context, raw)
    for k in range(ticks, ticks + 100):
        context.SetTime(k * H)
        context.SetDiscreteState(tare.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_array_equal(tare.tare(context), learnt)
    tared = tare.GetOutputPort("wrenches").Eval(context)[left : left + 6]
    assert np.all(np.abs(tared - (hanging + load)) < 4 * std / math.sqrt(n))


@pytest.mark.parametrize("tare", [False, True])
def test_measured_zmp_is_the_sensor_zmp_through_the_low_pass(tare):
    """On soles 0.2 m apart and turned, the left foot first hangs in the air
    for 0.2 s reading its plate's weight plus a seeded offset (which a tare
    learns, and without one does not), then both feet stand on seeded random
    readings. Standing, the system's ``p_WZ`` is :func:`measured_zmp` of the
    readings less the tare, its ``foot_normal_forces`` that function's, and
    its ``p_WZ_xy`` the low-pass of ``p_WZ``: this tick's input through the
    recursion (no added tick), the first tick's passed through."""
    zmp = MeasuredZmp(0.004, tare=tare)
    context = zmp.CreateDefaultContext()
    rng = np.random.default_rng(36)
    R = [RotationMatrix.MakeZRotation(yaw).matrix() for yaw in (0.1, -0.2)]
    p = np.array([[0.02, 0.1, 0.0], [-0.03, -0.1, 0.0]])
    zmp.GetInputPort("sole_poses").FixValue(context, np.concatenate(
        [np.concatenate([R[k].ravel(), p[k]]) for k in range(2)]))
    feet = [FootSensorGeometry.from_spec(s) for s in ("l", "r")]
    names = [name for name, _, _ in FT_SENSORS]
    rows = [6 * names.index(f"{s}_foot_ft") for s in ("l", "r")]
    # The left foot in the air: its plate's weight (the soles are level) plus an offset.
    weight = np.array([0.0, 0.0, -feet[0].plate_mass * GRAVITY])
    offset = rng.normal(0.0, [0.15, 0.15, 0.15, 3.0, 3.0, 3.0])
    hanging = np.zeros(24)
    hanging[rows[0] : rows[0] + 6] = np.concatenate([np.cross(feet[0].p_SPcm, weight), weight]) + offset
    hanging[rows[1] + 5] = 500.0
    expected = None

    def tick(k):
        # The low-pass of the system's own p_WZ; then the update.
        nonlocal expected
        context.SetTime(k * H)
        u = zmp.GetOutputPort("p_WZ").Eval(context)[:2]
        expected = u if expected is None else expected + zmp.gain * (u - expected)
        np.testing.assert_allclose(zmp.GetOutputPort("p_WZ_xy").Eval(context), expected, rtol=1e-13, atol=1e-15)
        context.SetDiscreteState(zmp.EvalUniquePeriodicDiscreteUpdate(context))

    zmp.GetInputPort("wrenches").FixValue(context, hanging)
    for k in range(200):
        tick(k)
    learnt = zmp.tare(context)
    if tare:
        np.testing.assert_allclose(learnt[rows[0] : rows[0] + 6], offset, rtol=1e-9, atol=1e-12)
    else:
        assert not np.any(learnt)
    for k in range(200, 250):
        raw = rng.normal(0.0, 5.0, 24)
        for row in rows:
            raw[row + 5] = rng.uniform(200.0, 400.0)
        zmp.GetInputPort("wrenches").FixValue(context, raw)
        context.SetTime(k * H)
        tared = raw - learnt
        u, _, normals = measured_zmp([tared[r : r + 6] for r in rows], R, p, feet)
        np.testing.assert_allclose(zmp.GetOutputPort("p_WZ").Eval(context), u, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(zmp.GetOutputPort("foot_normal_forces").Eval(context), normals, rtol=1e-14)
        tick(k)
    np.testing.assert_array_equal(zmp.tare(context), learnt)  # standing, the tare holds


def test_the_start_up_gain_averages_the_first_readings():
    """From the start the gain of tick k is max(1/k, K): with the gyro at
    rest, the estimate after k ticks is the mean of the k orientation
    readings (to first order in their 2 mrad spread), so it is within
    4 σ_m/√k of the truth long before the steady-state time constant."""
    from handwalk.kinematics.attitude import attitude_gain_at

    rng = np.random.default_rng(37)
    gain = attitude_gain(5e-3, 2e-3, H)
    noise = rng.normal(0.0, 2e-3, (300, 3))
    q = tuple(_q_exp(noise[:1])[0])
    for k in range(2, 301):
        q = attitude_step(q, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), _q_exp(noise[k - 1 : k])[0],
                          attitude_gain_at(k, gain), H)
    error = _error_vector((1.0, 0.0, 0.0, 0.0), q)
    np.testing.assert_allclose(error, noise.mean(axis=0), atol=1e-8)
    assert np.all(np.abs(error) < 4 * 2e-3 / math.sqrt(300))
    assert attitude_gain_at(1, gain) == 1.0 and attitude_gain_at(10_000, gain) == gain


@pytest.mark.parametrize("sigma_n", [1e-5, 1.4e-4, 1e-3])
@pytest.mark.parametrize("sigma_a", [0.3, 1.5, 10.0])
def test_alpha_beta_gains_are_the_steady_state_kalman_gains(sigma_n, sigma_a):
    """Kalata's closed form equals the gain of the Kalman filter of the
    discrete white-noise-acceleration model at its Riccati solution (scipy):
    K = P Hᵀ / (H P Hᵀ + σ_n²) = (α, β / T)."""
    from scipy.linalg import solve_discrete_are

    from handwalk.walking.filters import alpha_beta_gains

    T = 1e-3
    F = np.array([[1.0, T], [0.0, 1.0]])
    G = np.array([[0.5 * T * T], [T]])
    Hm = np.array([[1.0], [0.0]])
    P = solve_discrete_are(F.T, Hm, sigma_a**2 * G @ G.T, np.array([[sigma_n**2]]))  # a-priori covariance
    K = P @ Hm / (Hm.T @ P @ Hm + sigma_n**2)
    alpha, beta = alpha_beta_gains(sigma_n, sigma_a, T)
    np.testing.assert_allclose([alpha, beta / T], K.ravel(), rtol=1e-6)


def test_alpha_beta_follows_a_ramp_without_lag_and_an_acceleration_with_the_predicted_error():
    """A constant velocity is tracked exactly once the start has died out; a
    constant acceleration a leaves the position error a T² (1 − α) / β
    (module docstring); a noise-free measurement gives (1, 1), the raw
    position and its difference quotient."""
    from handwalk.walking.filters import alpha_beta_gains, alpha_beta_step

    T = 1e-3
    alpha, beta = alpha_beta_gains(1.4e-4, 1.5, T)
    for accel, v0 in ((0.0, 0.3), (2.0, -0.1)):
        x, v = (0.0,), (0.0,)
        for k in range(1, 20001):
            t = k * T
            z = v0 * t + 0.5 * accel * t * t
            x, v = alpha_beta_step(x, v, (z,), T, alpha, beta)
        z = v0 * t + 0.5 * accel * t * t
        # The tracker lags behind an accelerating target: x = z − e.
        np.testing.assert_allclose(z - x[0], accel * T * T * (1 - alpha) / beta, rtol=1e-6, atol=1e-10)
        if accel == 0.0:
            assert abs(v[0] - v0) < 1e-9
    assert alpha_beta_gains(0.0, 1.5, T) == (1.0, 1.0)
    x, v = alpha_beta_step((0.2,), (0.0,), (0.25,), T, 1.0, 1.0)
    assert x == pytest.approx((0.25,)) and v == pytest.approx((50.0,))


@pytest.mark.parametrize("args, match", [
    ((-1.0, 1.0, 1e-3), "measurement_sigma"),
    ((1e-4, math.nan, 1e-3), "acceleration_sigma"),
    ((1e-4, 1.0, 0.0), "dt"),
    ((1e-4, 0.0, 1e-3), "no acceleration"),
])
def test_alpha_beta_gains_reject_bad_arguments(args, match):
    from handwalk.walking.filters import alpha_beta_gains

    with pytest.raises(ValueError, match=match):
        alpha_beta_gains(*args)


def test_measured_zmp_reads_each_feet_cop_in_its_sole_frame():
    """A ground force at a known point of each sole (tilted and turned
    soles, any force inside the friction cone), read through the sensor
    above it with the plate's weight, gives that point as the foot's
    ``foot_cops``; a foot below the minimum normal force reads (0, 0)."""
    zmp = MeasuredZmp(0.004, tare=False)
    context = zmp.CreateDefaultContext()
    rng = np.random.default_rng(41)
    feet = [FootSensorGeometry.from_spec(s) for s in ("l", "r")]
    names = [name for name, _, _ in FT_SENSORS]
    rows = [6 * names.index(f"{s}_foot_ft") for s in ("l", "r")]
    for _ in range(20):
        R = [RollPitchYaw(*rng.uniform(-0.1, 0.1, 2), rng.uniform(-np.pi, np.pi)).ToRotationMatrix().matrix()
             for _ in range(2)]
        p = rng.uniform(-0.3, 0.3, (2, 3))
        zmp.GetInputPort("sole_poses").FixValue(context, np.concatenate(
            [np.concatenate([R[k].ravel(), p[k]]) for k in range(2)]))
        readings = np.zeros(24)
        points = rng.uniform([-0.1, -0.06], [0.12, 0.06], (2, 2))
        for k in range(2):
            f_F = np.array([*rng.uniform(-40.0, 40.0, 2), rng.uniform(100.0, 500.0)])
            c_S = np.array([points[k, 0], points[k, 1], -feet[k].sensor_height])  # the point, from So
            g_S = R[k].T @ np.array([0.0, 0.0, -feet[k].plate_mass * GRAVITY])
            readings[rows[k] : rows[k] + 6] = np.concatenate(
                [np.cross(c_S, f_F) + np.cross(feet[k].p_SPcm, g_S), f_F + g_S])
        zmp.GetInputPort("wrenches").FixValue(context, readings)
        np.testing.assert_allclose(zmp.GetOutputPort("foot_cops").Eval(context), points.ravel(), rtol=0, atol=1e-12)
    readings[rows[1] : rows[1] + 6] = np.concatenate([np.cross(feet[1].p_SPcm, g_S), g_S])  # right in the air
    zmp.GetInputPort("wrenches").FixValue(context, readings)
    cops = zmp.GetOutputPort("foot_cops").Eval(context)
    np.testing.assert_allclose(cops[:2], points[0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(cops[2:], [0.0, 0.0])
