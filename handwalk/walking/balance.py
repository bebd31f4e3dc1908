"""Sensor-feedback balance law (paper Sec. 4): a slow torso position
compliance for model error, a fast DCM stabilizer for pushes, and their sum
(:func:`balance_step`), the one law with one set of gains that the
compensator applies. Both parts change only the horizontal torso position.
The fast part is documented on :func:`stabilizer_correction`; the slow part
follows.

The paper gives no control law for its balance compensator, only what it may
change: the horizontal torso position. We use the *torso position compliance*
of Nagasaka, Inaba and Inoue (1999): the torso offset Δp responds to the
ZMP error like a virtual mass–spring–damper pushed by the ground reaction's
moment,

    M Δp̈ + D Δṗ + K Δp = −g · (e_zmp + k_tilt · h · λ)

per unit robot mass, where e_zmp = p_zmp,meas − p_zmp,ref, λ is the
horizontal lean of the torso from the IMU, h the torso height and g gravity.

Why second order. A first-order law Δṗ = −k e is unstable: shifting the torso
moves the ZMP through the cart-table relation e ≈ Δp − (h/g) Δp̈ (Kajita et
al. 2003), whose non-minimum-phase term gives the loop a positive root for
every k > 0. With the second-order law the closed loop is

    (M − h) Δp̈ + D Δṗ + (K + g) Δp = −g · d

for a ZMP disturbance d: stable exactly when the virtual mass M exceeds h.
We set M = ``mass_ratio`` · h, choose D for the damping ratio ζ, and keep a
small K so that Δp leaks back to zero when the error vanishes; statically it
cancels g / (g + K) of a constant ZMP offset (a robot whose centre of mass
sits too far forward presses its ZMP forward, and the torso moves back).
Each component of Δp is clamped to ±``limit_m``.

The gains (``ComplianceGains`` defaults) are for model error, which is
slow: the law must not answer the gait's own sway or a push, which the fast
stabilizer below handles. Hence a heavy virtual mass, M = 30 h (a natural
period of about 8 s), so that the lateral offset does not couple with the
sway, and a small IMU lean weight (k_tilt = 0.1), since the torso's lean
swings with every step. The 5 cm bound limits the correction (statically
Δp = −g e / (g + K)). ``handwalk bench --only robustness`` measures what
these choices give against model errors and pushes.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from handwalk.constants import GRAVITY
from handwalk.util.jit import kernel
from handwalk.walking.filters import low_pass_gain_kernel, low_pass_kernel


@dataclasses.dataclass(frozen=True)
class ComplianceGains:
    """Gains of the torso position compliance.

    mass_ratio: M / h, the virtual mass over the torso height (> 1 for
        stability; dimensionless).
    damping_ratio: ζ of the closed loop (dimensionless).
    stiffness: K, the return spring per unit mass (1/s²); the leak back to 0.
    k_tilt: weight of the IMU lean against the ZMP error (dimensionless).
    limit_m: bound of each horizontal component of the offset (m).
    """

    mass_ratio: float = 30.0
    damping_ratio: float = 1.0
    stiffness: float = 2.0
    k_tilt: float = 0.1
    limit_m: float = 0.05

    def __post_init__(self):
        if not (self.mass_ratio > 1.0 and self.damping_ratio > 0.0 and self.stiffness >= 0.0
                and self.k_tilt >= 0.0 and self.limit_m >= 0.0):
            raise ValueError(f"invalid compliance gains {self}")

    def coefficients(self, torso_height: float) -> tuple[float, float, float]:
        """(M, D, K) per unit mass for a torso at ``torso_height`` (m)."""
        M, D = _compliance_coefficients(float(torso_height), float(self.mass_ratio), float(self.damping_ratio),
                                        float(self.stiffness))
        return M, D, self.stiffness


def lean_of(R_WT: np.ndarray) -> np.ndarray:
    """Horizontal lean of the torso (rad, small-angle): the world x–y
    direction in which its z axis tips, i.e. (pitch, −roll) for small angles."""
    z = R_WT[:, 2]
    return np.array([z[0], z[1]])


def compliance_step(
    offset: tuple[float, float],
    rate: tuple[float, float],
    zmp_error: tuple[float, float],
    lean: tuple[float, float],
    torso_height: float,
    dt: float,
    gains: ComplianceGains,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """One semi-implicit Euler step of the compliance law, per horizontal axis.

    offset, rate: Δp (m) and Δṗ (m/s), horizontal, world. zmp_error:
    measured − reference ZMP (m). lean: from :func:`lean_of` (rad). Each is an
    (x, y) pair of floats (any sequence of two). Returns the new (Δp, Δṗ); a
    clamped component has its rate zeroed so that it leaves the bound as
    soon as the push reverses (:func:`_compliance_axis` on each axis).
    """
    g = gains
    x = _compliance_axis(float(offset[0]), float(rate[0]), float(zmp_error[0]), float(lean[0]), torso_height, dt,
                         g.mass_ratio, g.damping_ratio, g.stiffness, g.k_tilt, g.limit_m)
    y = _compliance_axis(float(offset[1]), float(rate[1]), float(zmp_error[1]), float(lean[1]), torso_height, dt,
                         g.mass_ratio, g.damping_ratio, g.stiffness, g.k_tilt, g.limit_m)
    return (x[0], y[0]), (x[1], y[1])


@kernel
def _compliance_coefficients(h, mass_ratio, damping_ratio, stiffness):
    """(M, D) per unit mass of the compliance law for a torso at height h
    (m): M = ratio · h, D = 2 ζ √((K + g)(M − h)), the damping ratio ζ of
    the effective mass M − h on the stiffness K + g."""
    M = mass_ratio * h
    return M, 2.0 * damping_ratio * math.sqrt((stiffness + GRAVITY) * (M - h))


@kernel
def _compliance_axis(d, r, e, lean, h, dt, mass_ratio, damping_ratio, stiffness, k_tilt, limit):
    """:func:`compliance_step` on one axis: the new (Δp, Δṗ)."""
    M, D = _compliance_coefficients(h, mass_ratio, damping_ratio, stiffness)
    push = -GRAVITY * (e + k_tilt * h * lean)
    r = r + dt * ((push - D * r - stiffness * d) / M)
    d = d + dt * r
    if abs(d) > limit:  # clamped: the rate is zeroed
        d, r = min(max(d, -limit), limit), 0.0
    return d, r


# -- the fast stabilizer: DCM feedback to the ZMP, realized by the torso ----


@dataclasses.dataclass(frozen=True)
class StabilizerGains:
    """Gains of the fast stabilizer (:func:`stabilizer_correction`).

    k_dcm: k_ξ, the rate at which the DCM error is driven to zero (1/s).
    k_zmp: the torso velocity per metre of ZMP tracking error (1/s).
    leak: the rate at which the fast offset returns to zero (1/s).
    limit_m: bound of each horizontal component of the fast offset (m).
    filter_s: time constant of each of the two first-order filters of the
        DCM estimate (:func:`dcm_filter_step`) (s).

    Why a fast leak. The stabilizer holds a push only until the step
    adjustment has moved the footprints (:mod:`handwalk.walking.step_adjustment`)
    and the regenerated pattern heads for them: from then on the pattern
    carries the recovery. An offset that outlives that hand-over adds to the
    pattern's own correction and swings the torso past the new footprints,
    so the fast offset fades in 1/leak = 0.25 s, well inside the step in
    which the footprints move. k_ξ = 2/s is slower than the pendulum's own
    divergence (ω ≈ 3.7/s), since the step adjustment, not the ZMP inside
    the feet, takes the large DCM errors. ``handwalk sweep pushes`` measures
    what these gains survive.
    """

    k_dcm: float = 2.0
    k_zmp: float = 2.0
    leak: float = 4.0
    limit_m: float = 0.08
    filter_s: float = 0.01

    def __post_init__(self):
        values = (self.k_dcm, self.k_zmp, self.leak, self.limit_m, self.filter_s)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"stabilizer gains must be finite, got {self}")
        if not (self.k_dcm >= 0.0 and self.k_zmp >= 0.0 and self.leak >= 0.0 and self.limit_m >= 0.0
                and self.filter_s > 0.0):
            raise ValueError(f"invalid stabilizer gains {self}")


def lipm_omega(com_height: float) -> float:
    """ω = √(g / z_c) (1/s) of the linear inverted pendulum at ``com_height`` (m)."""
    if not (math.isfinite(com_height) and com_height > 0.0):
        raise ValueError(f"the pendulum height must be positive, got {com_height}")
    return _omega(float(com_height))


@kernel
def _omega(h):
    """√(g / h) (1/s), for h > 0 (:func:`lipm_omega` checks)."""
    return math.sqrt(GRAVITY / h)


def dcm_filter_step(
    position: tuple[float, float],
    velocity: tuple[float, float],
    measured: tuple[float, float],
    dt: float,
    time_constant: float,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """One step of the DCM estimate's filter, per horizontal axis.

    The measured CoM error ``measured`` (m) is low-passed with time constant
    τ into ``position``; its velocity is the difference of successive
    filtered positions, low-passed again with the same τ::

        x ← x + a (x_meas − x),   v ← v + a ((x_new − x_old)/dt − v),
        a = dt / (τ + dt).

    The position lags a ramp by τ and the velocity by 2τ (a first-order
    filter delays a ramp by its time constant), which is the delay of the
    DCM estimate. Returns the new (position, velocity), (m, m/s).
    """
    x = _dcm_filter_axis(float(position[0]), float(velocity[0]), float(measured[0]), dt, time_constant)
    y = _dcm_filter_axis(float(position[1]), float(velocity[1]), float(measured[1]), dt, time_constant)
    return (x[0], y[0]), (x[1], y[1])


@kernel
def _dcm_filter_axis(x, v, measured, dt, time_constant):
    """:func:`dcm_filter_step` on one axis: the new (position, velocity)."""
    a = low_pass_gain_kernel(time_constant, dt)
    x_new = low_pass_kernel(x, measured, a)
    return x_new, low_pass_kernel(v, (x_new - x) / dt, a)


def stabilizer_correction(
    offset: tuple[float, float],
    com_error: tuple[float, float],
    com_velocity_error: tuple[float, float],
    zmp_error: tuple[float, float],
    omega: float,
    dt: float,
    gains: StabilizerGains,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """One step of the fast stabilizer: DCM feedback to the desired ZMP,
    realized by a horizontal torso velocity, per axis.

    The divergent component of motion ξ = c + ċ/ω (Englsberger, Ott and
    Albu-Schäffer 2015; the capture point of Pratt et al. 2006) obeys
    ξ̇ = ω (ξ − z) for a ZMP z. Its error against the plan,

        ξ_e = c_e + ċ_e / ω,

    is made to decay as ξ̇_e = −k_ξ ξ_e by the desired ZMP shift

        Δz_d = (1 + k_ξ / ω) ξ_e           (Englsberger 2015, Morisawa et al. 2012).

    A position-controlled robot cannot command a ZMP; it moves its torso.
    The ZMP is tracked by the torso velocity (the CoM–ZMP law of Choi et al.
    2007 and Kajita et al. 2010, through the cart-table relation
    z = c − c̈/ω²),

        Δṗ = k_zmp (e_zmp − Δz_d) − leak · Δp,

    with e_zmp = z_meas − z_ref. A ZMP measured ahead of where the DCM wants
    it moves the torso forward (the robot yields to the push and keeps its
    soles flat); a DCM running ahead asks for more ZMP than the feet give and
    moves the torso back, which brings the CoM over the sole.

    For a robot that follows its torso command (c_e = Δp) and a ZMP
    disturbance d the loop is (k_zmp/ω²) Δp̈ + (1 + k_zmp (1 + k_ξ/ω)/ω) Δṗ
    + (leak + k_zmp k_ξ/ω) Δp = k_zmp d: stable for every non-negative
    gain with k_zmp > 0.

    Args:
        offset: the fast torso offset Δp (x, y), world (m).
        com_error: c_e, the estimated CoM less the planned one (m).
        com_velocity_error: ċ_e (m/s).
        zmp_error: e_zmp, the measured less the reference ZMP (m).
        omega: ω of the pendulum (1/s), see :func:`lipm_omega`.
        dt: the step (s).
        gains: :class:`StabilizerGains`.

    Returns:
        The new Δp, each component clamped to ±``limit_m`` (m), and the
        desired ZMP shift Δz_d (m), both (x, y).
    """
    g = gains
    x = _stabilizer_axis(float(offset[0]), float(com_error[0]), float(com_velocity_error[0]), float(zmp_error[0]),
                         omega, dt, g.k_dcm, g.k_zmp, g.leak, g.limit_m)
    y = _stabilizer_axis(float(offset[1]), float(com_error[1]), float(com_velocity_error[1]), float(zmp_error[1]),
                         omega, dt, g.k_dcm, g.k_zmp, g.leak, g.limit_m)
    return (x[0], y[0]), (x[1], y[1])


@kernel
def _stabilizer_axis(d, c, v, e, omega, dt, k_dcm, k_zmp, leak, limit):
    """:func:`stabilizer_correction` on one axis: the new Δp and Δz_d."""
    shift = (1.0 + k_dcm / omega) * (c + v / omega)
    d = d + dt * (k_zmp * (e - shift) - leak * d)
    return min(max(d, -limit), limit), shift


# -- the combined law: slow compliance + fast stabilizer --------------------

#: Slots of the balance law's state vector (:func:`balance_step`), each (x, y):
#: the slow compliance offset and its rate, the fast stabilizer offset, the
#: filtered CoM error and its velocity, the slow part of the ZMP error, and
#: the capture-point (DCM) error ξ_e = c_e + ċ_e/ω of the filtered estimate.
SLOW_OFFSET, SLOW_RATE, FAST_OFFSET, COM_ERROR, COM_RATE, ZMP_MEAN, CAPTURE_ERROR = (
    slice(2 * i, 2 * i + 2) for i in range(7)
)
BALANCE_STATE_SIZE = 14


@dataclasses.dataclass(frozen=True)
class BalanceGains:
    """The one set of gains of the balance law (:func:`balance_step`).

    compliance: the slow torso position compliance, for model error.
    stabilizer: the fast DCM stabilizer, for pushes; None switches it off.
    zmp_split_s: time constant (s) of the low-pass that splits the ZMP
        error into its slow part (the compliance's) and its fast part (the
        stabilizer's yield term).
    """

    compliance: ComplianceGains = ComplianceGains()
    stabilizer: StabilizerGains | None = StabilizerGains()
    zmp_split_s: float = 0.5

    def __post_init__(self):
        if not (math.isfinite(self.zmp_split_s) and self.zmp_split_s > 0.0):
            raise ValueError(f"zmp_split_s must be positive, got {self.zmp_split_s}")

    def vector(self) -> np.ndarray:
        """The gains as the float vector :func:`balance_kernel` reads."""
        return _gain_vector(self)


def balance_step(
    state: list[float],
    torso_error: tuple[float, float],
    zmp_error: tuple[float, float],
    lean: tuple[float, float],
    torso_height: float,
    dt: float,
    gains: BalanceGains,
    first: bool = False,
) -> tuple[float, float]:
    """One 1 ms step of the balance law; returns the torso offset (x, y)
    (m, world) the compensator adds to the reference torso position.

    The offset is the sum of two parts with one set of gains:

    - the slow torso position compliance (:func:`compliance_step`), for a
      robot that differs from its model: driven by the part of the ZMP error
      that the stabilizer did not ask for, e_zmp − Δz_d, so that it does not
      wind up while the stabilizer moves the ZMP on purpose;
    - the fast DCM stabilizer (:func:`stabilizer_correction`), for pushes:
      driven by the DCM error from the filtered CoM error
      (:func:`dcm_filter_step`, delay 2 τ in the velocity) and by the fast
      part of the ZMP error (e_zmp less its low-pass of time constant
      ``zmp_split_s``, which is the compliance's).

    Args:
        state: the :data:`BALANCE_STATE_SIZE` floats (slots SLOW_OFFSET ...
            ZMP_MEAN), updated in place.
        torso_error: the dead-reckoned torso position less the reference's
            (m, world x, y), from sensors only. It stands for the CoM error
            (the torso carries most of the mass and the CoM moves with it);
            the CoM error against the plan is this less the slow offset.
        zmp_error: the measured less the reference ZMP (m).
        lean: the torso's horizontal lean from the IMU (:func:`lean_of`).
        torso_height: the pendulum height (m).
        dt: the step (s).
        gains: :class:`BalanceGains`.
        first: the first step: the filters start at the measurement.
    """
    values = np.asarray(state, dtype=float)
    x, y = balance_kernel(values, float(torso_error[0]), float(torso_error[1]), float(zmp_error[0]),
                          float(zmp_error[1]), float(lean[0]), float(lean[1]), torso_height, dt, gains.vector(),
                          first)
    state[:] = values.tolist() if isinstance(state, list) else values
    return x, y


@functools.cache
def _gain_vector(gains: BalanceGains) -> np.ndarray:
    c, st = gains.compliance, gains.stabilizer
    v = np.array([c.mass_ratio, c.damping_ratio, c.stiffness, c.k_tilt, c.limit_m,
                  0.0 if st is None else 1.0, *((st.k_dcm, st.k_zmp, st.leak, st.limit_m, st.filter_s)
                                               if st is not None else (0.0, 0.0, 0.0, 0.0, 1.0)),
                  gains.zmp_split_s])
    v.setflags(write=False)
    return v


# Slots of the gain vector (:meth:`BalanceGains.vector`).
_MASS_RATIO, _DAMPING_RATIO, _STIFFNESS, _K_TILT, _COMPLIANCE_LIMIT = range(5)
_STABILIZER_ON, _K_DCM, _K_ZMP, _LEAK, _STABILIZER_LIMIT, _FILTER_S, _ZMP_SPLIT_S = range(5, 12)


@kernel
def balance_kernel(state, tex, tey, ezx, ezy, lean_x, lean_y, h, dt, g, first):
    """:func:`balance_step` compiled: ``state`` an array (updated in place),
    the errors and the lean per axis, the gains as :meth:`BalanceGains.vector`."""
    shift_x = shift_y = 0.0
    if g[_STABILIZER_ON] != 0.0:
        cx, cy = tex - state[0], tey - state[1]  # less the slow offset (SLOW_OFFSET)
        if first:
            state[6], state[7] = cx, cy  # COM_ERROR
            state[8], state[9] = 0.0, 0.0  # COM_RATE
            state[10], state[11] = ezx, ezy  # ZMP_MEAN
        px, vx = _dcm_filter_axis(state[6], state[8], cx, dt, g[_FILTER_S])
        py, vy = _dcm_filter_axis(state[7], state[9], cy, dt, g[_FILTER_S])
        a = low_pass_gain_kernel(g[_ZMP_SPLIT_S], dt)
        mean_x = low_pass_kernel(state[10], ezx, a)
        mean_y = low_pass_kernel(state[11], ezy, a)
        omega = _omega(h)
        fast_x, shift_x = _stabilizer_axis(state[4], px, vx, ezx - mean_x, omega, dt, g[_K_DCM], g[_K_ZMP],
                                           g[_LEAK], g[_STABILIZER_LIMIT])
        fast_y, shift_y = _stabilizer_axis(state[5], py, vy, ezy - mean_y, omega, dt, g[_K_DCM], g[_K_ZMP],
                                           g[_LEAK], g[_STABILIZER_LIMIT])
        state[12], state[13] = px + vx / omega, py + vy / omega  # CAPTURE_ERROR
        state[6], state[7], state[8], state[9] = px, py, vx, vy
        state[10], state[11], state[4], state[5] = mean_x, mean_y, fast_x, fast_y
    sx, rx = _compliance_axis(state[0], state[2], ezx - shift_x, lean_x, h, dt, g[_MASS_RATIO], g[_DAMPING_RATIO],
                              g[_STIFFNESS], g[_K_TILT], g[_COMPLIANCE_LIMIT])
    sy, ry = _compliance_axis(state[1], state[3], ezy - shift_y, lean_y, h, dt, g[_MASS_RATIO], g[_DAMPING_RATIO],
                              g[_STIFFNESS], g[_K_TILT], g[_COMPLIANCE_LIMIT])
    state[0], state[1], state[2], state[3] = sx, sy, rx, ry
    return sx + state[4], sy + state[5]


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    balance_step([0.0] * BALANCE_STATE_SIZE, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.7, 0.001, BalanceGains(), True)
    ComplianceGains().coefficients(0.7)
    lipm_omega(0.7)
