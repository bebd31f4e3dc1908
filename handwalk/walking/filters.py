"""Signal filters for the walking controllers' measurements: a first-order
low-pass (the measured ZMP, the arms' velocity feed-forward), the
steady-state Kalman (alpha-beta) tracker of a position (the dead-reckoned
torso) and the running-mean tare of a force sensor.

The low-pass's step and gain and the tracker's step are compiled kernels
(:func:`low_pass_kernel`, :func:`low_pass_gain_kernel`,
:func:`alpha_beta_kernel`), which the compiled 1 kHz ticks call, each behind
a Python adapter on floats. The tare's running mean and the feet's tare
(:func:`tare_accumulate`, :func:`learn_foot_tares`) are compiled too and
called directly, in place on the arrays of the state. The systems that call
them at 1 kHz keep their state in the Context.

First-order low-pass
--------------------
    y_k = y_{k−1} + a (u_k − y_{k−1}),   a = h / (τ + h),

the backward-Euler discretization of τ ẏ = u − y at period h. Its delay: a
ramp u = v t is followed with a constant lag of τ (y_k = u_k − v τ once the
start has died out), and its group delay at low frequency is τ. White input
noise of standard deviation σ leaves σ √(a / (2 − a)) at the output
(:func:`low_pass_noise_ratio`).

Alpha-beta tracker
------------------
A position z_k = x_k + n_k measured every T with white noise of σ_n, whose
true motion has a piecewise-constant white acceleration of σ_a (the
discrete white-noise-acceleration model, x_{k+1} = x_k + T v_k + ½ T² a_k,
v_{k+1} = v_k + T a_k), is tracked by the Kalman filter of that model. Its
gain settles within a few hundred ticks to the constant (α, β/T) of the
alpha-beta filter::

    x⁻ = x + T v,   r = z − x⁻,   x ← x⁻ + α r,   v ← v + (β / T) r,

with α and β from the tracking index λ = σ_a T² / σ_n (Kalata 1984,
"The tracking index: a generalized parameter for α-β and α-β-γ target
trackers"):

    r = (4 + λ − √(8λ + λ²)) / 4,   α = 1 − r²,   β = 2 (2 − α) − 4 √(1 − α).

It follows a constant velocity with no lag, and a constant acceleration a
with a position error of a T² (1 − α) / β. Where an accelerometer measures
the acceleration, the prediction takes it in (x⁻ = x + T v + ½ T² a,
v ← v + T a before the correction) and σ_a is then only the error of that
measurement: the tracker lags nothing the accelerometer saw. Differencing the raw positions
(α = β = 1) passes the noise as √2 σ_n / T of velocity noise; the tracker's
output moves per tick by T v plus α r, a white part of about α σ_n.

Running-mean tare
-----------------
A sensor's constant bias b is the mean of its readings minus what it should
read, over the samples where that is known (a foot in the air reads only
the weight of the plate below it): after n samples the tare's error is the
mean of the n errors, σ / √n for white noise of σ.
"""

from __future__ import annotations

import math

import numpy as np

from handwalk.util.jit import kernel
from handwalk.walking.foot_zmp import plate_wrench_S


def low_pass_gain(time_constant_s: float, dt: float) -> float:
    """a = h / (τ + h) (τ = ``time_constant_s`` >= 0, h = ``dt`` > 0, s); τ = 0
    gives a = 1, no filtering."""
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be > 0 s, got {dt!r}")
    if not (math.isfinite(time_constant_s) and time_constant_s >= 0.0):
        raise ValueError(f"the time constant must be >= 0 s, got {time_constant_s!r}")
    return low_pass_gain_kernel(float(time_constant_s), float(dt))


@kernel
def low_pass_gain_kernel(time_constant, dt):
    """a = h / (τ + h), for τ >= 0 and h > 0 (:func:`low_pass_gain` checks)."""
    return dt / (time_constant + dt)


def low_pass_step(previous, sample, gain: float) -> tuple[float, ...]:
    """One tick y_k = y_{k−1} + a (u_k − y_{k−1}) per channel (tuples of floats)."""
    return tuple(low_pass_kernel(y, u, gain) for y, u in zip(previous, sample))


@kernel
def low_pass_kernel(previous, sample, gain):
    """One tick of one channel: y_{k−1} + a (u_k − y_{k−1})."""
    return previous + gain * (sample - previous)


def low_pass_noise_ratio(gain: float) -> float:
    """σ_out / σ_in = √(a / (2 − a)) for white input noise, in steady state."""
    if not 0.0 < gain <= 1.0:
        raise ValueError(f"gain must be in (0, 1], got {gain!r}")
    return math.sqrt(gain / (2.0 - gain))


def alpha_beta_gains(measurement_sigma: float, acceleration_sigma: float, dt: float) -> tuple[float, float]:
    """(α, β) of the steady-state Kalman tracker (module docstring) for a
    position measured with white noise ``measurement_sigma`` (m) every
    ``dt`` (s), whose acceleration is white with ``acceleration_sigma``
    (m/s²). A noise-free measurement gives (1, 1): the raw position and its
    difference quotient."""
    for name, value in (("measurement_sigma", measurement_sigma), ("acceleration_sigma", acceleration_sigma)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be >= 0, got {value!r}")
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be > 0 s, got {dt!r}")
    if measurement_sigma == 0.0:
        return 1.0, 1.0
    if acceleration_sigma == 0.0:
        raise ValueError("a noisy position with no acceleration at all has no steady-state gain (it is averaged "
                         "for ever); give the motion's acceleration")
    lam = acceleration_sigma * dt * dt / measurement_sigma
    r = (4.0 + lam - math.sqrt(8.0 * lam + lam * lam)) / 4.0
    alpha = 1.0 - r * r
    return alpha, 2.0 * (2.0 - alpha) - 4.0 * math.sqrt(1.0 - alpha)


def alpha_beta_step(position, velocity, measured, dt: float, alpha: float, beta: float,
                    acceleration=None) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """One tick of the alpha-beta tracker per axis (sequences of floats): the
    new (position, velocity) after the measurement ``measured``, predicted
    with the measured ``acceleration`` over the tick if given (else none)
    (:func:`alpha_beta_kernel`)."""
    x = np.array(position, dtype=float)
    v = np.array(velocity, dtype=float)
    a = np.zeros_like(x) if acceleration is None else np.asarray(acceleration, dtype=float)
    alpha_beta_kernel(x, v, np.asarray(measured, dtype=float), a, float(dt), float(alpha), float(beta))
    return tuple(x.tolist()), tuple(v.tolist())


@kernel
def alpha_beta_kernel(x, v, measured, acceleration, dt, alpha, beta):
    """:func:`alpha_beta_step` in place on the arrays ``x`` and ``v``, compiled."""
    k_v = beta / dt
    half_dt2 = 0.5 * dt * dt
    for i in range(x.shape[0]):
        predicted = x[i] + dt * v[i] + half_dt2 * acceleration[i]
        residual = measured[i] - predicted
        x[i] = predicted + alpha * residual
        v[i] = v[i] + dt * acceleration[i] + k_v * residual


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    alpha_beta_step((0.0,), (0.0,), (0.0,), 0.001, 0.5, 0.1)
    low_pass_step((0.0,), (1.0,), low_pass_gain(0.004, 0.001))
    tare_accumulate(np.zeros(6), 0.0, np.zeros(6), np.zeros(6))
    learn_foot_tares(np.zeros(24), np.zeros(24), np.ones((2, 5)), np.array([12, 18], dtype=np.int64), 0.0, 20.0, 0.05,
                     np.zeros(24), np.zeros(12), np.zeros(2), np.full(2, math.inf))


@kernel
def tare_accumulate(total, count, residual, mean):
    """Adds one sample of ``residual`` (reading minus the expected reading,
    per channel) to the running sum ``total`` of ``count`` samples, in
    place, and writes the tare (the mean: the bias estimate) into ``mean``.
    Returns the new count."""
    count = count + 1.0
    for i in range(total.shape[0]):
        total[i] = total[i] + residual[i]
        mean[i] = total[i] / count
    return count


@kernel
def learn_foot_tares(raw, poses, geometry, rows, t, unloaded_n, settle_s, tare, sums, counts, since):
    """One tick of the feet's tare (:class:`~handwalk.systems.measurement_filters.MeasuredZmp`),
    in place on its state: ``raw`` (24) and ``tare`` (24) in the F/T
    sensors' stacked order, ``poses`` (24: both soles' X_WF), ``geometry``
    (n, 5: :data:`~handwalk.walking.foot_zmp.GEOMETRY_COLUMNS`), ``rows``
    (n, int64), ``sums`` (6n), ``counts`` (n) and ``since`` (n), with n
    the feet; the caller checks the shapes.

    For foot k, whose reading is ``raw[rows[k]:rows[k] + 6]`` ([τ; f] in S;
    N·m, N) on the sole of believed pose ``poses[12k:12k + 12]`` (R_WF
    row-major, then p_WF): the residual is the reading less what its plate
    alone reads (:func:`~handwalk.walking.foot_zmp.plate_wrench_S`). While
    the residual's normal force stays within ``unloaded_n`` (N) of the
    current tare, ``since[k]`` holds when that began (s; inf while loaded);
    once it has held ``settle_s`` (s) at time ``t``, the residual joins the
    running mean ``sums[6k:6k + 6]`` / ``counts[k]``, which is the tare
    ``tare[rows[k]:rows[k] + 6]``."""
    residual = np.empty(6)
    for k in range(rows.shape[0]):
        row = rows[k]
        expected = plate_wrench_S(geometry, k, poses[12 * k + 6], poses[12 * k + 7], poses[12 * k + 8])
        for i in range(6):
            residual[i] = raw[row + i] - expected[i]
        if abs(residual[5] - tare[row + 5]) >= unloaded_n:
            since[k] = math.inf
            continue
        if since[k] == math.inf:
            since[k] = t
        if t - since[k] >= settle_s:
            counts[k] = tare_accumulate(sums[6 * k : 6 * k + 6], counts[k], residual, tare[row : row + 6])
