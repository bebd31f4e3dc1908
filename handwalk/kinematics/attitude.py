"""Torso attitude from the gyro and the IMU orientation: a complementary
filter on SO(3), the steady-state Kalman filter of a random-walk attitude.

The IMU reports two things each tick (period h): the orientation q_WI, with
white error of standard deviation σ_m per body axis, and the angular velocity
w_WI_I, with white error σ_g per axis. Each alone is a poor attitude: the
orientation's error is white (a torso pose placed from it jitters by
σ_m × the leg length, tick to tick), and the gyro integrated alone walks
away as a random walk of σ_g h √k after k ticks. The filter

    predict:  q⁻_k = q_{k−1} ⊗ Exp(½ (w_{k−1} + w_k) h)      (trapezoidal)
    correct:  q_k  = q⁻_k ⊗ Exp(K · Log(q⁻_k⁻¹ ⊗ q_meas,k))

keeps the gyro's smoothness and the orientation's absolute reference.
Linearized in the small error e_k (rad, per body axis, independent axes),

    e_k = (1 − K) (e_{k−1} + ½ h (n_{k−1} + n_k)) + K m_k,

with n the gyro noise and m the orientation noise, whose steady state has

    Var e = K² σ_m² / (1 − (1 − K)²) + (1 − K)² h² σ_g² / (2 K)

(the second term is an ARMA(1,1) variance; :func:`attitude_error_std`). The
gain minimizing it is, to first order in K, K* = σ_g h / σ_m
(:func:`attitude_gain`), the steady-state Kalman gain of x_k = x_{k−1} +
gyro noise observed through white noise: then Var e ≈ σ_g h σ_m.

The start: from no prior knowledge, the Kalman gain of tick k (counted
from 1) is 1/k, so the first estimates are the running mean of the IMU
orientation (corrected for the gyro's motion), until 1/k falls to K*
(:func:`attitude_gain_at`); at the defaults the error is then already
σ_m/√(1/K*) = 0.1 mrad, 0.4 s after the start.

Delay: none for motion. The gyro carries every motion at once; the
correction acts only on the estimate's error, which it low-passes with time
constant τ = h / K (0.4 s for σ_g = 5 mrad/s, σ_m = 2 mrad at 1 kHz). A
constant gyro bias b would leave a steady error b τ, which is why τ stays
bounded (:data:`MAX_TIME_CONSTANT_S`).

Quaternions are (w, x, y, z) tuples of plain floats. The functions the
1 kHz estimator's compiled tick calls are compiled kernels on float tuples
(``quat_*``, :func:`attitude_kernel`), with Python adapters that take any
sequence.
"""

from __future__ import annotations

import math

from handwalk.util.jit import floats, kernel

#: The filter's time constant h/K never exceeds this (s): it bounds the
#: error a gyro bias or an integration error can build up.
MAX_TIME_CONSTANT_S = 2.0


def quaternion_multiply(a, b) -> tuple[float, float, float, float]:
    """The Hamilton product a ⊗ b of quaternions (w, x, y, z)."""
    return quat_multiply(floats(a), floats(b))


@kernel
def quat_multiply(a, b):
    """:func:`quaternion_multiply` of two 4-tuples, compiled."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quaternion_exp(theta) -> tuple[float, float, float, float]:
    """Exp: the unit quaternion of the rotation by |θ| rad about θ/|θ|."""
    return quat_exp(floats(theta))


@kernel
def quat_exp(theta):
    """:func:`quaternion_exp` of a 3-tuple, compiled."""
    x, y, z = theta
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-8:
        # cos(a/2) = 1 − a²/8 and sin(a/2)/a = ½ − a²/48, exact in doubles here.
        a2 = angle * angle
        s = 0.5 - a2 / 48.0
        return (1.0 - a2 / 8.0, s * x, s * y, s * z)
    s = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), s * x, s * y, s * z)


def quaternion_log(q) -> tuple[float, float, float]:
    """Log: the rotation vector θ (rad, |θ| ≤ π) of the unit quaternion q,
    the shorter way round (q and −q give the same θ)."""
    return quat_log(floats(q))


@kernel
def quat_log(q):
    """:func:`quaternion_log` of a 4-tuple, compiled."""
    w, x, y, z = q
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    v = math.sqrt(x * x + y * y + z * z)
    if v < 1e-8:
        s = 2.0 / w if w > 0.0 else 0.0  # 2 atan2(v, w)/v → 2/w as v → 0
    else:
        s = 2.0 * math.atan2(v, w) / v
    return (s * x, s * y, s * z)


@kernel
def quat_is_normalizable(q):
    """Whether the 4-tuple q has a finite, non-zero norm."""
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return n > 0.0 and math.isfinite(n)


@kernel
def quat_normalized(q):
    """q / |q| of a 4-tuple whose norm is finite and non-zero
    (:func:`quat_is_normalizable`)."""
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / n, x / n, y / n, z / n)


def _check_period(dt: float) -> float:
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"the sampling period must be > 0 s, got {dt!r}")
    return float(dt)


def attitude_gain(gyro_std: float, orientation_std: float, dt: float) -> float:
    """K* = σ_g h / σ_m, the correction gain per tick that minimizes the
    steady-state error (first order in K), bounded to [h/τ_max, 1].

    gyro_std: σ_g (rad/s); orientation_std: σ_m (rad); dt: h (s). A perfect
    orientation (σ_m = 0) gives K = 1: the filter returns the IMU reading.
    """
    dt = _check_period(dt)
    for name, value in (("gyro_std", gyro_std), ("orientation_std", orientation_std)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be a finite standard deviation >= 0, got {value!r}")
    lower = min(1.0, dt / MAX_TIME_CONSTANT_S)
    if orientation_std == 0.0:
        return 1.0
    return min(1.0, max(lower, gyro_std * dt / orientation_std))


def attitude_gain_at(tick: int, gain: float) -> float:
    """The gain of tick ``tick`` >= 1 from the start (:func:`gain_at_kernel`)."""
    if tick < 1:
        raise ValueError(f"ticks count from 1, got {tick!r}")
    return gain_at_kernel(tick, float(gain))


@kernel
def gain_at_kernel(tick, gain):
    """max(1/tick, K): the start-up gain 1/k averages the first readings,
    then the steady-state K holds (tick >= 1)."""
    return max(1.0 / tick, gain)


def attitude_error_std(gain: float, gyro_std: float, orientation_std: float, dt: float) -> float:
    """The steady-state standard deviation (rad, per body axis) of the
    filter's attitude error for white gyro noise σ_g (rad/s) and white
    orientation noise σ_m (rad), linearized (see the module docstring)."""
    dt = _check_period(dt)
    if not 0.0 < gain <= 1.0:
        raise ValueError(f"gain must be in (0, 1], got {gain!r}")
    a = 1.0 - gain
    variance = gain * gain * orientation_std**2 / (1.0 - a * a) + a * a * dt * dt * gyro_std**2 / (2.0 * gain)
    return math.sqrt(variance)


def attitude_time_constant(gain: float, dt: float) -> float:
    """τ = h / K (s): how fast the filter forgets an attitude error."""
    if not 0.0 < gain <= 1.0:
        raise ValueError(f"gain must be in (0, 1], got {gain!r}")
    return _check_period(dt) / gain


def attitude_step(q_previous, w_previous, w, q_measured, gain: float, dt: float):
    """One filter tick: the new attitude estimate q_WI (unit, w ≥ 0 not
    enforced) from the previous estimate ``q_previous``, the previous and
    current gyro readings ``w_previous``, ``w`` (w_WI_I, rad/s, body axes)
    and the current IMU orientation ``q_measured`` (need not be unit; raises
    ValueError if it has no finite, non-zero norm).

    ``gain`` (0, 1] is K; ``dt`` the tick (s). Returns a 4-tuple.
    """
    q_measured = floats(q_measured)
    if gain > 0.0 and not quat_is_normalizable(q_measured):
        raise ValueError(f"not a quaternion of finite, non-zero norm: {q_measured!r}")
    return attitude_kernel(floats(q_previous), floats(w_previous), floats(w), q_measured, float(gain), float(dt))


@kernel
def attitude_kernel(q_previous, w_previous, w, q_measured, gain, dt):
    """:func:`attitude_step` on tuples, compiled (q_measured normalizable)."""
    w0, w1, w2 = w_previous
    v0, v1, v2 = w
    half = 0.5 * dt
    q_pred = quat_multiply(q_previous, quat_exp((half * (w0 + v0), half * (w1 + v1), half * (w2 + v2))))
    if gain > 0.0:
        pw, px, py, pz = q_pred
        # q_pred⁻¹ ⊗ q_meas, with q_pred⁻¹ = conj(q_pred) for a unit q_pred.
        error = quat_multiply((pw, -px, -py, -pz), quat_normalized(q_measured))
        e0, e1, e2 = quat_log(error)
        q_pred = quat_multiply(q_pred, quat_exp((gain * e0, gain * e1, gain * e2)))
    return quat_normalized(q_pred)


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    attitude_step((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), 0.5, 0.001)
    attitude_gain_at(1, 0.5)
