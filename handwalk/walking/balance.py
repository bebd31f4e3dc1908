"""Sensor-feedback balance law: torso position compliance (paper Sec. 4).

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

The gains (``ComplianceGains`` defaults) were chosen by measurement on the
closed loop (``handwalk bench --only robustness`` and push runs): the law is
meant for model error, which is slow, and a fast loop hurts. With M = 10 h
(a 4.5 s natural period) the lateral offset fed energy into the gait's sway
after a 12 N·s push until the robot fell sideways, where the same robot
without feedback recovered; M = 30 h (8 s) does not, and with it the robot
walks cleanly with every link's CoM up to 7.0 cm forward, where the open
loop is clean only up to 6.0 cm and beyond falls or stumbles. (The 5 cm
bound then limits the correction: statically Δp = −g e / (g + K).) The IMU
lean term is kept small (k_tilt = 0.1): the torso's lean swings with the
gait, and at k_tilt = 0.2 and 0.5 (runs with an 8 cm bound) a 20 N·s push
and a 7.5 cm CoM error toppled the robot, which k_tilt = 0.1 survived.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from handwalk.constants import GRAVITY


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
        M = self.mass_ratio * torso_height
        effective_mass = M - torso_height
        D = 2.0 * self.damping_ratio * math.sqrt((self.stiffness + GRAVITY) * effective_mass)
        return M, D, self.stiffness


def lean_of(R_WT: np.ndarray) -> np.ndarray:
    """Horizontal lean of the torso (rad, small-angle): the world x–y
    direction in which its z axis tips, i.e. (pitch, −roll) for small angles."""
    z = R_WT[:, 2]
    return np.array([z[0], z[1]])


def compliance_step(
    offset: np.ndarray,
    rate: np.ndarray,
    zmp_error: np.ndarray,
    lean: np.ndarray,
    torso_height: float,
    dt: float,
    gains: ComplianceGains,
) -> tuple[np.ndarray, np.ndarray]:
    """One semi-implicit Euler step of the compliance law.

    offset, rate: Δp (m) and Δṗ (m/s), horizontal, world. zmp_error:
    measured − reference ZMP (m). lean: from :func:`lean_of` (rad). Returns
    the new (Δp, Δṗ); a clamped component has its rate zeroed so that it
    leaves the bound as soon as the push reverses.
    """
    M, D, K = gains.coefficients(torso_height)
    push = -GRAVITY * (zmp_error + gains.k_tilt * torso_height * lean)
    accel = (push - D * rate - K * offset) / M
    rate = rate + dt * accel
    offset = offset + dt * rate
    clamped = np.abs(offset) > gains.limit_m
    offset = np.clip(offset, -gains.limit_m, gains.limit_m)
    rate = np.where(clamped, 0.0, rate)
    return offset, rate


def compliance_step_scalar(
    offset: tuple[float, float],
    rate: tuple[float, float],
    zmp_error: tuple[float, float],
    lean: tuple[float, float],
    torso_height: float,
    dt: float,
    gains: ComplianceGains,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """:func:`compliance_step` on plain floats, (x, y) pairs in and out, for
    the 1 kHz compensator: the same arithmetic without the dozen numpy calls
    on 2-vectors that cost more than the arithmetic itself."""
    M, D, K = gains.coefficients(torso_height)
    limit = gains.limit_m
    new_offset, new_rate = [], []
    for d, r, e, lam in zip(offset, rate, zmp_error, lean):
        push = -GRAVITY * (e + gains.k_tilt * torso_height * lam)
        r = r + dt * ((push - D * r - K * d) / M)
        d = d + dt * r
        if abs(d) > limit:  # clamped: the rate is zeroed, as in compliance_step
            d, r = min(max(d, -limit), limit), 0.0
        new_offset.append(d)
        new_rate.append(r)
    return (new_offset[0], new_offset[1]), (new_rate[0], new_rate[1])
